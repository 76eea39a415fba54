"""Identify the interaction graph on the fly inside an ordinary RL-style loop.

The env is wrapped in `envs.TrajectoryWindow`, which leaves observations, actions and
rewards untouched; a trained `GraphIdentifier` reads each new window and warm-starts its
solver from the previous one. The scripted flocking policy stands in for your RL policy.

    python examples/identify_in_rl_loop.py --checkpoint checkpoints/flocking.pt --robots 30
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

import envs
from identifier import GraphIdentifier, metrics

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "flocking.pt"


def run(checkpoint: Path, *, robots: int, steps: int, seed: int, threshold: float) -> float:
    """Run one episode, identifying every window; returns the mean edge F1."""
    model = GraphIdentifier.from_checkpoint(checkpoint).eval()
    env = envs.TrajectoryWindow(envs.FlockingEnv(robots, max_cycles=steps), length=10)
    policy = envs.FlockingPolicy()  # your RL policy goes here
    observations, infos = env.reset(seed=seed)
    solver_state, scores = None, []
    while env.agents:
        actions = policy(env.unwrapped)
        observations, rewards, terminations, truncations, infos = env.step(actions)  # noqa: RUF059
        if not env.ready:
            continue
        states, adj = env.window()  # (n, 10, 2) metres, (n, n) ground truth
        with torch.no_grad():
            out = model.identify(torch.from_numpy(states).float()[None], state=solver_state)
        solver_state = out.solver_state
        truth = torch.from_numpy(adj).float()[None]
        scores.append(float(metrics.f1(out.adj, truth, threshold=threshold)[0]))
    env.close()
    return float(np.mean(scores))


def main(argv: Sequence[str] | None = None) -> None:
    """Parse the command line and run."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT)
    parser.add_argument("--robots", type=int, default=30, help="team size")
    parser.add_argument("--steps", type=int, default=150, help="env steps (0.04 s each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threshold", type=float, default=0.1, help="edge weight threshold")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    f1 = run(
        args.checkpoint,
        robots=args.robots,
        steps=args.steps,
        seed=args.seed,
        threshold=args.threshold,
    )
    print(f"mean edge F1 over the episode: {f1:.3f}")


if __name__ == "__main__":
    main()
