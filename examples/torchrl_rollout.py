"""Roll a shared MLP policy through TorchRL's PettingZooWrapper, then identify the graph.

The env goes to TorchRL unchanged: ``PettingZooWrapper(env=TrajectoryWindow(FlockingEnv(n),
...), return_state=True)`` (group "robot", one observation row per robot, the global state for
a centralised critic). A ``MultiAgentMLP`` with shared parameters acts for every robot (the
actor of MAPPO/IPPO, untrained here), ``check_env_specs`` checks the specs, and the
identifier reads the episode's final window. (A team size per episode does not fit TorchRL
0.15's wrapper: its reset needs an observation for every possible agent; docs/rl.md.)

    python examples/torchrl_rollout.py --robots 12 --steps 40
"""

from __future__ import annotations

import argparse
import warnings
from collections.abc import Sequence
from pathlib import Path

import torch
from tensordict.nn import TensorDictModule
from torchrl.envs import PettingZooWrapper
from torchrl.envs.utils import check_env_specs
from torchrl.modules import MultiAgentMLP

import envs
from identifier import GraphIdentifier, metrics

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "flocking.pt"


def make_env(robots: int, steps: int, seed: int) -> PettingZooWrapper:
    """The TorchRL env: normalised I/O (actions in [-1, 1]), windows recorded."""
    env = envs.TrajectoryWindow(envs.FlockingEnv(robots, max_cycles=steps, normalize=True), 10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # TorchRL notes it was tested with PettingZoo 1.24.3
        return PettingZooWrapper(env=env, return_state=True, seed=seed)


def run(checkpoint: Path, *, robots: int, steps: int, seed: int) -> dict[str, float]:
    """Check the specs, roll one episode, identify its last window; returns summary numbers."""
    torch.manual_seed(seed)
    env = make_env(robots, steps, seed)
    check_env_specs(env)
    spec = env.full_observation_spec["robot", "observation"]
    n, obs_dim = spec.shape[-2], spec.shape[-1]
    mlp = MultiAgentMLP(obs_dim, 2, n, centralized=False, share_params=True, depth=2)
    actor = TensorDictModule(
        torch.nn.Sequential(mlp, torch.nn.Tanh()),  # actions in the normalised Box [-1, 1]
        in_keys=[("robot", "observation")],
        out_keys=[("robot", "action")],
    )
    with torch.no_grad():
        td = env.rollout(steps, policy=actor, break_when_any_done=True)
    reward = td["next", "robot", "reward"]  # (T, n, 1)
    per_robot = float(reward.sum(0).mean())
    window = env._env  # the TrajectoryWindow TorchRL drives
    states, adj = window.window()
    model = GraphIdentifier.from_checkpoint(checkpoint).eval()
    with torch.no_grad():
        out = model.identify(torch.from_numpy(states).float()[None])
    f1 = float(metrics.f1(out.adj, torch.from_numpy(adj).float()[None], threshold=0.1)[0])
    env.close()
    return {
        "steps": float(td.batch_size[0]),
        "robots": float(states.shape[0]),
        "per_robot_return": per_robot,
        "edge_f1": f1,
        "max_abs_action": float(td["robot", "action"].abs().max()),
    }


def main(argv: Sequence[str] | None = None) -> None:
    """Parse the command line, run, print the summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT)
    parser.add_argument("--robots", type=int, default=12)
    parser.add_argument("--steps", type=int, default=60, help="episode length (env steps)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    out = run(
        args.checkpoint,
        robots=args.robots,
        steps=args.steps,
        seed=args.seed,
    )
    print(f"rollout: {out['steps']:.0f} steps, {out['robots']:.0f} robots")
    print(f"per-robot return: {out['per_robot_return']:.3f}")
    print(f"max |action|: {out['max_abs_action']:.3f}")
    print(f"edge F1 of the last window: {out['edge_f1']:.3f}")


if __name__ == "__main__":
    main()
