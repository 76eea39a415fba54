"""pymunk's spatial hash against its bounding-box tree: the same flocking dynamics, in numbers.

Large teams (``physics_hash_threshold``, default 5000 robots) use a spatial hash; the contacts
are then solved in another order, so trajectories are not the tree's bits. This runs the
scripted flock closed-loop with each index for the same seeds and prints, at several steps, the
seed mean ± spread of: mean speed, the order parameter ``‖Σ v‖ / Σ ‖v‖``, the mean degree of the
proximity graph and the number of robot pairs in contact (closer than a diameter), plus the
physics time of each. The rows of the two indexes should agree within the seed spread.

Run: ``.venv/bin/python benchmarks/physics_hash.py``
(writes ``benchmarks/results/physics_hash.md``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from env_step import world_options

import envs
from envs.neighbors import radius_pairs

RESULTS = Path(__file__).parent / "results" / "physics_hash.md"
INDEXES = {"tree": 10**9, "hash": 0}  # physics_hash_threshold forcing each index


def episode(n: int, seed: int, steps: int, threshold: int) -> tuple[np.ndarray, float]:
    """(steps, 4) per-step statistics of one closed-loop episode, and its physics CPU ms/step."""
    env = envs.FlockingEnv(
        n_robots=n, max_cycles=steps, physics_hash_threshold=threshold, **world_options(n)
    )
    policy = envs.FlockingPolicy()
    env.reset(seed=seed)
    world = env._world  # private on purpose: time the physics alone
    assert world is not None
    advance, physics = world.advance, [0.0]

    def timed() -> np.ndarray:
        tic = time.process_time()
        out = advance()
        physics[0] += time.process_time() - tic
        return out

    world.advance = timed  # type: ignore[method-assign]
    rows = []
    diameter = 2 * env.config.robot_radius
    for _ in range(steps):
        env.step(policy(env))
        state = env.joint_state()
        v = state[:, 2:]
        speed = np.hypot(v[:, 0], v[:, 1])
        order = np.hypot(*v.sum(0)) / max(speed.sum(), 1e-12)
        degree = 2 * env.geometry.edges.i.size / n
        contacts = radius_pairs(state[:, :2], diameter, grid=True).i.size
        rows.append((speed.mean(), order, degree, contacts))
    return np.array(rows), 1e3 * physics[0] / steps


def main() -> None:
    """Run both indexes for every size and seed; print and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[5000, 10000])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    at = sorted({args.steps // 6, args.steps // 2, args.steps - 1})
    lines = [
        "| n | index | step | mean speed (m/s) | order | mean degree | contacts"
        " | physics ms/step |",
        "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for n in args.sizes:
        for name, threshold in INDEXES.items():
            runs = [episode(n, s, args.steps, threshold) for s in range(args.seeds)]
            stats = np.stack([r[0] for r in runs])  # (seeds, steps, 4)
            ms = np.mean([r[1] for r in runs])
            for t in at:
                mean, spread = stats[:, t].mean(0), stats[:, t].std(0)
                cells = " | ".join(f"{m:.3g} ± {s:.2g}" for m, s in zip(mean, spread, strict=True))
                lines.append(f"| {n} | {name} | {t + 1} | {cells} | {ms:.1f} |")
                print(lines[-1], flush=True)
    header = [
        "# pymunk spatial hash vs bounding-box tree (closed-loop scripted flock)",
        "",
        f"Command: `.venv/bin/python benchmarks/physics_hash.py --sizes "
        f"{' '.join(map(str, args.sizes))} --seeds {args.seeds} --steps {args.steps}`",
        "",
        f"Seed mean ± std over seeds 0..{args.seeds - 1}; world as benchmarks/env_step.py; "
        "contacts = robot pairs closer than a diameter; physics = CPU time of the substeps.",
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join([*header, *lines, ""]))


if __name__ == "__main__":
    main()
