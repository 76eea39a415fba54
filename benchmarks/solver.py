"""Benchmark identifier.solve_graph / solve_graph_knn (writes benchmarks/results/solver.md).

Sections: no-grad ms/iteration (eager, compiled, C++ backend) against the memory-bandwidth bound
measured in the same run (time to read the n×n array once); forward+backward ms/iteration and
saved bytes per n² per iteration (saved_tensors_hooks); cvxpy (Clarabel) vs ours to a 1e-6
objective gap; iterations to a 1e-3 gap on sliding flocking windows (random / 1.5×kNN /
mean-field / warm start); the kNN-restricted solver (error vs full, time at n = 10⁴, 10⁵).

Run: .venv/bin/python benchmarks/solver.py [--quick]   (1 thread, flush-denormal on)
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
import torch

from identifier import SolverState, objective, solve_graph, solve_graph_knn, solver_cpp, to_dense
from identifier.edges import pairwise_sq_dists

OUT = Path(__file__).parent / "results" / "solver.md"
DEGREE = 5  # target degree of the tracking problem (θ set from the first window)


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


def nograd_ms(dist: torch.Tensor, k_lo: int, k_hi: int, compiled: bool | str) -> float:
    def run(k: int) -> None:
        with torch.no_grad():
            solve_graph(dist, 1.0, 1.0, iterations=k, tol=0.0, compiled=compiled)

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
        k = int(k * 1.1) + 1
    t_ours = best(lambda: solve_graph(dist, 1.0, 1.0, iterations=k, tol=0.0, compiled=True), 5)
    return t_cvx, t_ours, k


def flock(n: int, steps: int, g: torch.Generator) -> torch.Tensor:
    """(steps, n, 2) slowly drifting flock positions (m): common velocity + jitter + random walk."""
    pos = torch.rand(n, 2, generator=g, dtype=torch.float64) * (n / 4.0) ** 0.5
    vel = 0.5 * torch.randn(1, 2, generator=g, dtype=torch.float64) + 0.1 * torch.randn(
        n, 2, generator=g, dtype=torch.float64
    )
    out = []
    for _ in range(steps):
        vel = vel + 0.05 * torch.randn(n, 2, generator=g, dtype=torch.float64)
        pos = pos + 0.04 * vel
        out.append(pos)
    return torch.stack(out)


def iters_to_gap(dist, a, b, f_star, start: SolverState, cap: int = 3000) -> int:
    """Iterations of Algorithm 1 from ``start`` until the relative objective gap is ≤ 1e-3."""
    st, k = start, 0
    while k < cap:
        step = 1 if k < 60 else 10
        adj, st = solve_graph(dist, a, b, iterations=step, tol=0.0, state=st, return_state=True)
        k += step
        if float(objective(adj, dist, a, b)) - f_star <= 1e-3 * abs(f_star):
            return k
    return cap


def tracking(n: int, windows: int) -> dict[str, list[int]]:
    from identifier.solver import dual_init
    from identifier.solver_knn import theta_for_degree

    g = torch.Generator().manual_seed(0)
    traj = flock(n, windows + 10, g)
    res: dict[str, list[int]] = {"random": [], "1.5x kNN": [], "mean-field": [], "warm": []}
    prev, a = None, None
    for w in range(windows):
        dist = pairwise_sq_dists(traj[w : w + 10].transpose(0, 1)[None])  # (1, n, n)
        if a is None:
            ys = torch.sort(dist, -1).values[..., 1:]
            theta = float(theta_for_degree(ys, DEGREE))
            a = b = 1.0 / theta
        _, ref = solve_graph(dist, a, b, iterations=20000, tol=1e-10, return_state=True)
        f_star = float(objective(solve_graph(dist, a, b, iterations=1, state=ref), dist, a, b))

        def cold(lam: torch.Tensor) -> SolverState:
            one = torch.ones(1, dtype=torch.float64)
            return SolverState(lam, lam.clone(), one, one.long(), one.bool())

        kth = torch.sort(dist, -1).values[..., DEGREE]
        starts = {  # random: U[0, 1) in the normalised units of (1, 1, θY), as the authors' code
            "random": cold(torch.rand(1, n, generator=g, dtype=torch.float64) / theta),
            "1.5x kNN": cold(1.5 * kth),
            "mean-field": cold(dual_init(dist, torch.tensor([a]), torch.tensor([b]))),
        }
        if prev is not None:
            starts["warm"] = prev.restart()
        for name, s in starts.items():
            res[name].append(iters_to_gap(dist, a, b, f_star, s))
        _, prev = solve_graph(dist, a, b, iterations=5000, tol=1e-6, return_state=True)
    return res


def knn_section(quick: bool) -> list[str]:
    rows = []
    g = torch.Generator().manual_seed(1)
    x = torch.rand(1000, 2, generator=g, dtype=torch.float64) * 15.0
    graph = solve_graph_knn(x, k_prime=20, degree=10, iterations=10000, tol=1e-10)
    a, b = float(graph.alpha[0]), float(graph.beta[0])
    full = solve_graph(pairwise_sq_dists(x[None, :, None]), a, b, iterations=30000, tol=1e-10)[0]
    err = float(torch.linalg.norm(to_dense(graph) - full) / torch.linalg.norm(full))
    deg = float((full > 1e-6 * full.max()).sum(-1).double().mean())
    its = int(graph.state.iterations[0])
    rows.append(f"| 1000 (float64, k=10, k′=20) | error vs full solver {100 * err:.2e} % "
                f"| avg degree {deg:.2f} | {its} iterations |")  # fmt: skip
    for n in (10_000,) if quick else (10_000, 100_000):
        x = torch.rand(n, 2, generator=g) * (n / 4.0) ** 0.5
        t0 = time.perf_counter()
        graph = solve_graph_knn(x, k_prime=20, degree=10, iterations=2000, tol=1e-5)
        t = time.perf_counter() - t0
        rows.append(f"| {n} (float32, 2-D, k′=20) | {t:.2f} s total (kNN search + solve) "
                    f"| {graph.weight.numel()} candidate edges "
                    f"| {int(graph.state.iterations[0])} iterations |")  # fmt: skip
        print(rows[-1], flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short run (no n=3000, no 1e5)")
    quick = parser.parse_args().quick
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    rows = []
    sizes = (200, 1000) if quick else (50, 200, 1000, 3000)
    for dtype in (torch.float32, torch.float64):
        t0 = time.perf_counter()
        solve_graph(problem(64, dtype), 1.0, 1.0, iterations=8, compiled=True)
        print(f"compile {dtype}: {time.perf_counter() - t0:.1f} s", flush=True)
    t0 = time.perf_counter()
    solver_cpp.load()  # builds unless torch's on-disk extension cache already holds this source
    t_cpp = time.perf_counter() - t0
    print(f"C++ backend build/load: {t_cpp:.1f} s", flush=True)
    for n in sizes:
        for dtype in (torch.float32, torch.float64):
            dist = problem(n, dtype)
            bound = 1e3 * best(lambda d=dist: d.sum(), 30)
            k_hi = {50: 400, 200: 200, 1000: 104, 3000: 24}[n]
            eager = nograd_ms(dist, 8, k_hi, compiled=False)
            comp = nograd_ms(dist, 8, k_hi, compiled=True)
            cpp = nograd_ms(dist, 8, k_hi, compiled="cpp")
            bw, per = backward_stats(dist, {50: 100, 200: 50, 1000: 10, 3000: 4}[n])
            name = str(dtype).replace("torch.", "")
            rows.append(
                f"| {n} | {name} | {bound:.4f} | {eager:.4f} ({eager / bound:.1f}x) "
                f"| {comp:.4f} ({comp / bound:.1f}x) | {cpp:.4f} ({cpp / bound:.2f}x) "
                f"| {bw:.3f} | {per:.2f} |"
            )
            print(rows[-1], flush=True)
    cv = []
    for n in (50, 200):
        t_cvx, t_ours, k = cvxpy_vs_ours(n)
        cv.append(f"| {n} | {t_cvx * 1e3:.1f} | {t_ours * 1e3:.2f} ({k} iterations) "
                  f"| {t_cvx / t_ours:.0f}x |")  # fmt: skip
        print(cv[-1], flush=True)
    tr = tracking(100 if quick else 200, 4 if quick else 8)
    trows = [
        f"| {name} | {np.median(v):.0f} | {min(v)}–{max(v)} | {len(v)} |" for name, v in tr.items()
    ]
    print("\n".join(trows), flush=True)
    kn = knn_section(quick)
    text = "\n".join(
        [
            "# solve_graph benchmark",
            "",
            f"Command: `.venv/bin/python benchmarks/solver.py{' --quick' if quick else ''}` "
            "(1 thread, flush-denormal on; shared 2-core machine, ratios are same-run).",
            "",
            "No-grad ms/iteration against the bound (time to read the n×n array once, best of 30), "
            "eager loop, `compiled=True` (torch.compile inductor, blocks of 8 iterations) and "
            '`compiled="cpp"` (C++ kernel running the whole loop, reads the upper triangle only; '
            f"build/load this run {t_cpp:.1f} s, a cold build ≈35 s, cached on disk after); "
            "fwd+bwd with full unrolling; saved bytes per n² per iteration via "
            "`saved_tensors_hooks` (including the one-off read-out).",
            "",
            "| n | dtype | read n×n once (ms) | eager ms/iter (ratio) | compiled ms/iter (ratio) "
            "| cpp ms/iter (ratio) | fwd+bwd ms/iter | saved bytes/n²/iter |",
            "|---|---|---|---|---|---|---|---|",
            *rows,
            "",
            "Time to a relative objective gap ≤ 1e-6 (float64, α = β = 1, ours compiled):",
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
            "kNN-restricted solver (`solve_graph_knn`, eager):",
            "",
            "| case | result | | |",
            "|---|---|---|---|",
            *kn,
            "",
        ]
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(text)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
