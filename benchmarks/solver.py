"""Benchmark identifier.solve_graph: ms/iteration (no-grad, with backward) against the
memory-bandwidth bound, saved backward memory, and cvxpy (Clarabel) to a 1e-6 objective gap.

Run: .venv/bin/python benchmarks/solver.py   (writes benchmarks/results/solver.md)
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
import torch

from identifier import objective, solve_graph
from identifier.edges import pairwise_sq_dists

OUT = Path(__file__).parent / "results" / "solver.md"


def problem(n: int, dtype: torch.dtype) -> torch.Tensor:
    g = torch.Generator().manual_seed(n)
    x = torch.randn(1, n, 4, 2, generator=g, dtype=dtype)
    return pairwise_sq_dists(x) / 8.0


def best(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def read_bound(dist: torch.Tensor) -> float:
    """Seconds to read the n×n array once (a full reduction, best of many)."""
    return best(lambda: dist.sum(), 30)


def nograd_ms(dist: torch.Tensor, k_lo: int, k_hi: int) -> float:
    def run(k: int) -> None:
        with torch.no_grad():
            solve_graph(dist, 1.0, 1.0, iterations=k, tol=0.0)

    run(k_lo)
    return 1e3 * (best(lambda: run(k_hi), 3) - best(lambda: run(k_lo), 3)) / (k_hi - k_lo)


def backward_stats(dist: torch.Tensor, k: int) -> tuple[float, float]:
    """(ms per iteration forward+backward, saved bytes per n² per iteration)."""
    n = dist.shape[-1]
    saved = [0]

    def pack(t: torch.Tensor) -> torch.Tensor:
        saved[0] += t.numel() * t.element_size()
        return t

    def run() -> None:
        d = dist.clone().requires_grad_(True)
        a = torch.tensor(1.0, dtype=dist.dtype, requires_grad=True)
        with torch.autograd.graph.saved_tensors_hooks(pack, lambda t: t):
            adj = solve_graph(d, a, 1.0, iterations=k, tol=0.0)
        adj.sum().backward()

    saved[0] = 0
    run()
    per = saved[0] / (k * n * n)
    return 1e3 * best(run, 2) / k, per


def cvxpy_vs_ours(n: int) -> tuple[float, float, int]:
    import cvxpy as cp

    dist = problem(n, torch.float64)[0]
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
        k = int(k * 1.25) + 1
    t_ours = best(lambda: solve_graph(dist, 1.0, 1.0, iterations=k, tol=0.0), 3)
    return t_cvx, t_ours, k


def main() -> None:
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    rows = []
    for n in (50, 200, 1000, 3000):
        for dtype in (torch.float32, torch.float64):
            dist = problem(n, dtype)
            bound = 1e3 * read_bound(dist[0])
            k_hi = {50: 400, 200: 200, 1000: 60, 3000: 20}[n]
            ng = nograd_ms(dist, 5, k_hi)
            if n <= 1000:
                bw, per = backward_stats(dist, {50: 100, 200: 50, 1000: 10}[n])
                bw_s, per_s = f"{bw:.3f}", f"{per:.2f}"
            else:
                bw_s = per_s = "skipped (>1 GB saved per 10 iters)"
            name = str(dtype).replace("torch.", "")
            rows.append(
                f"| {n} | {name} | {bound:.4f} | {ng:.4f} | {ng / bound:.1f}x | {bw_s} | {per_s} |"
            )
            print(rows[-1], flush=True)
    cv = []
    for n in (50, 200):
        t_cvx, t_ours, k = cvxpy_vs_ours(n)
        cv.append(
            f"| {n} | {t_cvx * 1e3:.1f} | {t_ours * 1e3:.2f} ({k} iterations) "
            f"| {t_cvx / t_ours:.0f}x |"
        )
        print(cv[-1], flush=True)
    text = "\n".join(
        [
            "# solve_graph benchmark",
            "",
            "Command: `.venv/bin/python benchmarks/solver.py` (1 thread, flush-denormal on).",
            "",
            "| n | dtype | read n×n once (ms) | no-grad ms/iter | ratio "
            "| fwd+bwd ms/iter | saved bytes/n²/iter |",
            "|---|---|---|---|---|---|---|",
            *rows,
            "",
            "Time to a relative objective gap ≤ 1e-6 (float64, α = β = 1):",
            "",
            "| n | cvxpy + Clarabel (ms) | solve_graph (ms) | speed-up |",
            "|---|---|---|---|",
            *cv,
            "",
        ]
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
