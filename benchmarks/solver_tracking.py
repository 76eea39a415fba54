"""Warm-started tracking for benchmarks/solver.py: iterations to a 1e-3 objective gap on sliding
flocking windows, per dual start (random, 1.5 × k-th-NN, mean-field, previous window)."""

from __future__ import annotations

import torch

from identifier import SolverState, solve_graph
from identifier.edges import pairwise_sq_dists
from identifier.solver import objective

DEGREE = 5  # target degree of the tracking problem (θ set from the first window)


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
