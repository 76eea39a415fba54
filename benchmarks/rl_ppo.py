"""PPO (stable-baselines3) on FlockingEnv: learning curves over seeds against reference returns.

The recipe of docs/rl.md: k FlockingEnv copies of n robots in :class:`training.rl.sb3_vec.
SwarmSB3VecEnv` (one shared policy, every robot an SB3 "env"), ``VecNormalize`` on observations
and rewards, PPO with the hyper-parameters below. Every ``--eval-every`` agent-steps the
deterministic policy is evaluated on ``--eval-episodes`` held-out episodes (seeds 10 000 + i,
observations normalised with the frozen training statistics) as per-robot returns, next to the
zero-action, uniform-random and scripted-controller returns on the same seeds.

Target (issue 13): the mean over 3 seeds reaches the scripted controller's return within 1M
agent-steps at n = 20.

Run: ``nice -n 10 .venv/bin/python benchmarks/rl_ppo.py`` (writes benchmarks/results/rl_ppo.md,
rl_ppo.json and docs/rl_ppo_curve.png).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize

from training.rl.recipe import EnvFactory, make_sb3_vec_env, per_robot_returns, reference_returns

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
FIGURE = ROOT / "docs" / "rl_ppo_curve.png"
EVAL_SEED = 10_000
PPO_KWARGS = {
    "n_steps": 250,  # per SB3 env (robot): 250 x k n agent-steps per update
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
}


def evaluate(model: PPO, norm: VecNormalize, factory: EnvFactory, episodes: int) -> float:
    """Mean per-robot return of the deterministic policy on the held-out seeds."""

    def act(venv: object, obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(norm.normalize_obs(obs), deterministic=True)
        return action

    seeds = [EVAL_SEED + i for i in range(episodes)]
    return float(per_robot_returns(factory, act, seeds).mean())


def train_seed(args: argparse.Namespace, seed: int, factory: EnvFactory) -> dict:
    """One PPO run; returns its learning curve (agent-steps, mean per-robot return)."""
    venv = VecNormalize(make_sb3_vec_env(factory, args.envs), gamma=PPO_KWARGS["gamma"])
    batch = PPO_KWARGS["n_steps"] * venv.num_envs // args.minibatches
    model = PPO("MlpPolicy", venv, seed=seed, batch_size=batch, device="cpu", **PPO_KWARGS)
    curve = [(0, evaluate(model, venv, factory, args.eval_episodes))]
    tic = time.perf_counter()
    while model.num_timesteps < args.agent_steps:
        model.learn(args.eval_every, reset_num_timesteps=False)
        curve.append((model.num_timesteps, evaluate(model, venv, factory, args.eval_episodes)))
        print(
            f"seed {seed}: {curve[-1][0]:>9,} agent-steps  return {curve[-1][1]:8.2f}", flush=True
        )
    return {"seed": seed, "curve": curve, "seconds": time.perf_counter() - tic}


def write_figure(runs: list[dict], refs: dict[str, float], n: int, path: Path) -> None:
    """Learning curves (one line per seed, their mean) with the reference returns."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    steps = np.array([s for s, _ in runs[0]["curve"]])
    values = np.array([[v for _, v in r["curve"]] for r in runs])
    for r, v in zip(runs, values, strict=True):
        ax.plot(steps, v, color="tab:blue", alpha=0.35, lw=1, label=f"PPO seed {r['seed']}")
    ax.plot(steps, values.mean(axis=0), color="tab:blue", lw=2.2, label="PPO, mean of seeds")
    styles = {"scripted controller": "tab:green", "zero action": "tab:gray"}
    for name, color in styles.items():
        ax.axhline(refs[name], color=color, ls="--", lw=1.3, label=name)
    low = min(values.min(), refs["zero action"]) - 2
    ax.set_ylim(
        max(low, refs["zero action"] - 30), max(values.max(), refs["scripted controller"]) + 2
    )
    ax.set_xlabel("agent-steps (robot transitions)")
    ax.set_ylabel("per-robot return (held-out episodes)")
    ax.set_title(f"PPO + VecNormalize on FlockingEnv, n = {n}")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


def main() -> None:
    """Parse, train every seed, write the table, the JSON and the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=20)
    parser.add_argument("--envs", type=int, default=4, help="k env copies")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--agent-steps", type=int, default=1_000_000)
    parser.add_argument("--eval-every", type=int, default=100_000)
    parser.add_argument("--eval-episodes", type=int, default=8)
    parser.add_argument("--minibatches", type=int, default=10)
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--figure", type=Path, default=FIGURE)
    args = parser.parse_args()
    torch.set_num_threads(1)
    factory = EnvFactory("flocking", args.robots)
    seeds = [EVAL_SEED + i for i in range(args.eval_episodes)]
    refs = {k: float(v.mean()) for k, v in reference_returns(factory, seeds).items()}
    runs = [train_seed(args, s, factory) for s in args.seeds]
    final = np.array([r["curve"][-1][1] for r in runs])
    best = np.array([max(v for _, v in r["curve"]) for r in runs])
    met = final.mean() >= refs["scripted controller"]
    lines = [
        f"# PPO on FlockingEnv, n = {args.robots} (per-robot returns, held-out episodes)",
        "",
        f"`nice -n 10 python benchmarks/rl_ppo.py` · k = {args.envs} envs, "
        f"{args.agent_steps:,} agent-steps per seed, {args.eval_episodes} eval episodes "
        f"(seeds {EVAL_SEED}+) · PPO {PPO_KWARGS}, batch = rollout / {args.minibatches} · "
        f"{platform.python_version()}",
        "",
        "| policy | per-robot return |",
        "|---|---|",
        *[f"| {k} | {v:.2f} |" for k, v in refs.items()],
        *[
            f"| PPO seed {r['seed']} (final; best {b:.2f}; {r['seconds'] / 60:.1f} min) | {f:.2f} |"
            for r, f, b in zip(runs, final, best, strict=True)
        ],
        f"| **PPO mean of {len(runs)} seeds (final)** | **{final.mean():.2f}** |",
        "",
        f"Target (mean final >= scripted controller {refs['scripted controller']:.2f}): "
        f"**{'met' if met else 'not met'}**.",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "rl_ppo.md").write_text(text)
    (args.out / "rl_ppo.json").write_text(json.dumps({"refs": refs, "runs": runs}, indent=1))
    write_figure(runs, refs, args.robots, args.figure)


if __name__ == "__main__":
    main()
