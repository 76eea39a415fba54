"""The K-nearest observation kernels against their code at another revision: same bits, time.

    .venv/bin/python benchmarks/observation_kernels.py [--base 3f92f31] [--out PATH]

``envs/kernels_observations.py`` of ``--base`` (read with ``git show``) is loaded as a module of
its own beside the working tree's kernels, so both compile fresh in one process. On the same
flocking states (uniform spawns; the edge-list path of sparse graphs and the x sweep of dense
ones) it checks that every output is bit for bit equal and times both, interleaved, in process
CPU time (median of 15 trials). The working tree's kernels are split into functions of at most
60 lines (inlined at compile time): this is the check that the split costs nothing.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import envs
from envs import kernels, kernels_observations, kernels_sweep

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "observation_kernels.md"
CASES = ((20, 2.0), (50, 2.5), (200, 1.2), (1000, 6.0))
"""(robots, half side of the spawn square in m): sparse, sparse, dense, dense graphs."""


def base_module(rev: str, tmp: Path) -> object:
    """``envs/kernels_observations.py`` of ``rev`` as a module named ``base_kernels``."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:envs/kernels_observations.py"],
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    path = tmp / "base_kernels.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("base_kernels", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def median_us(fns: dict[str, Callable[[], object]], reps: int, trials: int = 15) -> dict:
    """Median microseconds per call of each function, interleaved, alternating order."""
    res: dict[str, list[float]] = {name: [] for name in fns}
    for trial in range(trials):
        for name in list(fns) if trial % 2 else list(fns)[::-1]:
            fns[name]()
            t0 = time.process_time()
            for _ in range(reps):
                fns[name]()
            res[name].append((time.process_time() - t0) / reps * 1e6)
    return {name: statistics.median(v) for name, v in res.items()}


def case(base: object, n: int, spread: float) -> tuple[float, float, bool]:
    """(edge-list ratio, sweep ratio, bitwise equal) of one team, this tree over ``base``."""
    cfg, env = envs.FlockingConfig(), envs.FlockingEnv(8)
    space = env.observation_space(env.possible_agents[0])
    k, low, high, eps, r = cfg.n_neighbors, space.low, space.high, cfg.epsilon, cfg.comm_radius
    r2, inv = r * r, eps / (math.sqrt(1 + eps * r * r) - 1)
    rng = np.random.default_rng(0)
    st = np.concatenate([rng.uniform(-spread, spread, (n, 2)), rng.normal(0, 0.3, (n, 2))], 1)
    x, y, vel = st[:, 0].copy(), st[:, 1].copy(), st[:, 2:].copy()
    idx, geo = kernels.flocking_graph(x, y, r2, eps, inv, cfg.h)
    args = (st, vel, idx[0], idx[1], geo[3], geo[5], k, low, high, 0.7, True)
    sweep = (x, y, st, k, r2, eps, inv, cfg.h, low, high)
    seeds = {side: np.full((n, k), -1, dtype=np.intp) for side in ("base", "tree")}
    edge = {"base": lambda: base._observations(*args, seeds["base"]),  # type: ignore[attr-defined]
            "tree": lambda: kernels_observations._observations(*args, seeds["tree"])}  # fmt: skip
    walk = {"base": lambda: base._sweep_observations(*sweep, seeds["base"]),  # type: ignore[attr-defined]
            "tree": lambda: kernels_sweep.sweep_observations(*sweep, seeds["tree"])}  # fmt: skip
    same = True
    for fns in (edge, walk):
        a, b = fns["base"](), fns["tree"]()
        a, b = (a, b) if isinstance(a, tuple) else ((a,), (b,))
        same &= all(map(np.array_equal, a, b)) and np.array_equal(seeds["base"], seeds["tree"])
    reps = 200 if n < 500 else 30
    t_edge, t_walk = median_us(edge, reps), median_us(walk, reps)
    return t_edge["tree"] / t_edge["base"], t_walk["tree"] / t_walk["base"], same


def main() -> None:
    """Run every case, print the table and write it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="3f92f31")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = base_module(args.base, Path(tmp))
        rows = [(n, s, *case(base, n, s)) for n, s in CASES]
    lines = [
        "# Observation kernels: this tree against " + args.base,
        "",
        f"`.venv/bin/python benchmarks/observation_kernels.py --base {args.base}` (process CPU "
        "time, median of 15 interleaved trials; ratio < 1: this tree is faster)",
        "",
        "| robots | spawn half side (m) | edge-list kernel, time ratio | x-sweep kernel, time "
        "ratio | outputs bit for bit equal |",
        "| ---: | ---: | ---: | ---: | --- |",
    ]
    for n, s, a, b, ok in rows:
        lines.append(f"| {n} | {s} | {a:.3f} | {b:.3f} | {'yes' if ok else 'NO'} |")
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.write_text(text)
    sys.exit(0 if all(ok for *_, ok in rows) else 1)


if __name__ == "__main__":
    main()
