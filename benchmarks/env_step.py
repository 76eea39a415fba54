"""Milliseconds per full FlockingEnv step (scripted policy + env.step) against a physics floor.

The floor is pymunk alone on an identical world (same bodies, walls, substeps and start state):
per env step, one batched ``set_space_bodies(FORCE)`` write and one ``Space.step`` per substep,
replaying the forces the policy produced in the timed run (so contacts are comparable), and
nothing else. Both are timed in the same process, interleaved, median over episodes.

Above 200 robots the spawn square grows with sqrt(n) (the density of n = 200 in the default 5 m
square) and the arena with it, since 1000 non-overlapping robots do not fit in 5 m x 5 m.
``--clock cpu`` times process CPU time instead of wall time (steadier on a shared machine).
From ``physics_hash_threshold`` robots (5000) pymunk indexes contacts with a spatial hash, in the
env and in the floor alike; the last column is the floor with pymunk's bounding-box tree instead
(the index used below the threshold, and by every size before the hash), for reference.

Run: ``.venv/bin/python benchmarks/env_step.py`` (writes ``benchmarks/results/env_step.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import pymunk.batch as pmb

import envs
from envs.physics import World

RESULTS = Path(__file__).parent / "results" / "env_step.md"


CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}
clock = time.perf_counter


def world_options(n: int) -> dict[str, float]:
    """Spawn square and arena for n robots: the defaults up to 200, constant density above."""
    if n <= 200:
        return {}
    spawn = 5.0 * float(np.sqrt(n / 200))
    return {"spawn_size": spawn, "arena_size": max(12.0, spawn + 2.0)}


def time_env(
    n: int, seed: int, steps: int
) -> tuple[float, np.ndarray, np.ndarray, envs.FlockingConfig]:
    """Time policy + step for ``steps`` steps; return ms/step, start state, actions and config."""
    env = envs.FlockingEnv(n_robots=n, max_cycles=steps, **world_options(n))
    policy = envs.FlockingPolicy()
    env.reset(seed=seed)
    start = env.joint_state()
    record = []
    tic = clock()
    for _ in range(steps):
        act = policy(env)
        env.step(act)
        record.append(act)  # a reference only; stacked after the clock stops
    elapsed = clock() - tic
    actions = np.stack([np.stack(list(act.values())) for act in record]).astype(np.float64)
    return 1e3 * elapsed / steps, start, actions, env.config


def time_floor(start: np.ndarray, actions: np.ndarray, cfg: envs.FlockingConfig) -> float:
    """Time the pymunk-only floor replaying ``actions`` from ``start``; return ms/step."""
    world = World(start[:, :2].copy(), cfg, vel=start[:, 2:].copy())
    rows = world._rows  # row -> robot (static body = -1), fixed: nothing is ever removed
    robot = rows >= 0
    bufs = []
    for accel in actions:  # forces prepared up front: the floor times pymunk only
        forces = np.zeros((rows.shape[0], 2))
        forces[robot] = cfg.robot_mass * accel[rows[robot]]
        buf = pmb.Buffer()
        buf.set_float_buf(forces.ravel())
        bufs.append((buf, forces))
    space, h = world.space, cfg.dt / cfg.substeps
    tic = clock()
    for buf, _ in bufs:
        for _ in range(cfg.substeps):
            pmb.set_space_bodies(space, pmb.BodyFields.FORCE, buf)
            space.step(h)
    return 1e3 * (clock() - tic) / len(bufs)


def main() -> None:
    """Run the benchmark, print the table and write it to benchmarks/results/env_step.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[20, 50, 200, 1000])
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--steps", type=int, default=150, help="env steps per episode")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall")
    parser.add_argument("--out", type=Path, default=RESULTS, help="markdown file to write")
    args = parser.parse_args()
    global clock
    clock = CLOCKS[args.clock]
    lines = [
        "| n robots | env step + policy (ms) | floor: pymunk + batched force (ms) | ratio"
        " | floor with the tree index (ms) |",
        "| ---: | ---: | ---: | ---: | ---: |",
    ]
    for n in args.sizes:
        env_ms, floor_ms, tree_ms = [], [], []
        for episode in range(args.episodes):
            ms, start, actions, cfg = time_env(n, seed=episode, steps=args.steps)
            env_ms.append(ms)
            floor_ms.append(time_floor(start, actions, cfg))
            if n >= cfg.physics_hash_threshold:
                tree = dataclasses.replace(cfg, physics_hash_threshold=n + 1)
                tree_ms.append(time_floor(start, actions, tree))
        e, f = statistics.median(env_ms), statistics.median(floor_ms)
        t = f"{statistics.median(tree_ms):.3f}" if tree_ms else "(the same)"
        lines.append(f"| {n} | {e:.3f} | {f:.3f} | {e / f:.2f} | {t} |")
        print(lines[-1], flush=True)
    cfg = envs.FlockingConfig()
    sizes = " ".join(map(str, args.sizes))
    header = [
        "# FlockingEnv step time vs pymunk floor",
        "",
        f"Command: `.venv/bin/python benchmarks/env_step.py --sizes {sizes}"
        f" --episodes {args.episodes} --steps {args.steps} --clock {args.clock}`",
        "",
        f"Median over {args.episodes} episodes of {args.steps} steps (paper flocking defaults, "
        f"dt = {cfg.dt} s, {cfg.substeps} substeps), Python {platform.python_version()}, "
        f"{platform.machine()}, {args.clock} clock, shared 2-core machine (timings are noisy; "
        "compare the ratio, measured in the same run).",
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join([*header, *lines, ""]))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
