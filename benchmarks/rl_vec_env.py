"""Agent-steps per second of the native SB3 vector env against the SuperSuit stack.

Both step k FlockingEnv copies of n robots as one SB3 ``VecEnv`` of k·n agents, from the same
pre-drawn action arrays, interleaved round by round in one process (so machine load hits both
alike): SuperSuit's ``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(env), k, num_cpus=0,
base_class="stable_baselines3")`` and :class:`training.rl.sb3_vec.SwarmSB3VecEnv` (on
:class:`envs.SwarmVectorEnv`). The raw env (one FlockingEnv stepped from dicts, the loop the
PettingZoo docs show) is timed alongside as a reference. Two action kinds: ``box`` draws
uniformly from the action Box (±20 m/s²: many contacts), ``policy`` draws N(0, 1) m/s² per
entry (what an untrained SB3 policy emits). The ratio column is the median over rounds of
native / SuperSuit measured in the same round.

Run: ``.venv/bin/python benchmarks/rl_vec_env.py`` (writes ``benchmarks/results/rl_vec_env.md``).
"""

from __future__ import annotations

import argparse
import functools
import platform
import statistics
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import supersuit as ss

import envs
from training.rl.sb3_vec import SwarmSB3VecEnv

RESULTS = Path(__file__).parent / "results" / "rl_vec_env.md"
CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}


def make_supersuit(n: int, k: int) -> Any:
    """The SuperSuit stack of the PettingZoo/SB3 tutorials."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vec = ss.pettingzoo_env_to_vec_env_v1(envs.FlockingEnv(n))
        return ss.concat_vec_envs_v1(vec, k, num_cpus=0, base_class="stable_baselines3")


def make_native(n: int, k: int) -> SwarmSB3VecEnv:
    """The native adapter on envs.SwarmVectorEnv."""
    return SwarmSB3VecEnv(envs.SwarmVectorEnv(functools.partial(envs.FlockingEnv, n), k))


def time_vec(venv: Any, actions: np.ndarray, clock: Callable[[], float]) -> float:
    """Agent-steps per second of ``venv`` stepping through ``actions`` (steps, k n, 2)."""
    venv.reset()
    tic = clock()
    for act in actions:
        venv.step_async(act)
        venv.step_wait()
    return actions.shape[0] * actions.shape[1] / (clock() - tic)


def time_raw(n: int, actions: np.ndarray, clock: Callable[[], float]) -> float:
    """Agent-steps per second of one FlockingEnv stepped from action dicts."""
    env = envs.FlockingEnv(n)
    env.reset(seed=0)
    agents = env.possible_agents
    tic = clock()
    for act in actions[:, :n]:
        env.step(dict(zip(agents, act, strict=True)))
        if not env.agents:
            env.reset()
    return actions.shape[0] * n / (clock() - tic)


def draw_actions(kind: str, steps: int, rows: int, seed: int) -> np.ndarray:
    """(steps, rows, 2) float32 actions of one kind (see the module docstring)."""
    rng = np.random.default_rng(seed)
    if kind == "box":
        return rng.uniform(-20.0, 20.0, (steps, rows, 2)).astype(np.float32)
    return rng.normal(0.0, 1.0, (steps, rows, 2)).astype(np.float32)


def bench(n: int, k: int, kind: str, steps: int, rounds: int, clock: Callable[[], float]) -> dict:
    """Median agent-steps/s of the three loops and the median per-round native/SuperSuit."""
    actions = draw_actions(kind, steps, n * k, seed=n)
    sup, nat = make_supersuit(n, k), make_native(n, k)
    rows: dict[str, list[float]] = {"supersuit": [], "native": [], "raw": []}
    for _ in range(rounds):
        rows["supersuit"].append(time_vec(sup, actions, clock))
        rows["native"].append(time_vec(nat, actions, clock))
        rows["raw"].append(time_raw(n, actions, clock))
    ratio = statistics.median(a / b for a, b in zip(rows["native"], rows["supersuit"], strict=True))
    raw = statistics.median(a / b for a, b in zip(rows["raw"], rows["supersuit"], strict=True))
    out = {key: statistics.median(v) for key, v in rows.items()}
    return {**out, "ratio": ratio, "raw_ratio": raw}


def main() -> None:
    """Parse the command line, run, print the table and write it to RESULTS."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[20, 50])
    parser.add_argument("--envs", type=int, default=4, help="k, envs per vector env")
    parser.add_argument("--steps", type=int, default=300, help="vector steps per round")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="cpu")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    clock = CLOCKS[args.clock]
    lines = [
        "# Native SB3 vector env vs the SuperSuit stack (agent-steps/s)",
        "",
        f"`python benchmarks/rl_vec_env.py` · k = {args.envs} envs, {args.steps} steps x "
        f"{args.rounds} rounds, {args.clock} clock, medians · {platform.machine()}, "
        f"{platform.python_version()}",
        "",
        "| n | actions | SuperSuit | native | raw env (dicts) | native / SuperSuit | "
        "raw / SuperSuit |",
        "|---|---|---|---|---|---|---|",
    ]
    for n in args.robots:
        for kind in ("box", "policy"):
            r = bench(n, args.envs, kind, args.steps, args.rounds, clock)
            lines.append(
                f"| {n} | {kind} | {r['supersuit']:,.0f} | {r['native']:,.0f} | "
                f"{r['raw']:,.0f} | **{r['ratio']:.2f}x** | {r['raw_ratio']:.2f}x |"
            )
            print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
