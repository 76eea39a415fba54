"""Log-log scaling of the env step, the default dense solver and the kNN solver, with the bounds.

Writes docs/scaling.png and benchmarks/results/scaling.md; every number comes from this one run:
  * env step: ms per FlockingEnv step + scripted policy over 150-step episodes (constant
    spawn density above 200 robots, as benchmarks/env_step.py), CPU clock, best of 2 seeds;
  * dense solver: default ``solve_graph`` no-grad ms per iteration (difference of two solves)
    and its bandwidth bound, the time to read the n × n float32 array once;
  * kNN solver: default ``solve_graph_knn`` ms per iteration (difference of a long and a
    10-iteration solve, CPU clock) and its bound, the time to read its candidate arrays once
    (2E int32 ids + 2E float32 values).

Run: .venv/bin/python benchmarks/scaling.py [--quick] [--device cuda] [--only env]

``--only env`` reruns the env rows alone and redraws the figure with the solver rows of the
table already written (the table says which rows come from which run).
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

import torch

from identifier import SolverState, solve_graph, solve_graph_knn

HERE = Path(__file__).resolve().parent
FIGURE = HERE.parent / "docs" / "scaling.png"
TABLE = HERE / "results" / "scaling.md"


def cpu_best(fn, reps: int, device: torch.device) -> float:
    """Best of ``reps`` timings of ``fn`` in seconds (CPU clock on CPU, wall + sync on CUDA)."""
    clock = time.perf_counter if device.type == "cuda" else time.process_time
    out = []
    for _ in range(reps):
        if device.type == "cuda":
            torch.cuda.synchronize()
        t0 = clock()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize()
        out.append(clock() - t0)
    return min(out)


def env_ms(n: int, steps: int) -> float:
    """ms per env step + policy over a ``steps``-step episode (CPU clock; env_step.py's world)."""
    import env_step

    env_step.clock = time.process_time
    return min(env_step.time_env(n, seed=s, steps=steps)[0] for s in range(2))


def dense_ms(n: int, device: torch.device) -> tuple[float, float]:
    """(ms per no-grad iteration of the default solver, ms to read the n × n array once)."""
    g = torch.Generator().manual_seed(n)
    x = torch.randn(1, n, 8, generator=g)
    dist = ((x.unsqueeze(2) - x.unsqueeze(1)) ** 2).sum(-1).div(8.0).to(device)
    k_lo, k_hi = 8, max(60, min(2000, int(2e9 / n**2)))  # iterations dwarf the fixed costs
    lam = torch.ones(1, n, device=device)
    one = torch.ones(1, device=device)
    start = SolverState(lam, lam, one, one.long(), one.bool())  # fixed: no data-driven start

    def solve(k: int) -> None:
        with torch.no_grad():
            solve_graph(dist, 1.0, 1.0, iterations=k, tol=0.0, state=start)

    solve(k_lo)
    per = cpu_best(lambda: solve(k_hi), 3, device) - cpu_best(lambda: solve(k_lo), 3, device)
    return 1e3 * per / (k_hi - k_lo), 1e3 * cpu_best(lambda: dist.sum(), 20, device)


def knn_ms(n: int, device: torch.device) -> tuple[float, float]:
    """(ms per iteration of the default kNN solver, ms to read its candidate arrays once)."""
    g = torch.Generator().manual_seed(n)
    x = (torch.rand(n, 2, generator=g) * (n / 4.0) ** 0.5).to(device)
    t = {}
    k_hi = 10 + max(30, int(1e8 / (20 * n)))  # enough iterations to dwarf the timing noise
    for k in (10, k_hi):
        t[k] = cpu_best(lambda k=k: solve_graph_knn(x, k_prime=20, iterations=k, tol=0.0), 3,
                        device)  # fmt: skip
    graph = solve_graph_knn(x, k_prime=20, iterations=1)
    entries = 2 * graph.weight.numel()
    same_bytes = torch.zeros(2 * entries, dtype=torch.float32, device=device)  # ids + values
    bound = cpu_best(lambda: same_bytes.sum(), 10, device)
    return 1e3 * (t[k_hi] - t[10]) / (k_hi - 10), 1e3 * bound


def figure(
    series: dict[str, list[tuple[int, float]]], path: Path, device: torch.device, runs: str
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    styles = {
        "env step (ms/step)": ("C0", "-", "o"),
        "dense solver, default (ms/iteration)": ("C1", "-", "s"),
        "dense bound: read n×n once": ("C1", ":", None),
        "kNN solver, default (ms/iteration)": ("C2", "-", "^"),
        "kNN bound: read candidates once": ("C2", ":", None),
    }
    for name, pts in series.items():
        color, line, marker = styles[name]
        ax.loglog([p[0] for p in pts], [p[1] for p in pts], line, color=color, marker=marker,
                  label=name)  # fmt: skip
    ax.set_xlabel("robots n")
    ax.set_ylabel("milliseconds")
    ax.set_title(f"Scaling on this machine ({device}; {runs}, 1 thread)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def write_table(rows: list[str], command: str, device: torch.device, runs: str) -> None:
    """Write (and print) benchmarks/results/scaling.md: the ``command`` line and ``rows``."""
    text = "\n".join([
        "# Scaling: env step, dense solver, kNN solver",
        "",
        f"Command: {command} ({runs}, 1 thread, device "
        f"{device}, CPU clock on CPU); figure: `docs/scaling.png`.",
        "",
        "| what | n | ms (per step / per iteration) | bound (ms) | × bound |",
        "|---|---|---|---|---|",
        *rows,
        "",
    ])  # fmt: skip
    TABLE.write_text(text)
    print(text)


def kept_solver_rows(
    table: Path, series: dict[str, list[tuple[int, float]]]
) -> tuple[list[str], str]:
    """The solver rows of an earlier ``table`` (added to ``series``) and that run's command."""
    text = table.read_text()
    earlier = re.search(r"earlier run of (`[^`]*`)", text)  # a table of an --only env run
    command = earlier[1] if earlier else re.findall(r"`[^`]*`", text)[0]
    names = {
        "dense solver": ("dense solver, default (ms/iteration)", "dense bound: read n×n once"),
        "kNN solver": ("kNN solver, default (ms/iteration)", "kNN bound: read candidates once"),
    }
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 5 and cells[0] in names:
            it_name, bound_name = names[cells[0]]
            series[it_name].append((int(cells[1]), float(cells[2])))
            series[bound_name].append((int(cells[1]), float(cells[3])))
            rows.append(line)
    if not rows:
        raise SystemExit(f"--only env: no solver rows in {table}; run the full benchmark first")
    return rows, command


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes")
    parser.add_argument("--device", default="cpu", help="cpu or cuda (the solvers)")
    parser.add_argument(
        "--only", choices=("env",), help="rerun the env rows only; keep the table's solver rows"
    )
    args = parser.parse_args()
    device = torch.device(args.device)
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    env_sizes = (20, 200, 1000) if args.quick else (20, 50, 200, 1000, 3000, 10000)
    dense_sizes = (50, 200, 1000) if args.quick else (50, 200, 1000, 2000, 3000)
    knn_sizes = (10**3, 10**4) if args.quick else (10**3, 10**4, 10**5, 10**6)
    series: dict[str, list[tuple[int, float]]] = {k: [] for k in (
        "env step (ms/step)", "dense solver, default (ms/iteration)",
        "dense bound: read n×n once", "kNN solver, default (ms/iteration)",
        "kNN bound: read candidates once")}  # fmt: skip
    rows = []
    for n in env_sizes:
        series["env step (ms/step)"].append((n, env_ms(n, 150)))
        rows.append(f"| env step | {n} | {series['env step (ms/step)'][-1][1]:.3f} | | |")
        print(rows[-1], flush=True)
    if args.only == "env":
        kept, solver_command = kept_solver_rows(TABLE, series)
        dense_sizes, knn_sizes = (), ()
        rows += kept
    for n in dense_sizes:
        it, bound = dense_ms(n, device)
        series["dense solver, default (ms/iteration)"].append((n, it))
        series["dense bound: read n×n once"].append((n, bound))
        rows.append(f"| dense solver | {n} | {it:.4f} | {bound:.4f} | {it / bound:.2f}× |")
        print(rows[-1], flush=True)
    for n in knn_sizes:
        it, bound = knn_ms(n, device)
        series["kNN solver, default (ms/iteration)"].append((n, it))
        series["kNN bound: read candidates once"].append((n, bound))
        rows.append(f"| kNN solver | {n} | {it:.3f} | {bound:.3f} | {it / bound:.2f}× |")
        print(rows[-1], flush=True)
    runs = "env and solvers from two runs" if args.only == "env" else "one run"
    figure(series, FIGURE, device, runs)
    flags = " --quick" if args.quick else ""
    flags += "" if device.type == "cpu" else f" --device {device}"
    command = f"`.venv/bin/python benchmarks/scaling.py{flags}`"
    if args.only == "env":
        command = (f"{command[:-1]} --only env` (the env rows; the solver rows are those of "
                   f"an earlier run of {solver_command})")  # fmt: skip
    write_table(rows, command, device, runs)


if __name__ == "__main__":
    main()
