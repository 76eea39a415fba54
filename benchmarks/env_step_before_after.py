"""FlockingEnv step + scripted policy before and after a change, at one team size, same run.

    .venv/bin/python benchmarks/env_step_before_after.py [--base 82b5129] [--n 10000]
        [--seeds 0 1 2] [--steps 150] [--clock cpu] [--out PATH]

For each seed one whole episode (the world of benchmarks/env_step.py) is timed with the code of
``--base`` (exported with ``git archive``) and with the working tree, in alternating order, each
in a fresh process of this venv that first runs a short untimed episode (so the numba caches of
a fresh export are filled before the clock starts).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from training_before_after import ROOT, export

RESULTS = ROOT / "benchmarks" / "results" / "env_step_before_after.md"

CHILD = r"""
import json, sys, time
sys.path.insert(0, "benchmarks")
import env_step
n, seed, steps, clock = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
env_step.time_env(min(n, 400), seed, 3)  # untimed: fill the numba caches of this tree
env_step.clock = time.process_time if clock == "cpu" else time.perf_counter
print(json.dumps({"ms": env_step.time_env(n, seed, steps)[0]}))
"""


def run(tree: Path, n: int, seed: int, steps: int, clock: str) -> float:
    """ms per step + policy of one episode with the code of ``tree``, in a fresh process."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(n), str(seed), str(steps), clock],
        cwd=tree, env=env, capture_output=True, text=True, check=False,
    )  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(f"the episode in {tree} failed:\n{out.stderr[-3000:]}")
    return float(json.loads(out.stdout.strip().splitlines()[-1])["ms"])


def main() -> None:
    """Run the comparison, print the table and write it to benchmarks/results/."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="82b5129", help="git revision to compare against")
    parser.add_argument("--n", type=int, default=10000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    rows, ratios = [], []
    with tempfile.TemporaryDirectory() as tmp:
        base = export(args.base, Path(tmp))
        for k, seed in enumerate(args.seeds):
            order = [("before", base), ("after", ROOT)]
            ms = {name: run(tree, args.n, seed, args.steps, args.clock)
                  for name, tree in (order if k % 2 == 0 else order[::-1])}  # fmt: skip
            ratios.append(ms["after"] / ms["before"])
            rows.append(f"| {seed} | {ms['before']:.1f} | {ms['after']:.1f} | {ratios[-1]:.2f} |")
            print(rows[-1], flush=True)
    seeds = " ".join(map(str, args.seeds))
    cmd = (f".venv/bin/python benchmarks/env_step_before_after.py --base {args.base} "
           f"--n {args.n} --seeds {seeds} --steps {args.steps} --clock {args.clock}")  # fmt: skip
    text = "\n".join([
        f"# FlockingEnv step + policy at n = {args.n}: before / after",
        "",
        f"Command: `{cmd}`",
        "",
        f"Before = `{args.base}`, after = the working tree; one {args.steps}-step episode per "
        f"seed and side, each in a fresh process, alternating order ({args.clock} clock, "
        "world of benchmarks/env_step.py). Shared 2-core machine: compare the ratio.",
        "",
        "| seed | before (ms/step) | after (ms/step) | after / before |",
        "| ---: | ---: | ---: | ---: |",
        *rows,
        "",
        f"Ratio: median {statistics.median(ratios):.2f}, range "
        f"{min(ratios):.2f}–{max(ratios):.2f} over {len(ratios)} seeds.",
        "",
    ])  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
