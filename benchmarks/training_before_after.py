"""Default `swarmgraph train` before and after a change: updates/s and final held-out metrics.

    .venv/bin/python benchmarks/training_before_after.py [--base 81294ba] [--seeds 0 1 2]
        [--steps 1500] [--clock cpu] [--out PATH]

For each seed, the default online run (flocking, 4 envs per update, periodic held-out
evaluation and checkpoints as configured, no Rerun sink) is trained once with the code of
``--base`` (exported with ``git archive`` into a temporary folder) and once with the working
tree, in alternating order, each in a fresh process of this venv. Updates/s counts the
training loop without its held-out evaluations (as benchmarks/training_throughput.py);
``--clock cpu`` measures process CPU time, which a shared machine disturbs less than wall
time. Each side first runs a few untimed updates so the numba caches of its env kernels are
filled.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "training_before_after.md"
METRICS = ("f1", "f1_at_k", "auroc", "mae", "l1_sum")

CHILD = r"""
import dataclasses, json, sys, tempfile, time
import torch
torch.set_num_threads(1)
import training.online as on
from training.online import OnlineConfig
seed, steps, clock, device = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
tick = time.process_time if clock == "cpu" else time.perf_counter
spent = {"loop": 0.0, "eval": 0.0}
def timed(fn, key):
    def inner(*a, **k):
        t0 = tick()
        try:
            return fn(*a, **k)
        finally:
            spent[key] += tick() - t0
    return inner
with tempfile.TemporaryDirectory() as tmp:
    base = dataclasses.replace(
        OnlineConfig(), rerun="none", progress=False, run_root=tmp, device=device
    )
    on.train_online(dataclasses.replace(base, steps=4, name="warm", seed=seed))
    loop_class = getattr(on, "_Loop", None)  # revisions before the loop timed itself
    if loop_class is not None:
        loop_class.run = timed(loop_class.run, "loop")
        loop_class._evaluate = timed(loop_class._evaluate, "eval")
    res = on.train_online(dataclasses.replace(base, steps=steps, name="run", seed=seed))
if loop_class is None:  # TrainResult.seconds: the loop without its held-out evaluations
    loop = res.seconds["loop_cpu" if clock == "cpu" else "loop"]
else:
    loop = spent["loop"] - spent["eval"]
final = {k: float(v) for k, v in res.final_eval.items()}
print(json.dumps({"updates_per_s": steps / loop, "final": final}))
"""


def export(rev: str, dest: Path) -> Path:
    """The tree of ``rev`` (git archive) under ``dest``."""
    tar = dest / "base.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(tar), rev], check=True)
    with tarfile.open(tar) as t:
        t.extractall(dest / "tree", filter="data")
    return dest / "tree"


def run(tree: Path, seed: int, steps: int, clock: str, device: str) -> dict:
    """One training run with the code of ``tree``, in a fresh process."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(seed), str(steps), clock, device],
        cwd=tree, env=env, capture_output=True, text=True, check=False,
    )  # fmt: skip
    if out.returncode != 0:
        raise RuntimeError(f"training in {tree} failed:\n{out.stderr[-3000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    """Run the comparison, print the table and write it to benchmarks/results/."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", default="81294ba", help="git revision to compare against")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    parser.add_argument("--device", default="auto", help="auto | cpu | cuda (as swarmgraph train)")
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args()
    rows, ratios = [], []
    with tempfile.TemporaryDirectory() as tmp:
        base = export(args.base, Path(tmp))
        for k, seed in enumerate(args.seeds):
            order = [("before", base), ("after", ROOT)]
            res = dict((name, run(tree, seed, args.steps, args.clock, args.device))
                       for name, tree in (order if k % 2 == 0 else order[::-1]))  # fmt: skip
            ratio = res["after"]["updates_per_s"] / res["before"]["updates_per_s"]
            ratios.append(ratio)
            for name in ("before", "after"):
                r = res[name]
                cells = " | ".join(f"{r['final'][m]:.4f}" for m in METRICS)
                rows.append(f"| {seed} | {name} | {r['updates_per_s']:.1f} | {cells} |")
            rows.append(f"| {seed} | after / before | **{ratio:.2f}×** | | | | | |")
            print("\n".join(rows[-3:]), flush=True)
    seeds = " ".join(map(str, args.seeds))
    cmd = (f".venv/bin/python benchmarks/training_before_after.py --base {args.base} "
           f"--seeds {seeds} --steps {args.steps} --clock {args.clock}"
           + ("" if args.device == "auto" else f" --device {args.device}"))  # fmt: skip
    text = "\n".join([
        "# Default `swarmgraph train`: before / after",
        "",
        f"Command: `{cmd}`",
        "",
        f"Before = `{args.base}`, after = the working tree; one fresh process per run, "
        f"alternating order; updates/s over the training loop without its held-out evaluations "
        f"({args.clock} clock). Held-out metrics: the final evaluation of each run.",
        "",
        "| seed | code | updates/s | " + " | ".join(METRICS) + " |",
        "|---|---|---|" + "---|" * len(METRICS),
        *rows,
        "",
        f"Speed-up: median {statistics.median(ratios):.2f}×, range "
        f"{min(ratios):.2f}–{max(ratios):.2f}× over {len(ratios)} seeds.",
        "",
    ])  # fmt: skip
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
