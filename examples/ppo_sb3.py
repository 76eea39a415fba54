"""Train PPO (stable-baselines3) on FlockingEnv with the identifier in the loop.

The recipe of docs/rl.md: ``SwarmSB3VecEnv`` (k env copies, every robot an SB3 "env", one
shared policy), ``VecNormalize``, ``PPO(..., seed=s)``; each env is wrapped in
``TrajectoryWindow(infos=True)`` and an ``IdentifyCallback`` identifies the graphs of all k envs
in one batched call every ``--identify-every`` vector steps, logging the edge F1. At the end the
deterministic policy is evaluated on held-out episodes against the zero-action and scripted
references (per-robot returns).

    python examples/ppo_sb3.py --agent-steps 200000          # a few minutes on 1 core
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from identifier import GraphIdentifier
from training.rl.identify import BatchIdentifier, IdentifyCallback
from training.rl.recipe import EnvFactory, make_sb3_vec_env, per_robot_returns, reference_returns

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "flocking.pt"


def train(args: argparse.Namespace) -> dict[str, float]:
    """Train, identify along the way, evaluate; returns the summary numbers."""
    factory = EnvFactory("flocking", args.robots, window=10)
    venv = VecNormalize(make_sb3_vec_env(factory, args.envs), gamma=0.99)
    n_steps = args.n_steps
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=n_steps * venv.num_envs // 10,
        n_epochs=10,
        learning_rate=3e-4,
        seed=args.seed,
        device="cpu",
    )
    identifier = BatchIdentifier(GraphIdentifier.from_checkpoint(args.checkpoint))
    callback = IdentifyCallback(identifier, every=args.identify_every)
    model.learn(args.agent_steps, callback=callback)

    def act(_: object, obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        return action

    seeds = [10_000 + i for i in range(args.eval_episodes)]
    plain = EnvFactory("flocking", args.robots)
    refs = reference_returns(plain, seeds)
    return {
        "agent_steps": float(model.num_timesteps),
        "ppo": float(per_robot_returns(plain, act, seeds).mean()),
        "zero": float(refs["zero action"].mean()),
        "scripted": float(refs["scripted controller"].mean()),
        "identify_calls": float(identifier.calls),
        "batch": float(np.mean(callback.batch_sizes)) if callback.batch_sizes else 0.0,
        "f1": float(np.mean(callback.f1)) if callback.f1 else float("nan"),
    }


def main(argv: Sequence[str] | None = None) -> None:
    """Parse the command line, train, print the summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=20)
    parser.add_argument("--envs", type=int, default=4, help="k env copies")
    parser.add_argument("--agent-steps", type=int, default=200_000)
    parser.add_argument("--n-steps", type=int, default=250, help="PPO rollout per robot")
    parser.add_argument("--identify-every", type=int, default=50, help="vector steps")
    parser.add_argument("--eval-episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checkpoint", type=Path, default=DEFAULT_CHECKPOINT)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    out = train(args)
    print(f"agent-steps: {out['agent_steps']:.0f}")
    print(
        f"per-robot return: PPO {out['ppo']:.3f} | zero action {out['zero']:.3f} | "
        f"scripted {out['scripted']:.3f}"
    )
    print(
        f"identifier: {out['identify_calls']:.0f} batched calls of {out['batch']:.0f} envs, "
        f"mean edge F1 {out['f1']:.3f}"
    )


if __name__ == "__main__":
    main()
