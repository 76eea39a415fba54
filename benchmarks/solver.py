"""Benchmark the dense solver ``identifier.solve_graph`` (writes benchmarks/results/solver.md).

Sections, every speed next to a baseline measured in the same run:
  * no-grad ms/iteration of each back-end (the default ``auto``, ``eager``, ``compile``)
    against the memory-bandwidth bound (time to read the n × n array once);
  * forward + backward ms/iteration of the unrolled solver (default and eager) and the bytes it
    saves for the backward pass per n² per iteration (``saved_tensors_hooks``);
  * a fresh process's first n = 1000 solve (500 iterations), import included;
  * cvxpy (Clarabel) against the default solver to a 1e-6 objective gap;
  * iterations to a 1e-3 gap on sliding flocking windows per dual start (random, 1.5 × kNN,
    mean-field, warm).

Run: .venv/bin/python benchmarks/solver.py [--quick] [--device cuda] [--out PATH]
(1 thread, flush-denormal on; on CUDA the default back-end is the eager loop.)
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import torch
from solver_tracking import DEGREE, tracking

from identifier import SolverState, solve_graph
from identifier.edges import pairwise_sq_dists
from identifier.solver import objective

OUT = Path(__file__).parent / "results" / "solver.md"
FIRST_SOLVE = """
import time; t0 = time.perf_counter()
import torch; from identifier import solve_graph; from identifier.edges import pairwise_sq_dists
g = torch.Generator().manual_seed(1000)
d = pairwise_sq_dists(torch.randn(1, 1000, 4, 2, generator=g)) / 8.0
solve_graph(d, 1.0, 1.0, iterations=500, tol=0.0)
print(time.perf_counter() - t0)
"""


def problem(n: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    g = torch.Generator().manual_seed(n)
    x = torch.randn(1, n, 4, 2, generator=g, dtype=dtype)
    return (pairwise_sq_dists(x) / 8.0).to(device)


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def best(fn, reps: int, device: torch.device) -> float:
    """Best of ``reps`` timings in seconds: CPU time on CPU (a shared machine disturbs it less
    than wall time; torch runs one thread), wall time after a sync on CUDA."""
    clock = time.perf_counter if device.type == "cuda" else time.process_time
    times = []
    for _ in range(reps):
        sync(device)
        t0 = clock()
        fn()
        sync(device)
        times.append(clock() - t0)
    return min(times)


def warm_state(dist: torch.Tensor) -> SolverState:
    """A fixed dual start (λ = 1), so timed solves skip the data-driven start's partial sort."""
    n = dist.shape[-1]
    lam = torch.ones(1, n, dtype=dist.dtype, device=dist.device)
    one = torch.ones(1, dtype=dist.dtype, device=dist.device)
    return SolverState(lam, lam, one, one.long(), one.bool())


def nograd_ms(dist: torch.Tensor, k_lo: int, k_hi: int, method: str) -> float:
    """ms per iteration: the difference of two solves (k_hi, k_lo iterations), so fixed costs
    (validation, dual start, read-out) cancel."""

    st = warm_state(dist)

    def run(k: int) -> None:
        with torch.no_grad():
            solve_graph(dist, 1.0, 1.0, iterations=k, tol=0.0, state=st, method=method)  # type: ignore[call-overload]

    run(k_lo)
    dev = dist.device
    return 1e3 * (best(lambda: run(k_hi), 5, dev) - best(lambda: run(k_lo), 5, dev)) / (k_hi - k_lo)


def backward_stats(dist: torch.Tensor, k: int, method: str) -> tuple[float, float]:
    """(ms per iteration forward+backward, saved bytes per n² per iteration), full unrolling."""
    n = dist.shape[-1]
    saved = [0]
    st = warm_state(dist)

    def pack(t: torch.Tensor) -> torch.Tensor:
        saved[0] += t.numel() * t.element_size()
        return t

    def run() -> None:
        d = dist.clone().requires_grad_(True)
        a = torch.tensor(1.0, dtype=dist.dtype, device=dist.device, requires_grad=True)
        with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
            adj = solve_graph(d, a, 1.0, iterations=k, tol=0.0, state=st, method=method)  # type: ignore[call-overload]
        adj.sum().backward()

    run()
    per = saved[0] / (k * n * n)
    return 1e3 * best(run, 2, dist.device) / k, per


def first_solve_s(reps: int) -> list[float]:
    """Wall seconds of a fresh process's import + first n = 1000, 500-iteration solve."""
    out = []
    for _ in range(reps):
        res = subprocess.run([sys.executable, "-c", FIRST_SOLVE], capture_output=True, text=True)
        out.append(float(res.stdout.strip().splitlines()[-1]))
    return out


def cvxpy_vs_ours(n: int) -> tuple[float, float, int]:
    import cvxpy as cp

    dist = problem(n, torch.float64, torch.device("cpu"))[0]
    iu = np.triu_indices(n, 1)
    y = dist.numpy()[iu]
    m = len(y)
    s = np.zeros((n, m))
    s[iu[0], np.arange(m)] = 1.0
    s[iu[1], np.arange(m)] = 1.0
    w = cp.Variable(m)
    prob = cp.Problem(cp.Minimize(2 * y @ w + cp.sum_squares(w) - cp.sum(cp.log(s @ w))), [w >= 0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        prob.solve(solver=cp.CLARABEL, tol_gap_rel=1e-9, tol_gap_abs=1e-9, tol_feas=1e-9)
        t_cvx = time.perf_counter() - t0
    f_star = min(
        float(prob.value),
        float(objective(solve_graph(dist, 1.0, 1.0, iterations=20000, tol=1e-13), dist, 1.0, 1.0)),
    )
    k = 5
    while True:
        adj = solve_graph(dist, 1.0, 1.0, iterations=k, tol=0.0)
        if (float(objective(adj, dist, 1.0, 1.0)) - f_star) <= 1e-6 * abs(f_star):
            break
        k = int(k * 1.1) + 1
    t_ours = best(lambda: solve_graph(dist, 1.0, 1.0, iterations=k, tol=0.0), 5, dist.device)
    return t_cvx, t_ours, k


K_HI = {50: 2000, 200: 1000, 1000: 200, 3000: 60}  # iterations dwarf the fixed costs
K_BWD = {50: 200, 200: 100, 1000: 20, 3000: 6}


def dense_rows(sizes: tuple[int, ...], device: torch.device) -> list[str]:
    """One table row per (n, dtype): bound, back-ends, fwd+bwd and saved bytes."""
    methods = ("auto", "eager", "compile")
    rows = []
    for n in sizes:
        for dtype in (torch.float32, torch.float64):
            dist = problem(n, dtype, device)
            bound = 1e3 * best(lambda d=dist: d.sum(), 30, device)
            ms = {m: nograd_ms(dist, 8, K_HI[n], m) for m in methods}
            fb_auto, per_auto = backward_stats(dist, K_BWD[n], "auto")
            fb_eager, per_eager = backward_stats(dist, K_BWD[n], "eager")
            cells = " | ".join(f"{ms[m]:.4f} ({ms[m] / bound:.2f}×)" for m in methods)
            rows.append(
                f"| {n} | {str(dtype)[6:]} | {bound:.4f} | {cells} | {fb_auto:.3f} "
                f"({fb_eager / fb_auto:.0f}× faster) | {per_auto:.3f} | {per_eager:.2f} |"
            )
            print(rows[-1], flush=True)
    return rows


def report(
    quick: bool, device: torch.device, rows: list[str], first: list[float], cv: list[str],
    trows: list[str],
) -> str:  # fmt: skip
    """The markdown of benchmarks/results/solver.md."""
    flags = " --quick" if quick else ""
    flags += "" if device.type == "cpu" else f" --device {device}"
    first_line = (
        f"A fresh process's import + first n = 1000 solve (500 iterations, float32, default "
        f"back-end): {', '.join(f'{t:.2f}' for t in first)} s wall over {len(first)} runs."
        if first else "First-solve timing: CPU only."
    )  # fmt: skip
    text = "\n".join([
        "# solve_graph benchmark",
        "",
        f"Command: `.venv/bin/python benchmarks/solver.py{flags}` (1 thread, flush-denormal on; "
        f"device {device}; shared machine, so compare the ratios, each measured in this run).",
        "",
        "No-grad ms/iteration (difference of two solves, so fixed costs cancel) and its ratio to "
        "the bound, the time to read the n × n array once (`dist.sum()`, best of 30), CPU time on "
        "CPU (from a fixed dual start). `auto` is "
        "the default (the native kernels on CPU); fwd+bwd: forward + backward ms/iteration of "
        "the unrolled default solver (and how many times faster than `eager`); saved bytes per "
        "n² per iteration for the backward pass (default / eager).",
        "",
        "| n | dtype | bound (ms) | auto ms/iter (× bound) | eager | compile | fwd+bwd ms/iter "
        "| saved B/n²/iter | eager saved |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        first_line,
        "",
        "Time to a relative objective gap ≤ 1e-6 (float64, α = β = 1, default back-end):",
        "",
        "| n | cvxpy + Clarabel (ms) | solve_graph (ms) | speed-up |",
        "|---|---|---|---|",
        *cv,
        "",
        "Iterations to a 1e-3 relative objective gap on sliding flocking windows "
        f"(n = {100 if quick else 200}, 10-step windows sliding by one step, θ for degree "
        f"{DEGREE}; warm = previous window's final state with the momentum restarted):",
        "",
        "| dual start | median | range | windows |",
        "|---|---|---|---|",
        *trows,
        "",
    ])  # fmt: skip
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="n ≤ 1000, fewer windows")
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    device = torch.device(args.device)
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    for dtype in (torch.float32, torch.float64):  # compile outside the timed sections
        solve_graph(problem(64, dtype, device), 1.0, 1.0, iterations=8, method="compile")
    rows = dense_rows((200, 1000) if args.quick else (50, 200, 1000, 3000), device)
    first = first_solve_s(3) if device.type == "cpu" else []
    cv = []
    for n in (50, 200):
        t_cvx, t_ours, k = cvxpy_vs_ours(n)
        cv.append(f"| {n} | {t_cvx * 1e3:.1f} | {t_ours * 1e3:.2f} ({k} iterations) "
                  f"| {t_cvx / t_ours:.0f}× |")  # fmt: skip
        print(cv[-1], flush=True)
    tr = tracking(100 if args.quick else 200, 4 if args.quick else 8)
    trows = [f"| {k} | {np.median(v):.0f} | {min(v)}–{max(v)} | {len(v)} |" for k, v in tr.items()]
    text = report(args.quick, device, rows, first, cv, trows)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
