"""Algorithm 1: exactness against cvxpy, invariants, gradients, warm starts, validation."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from identifier import SolverState, solve_graph
from identifier.edges import pairwise_sq_dists
from identifier.solver import objective


def _problem(n: int, seed: int, batch: int = 1, dtype=torch.float64) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(batch, n, 4, 1, generator=g, dtype=dtype)
    return pairwise_sq_dists(x)


def _cvxpy_reference(dist: torch.Tensor, alpha: float, beta: float) -> np.ndarray:
    cp = pytest.importorskip("cvxpy")
    n = dist.shape[-1]
    iu = np.triu_indices(n, 1)
    y = dist.numpy()[iu]
    m = len(y)
    s = np.zeros((n, m))
    s[iu[0], np.arange(m)] = 1.0
    s[iu[1], np.arange(m)] = 1.0
    w = cp.Variable(m)
    cost = 2 * y @ w + beta * cp.sum_squares(w) - alpha * cp.sum(cp.log(s @ w))
    cp.Problem(cp.Minimize(cost), [w >= 0]).solve(
        solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12
    )
    adj = np.zeros((n, n))
    adj[iu] = np.maximum(w.value, 0.0)
    return adj + adj.T


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("n", [10, 30, 50])
def test_matches_cvxpy(n: int) -> None:
    dist = _problem(n, seed=n)[0]
    alpha, beta = 1.0, 0.5
    adj = solve_graph(dist, alpha, beta, iterations=20000, tol=1e-12)
    ref = torch.from_numpy(_cvxpy_reference(dist, alpha, beta))
    f, f_ref = objective(adj, dist, alpha, beta), objective(ref, dist, alpha, beta)
    assert abs(f - f_ref) <= 1e-6 * abs(f_ref)
    assert torch.linalg.norm(adj - ref) <= 1e-6 * torch.linalg.norm(ref)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_output_properties_and_batch(dtype: torch.dtype) -> None:
    dist = _problem(12, seed=1, batch=3, dtype=dtype)
    alpha = torch.tensor([0.5, 1.0, 2.0], dtype=dtype)
    beta = torch.tensor([0.1, 1.0, 0.3], dtype=dtype)
    adj, st = solve_graph(dist, alpha, beta, iterations=300, return_state=True)
    assert adj.dtype == dtype and adj.shape == (3, 12, 12)
    assert torch.equal(adj, adj.transpose(1, 2))
    assert (adj >= 0).all() and (torch.diagonal(adj, dim1=1, dim2=2) == 0).all()
    assert isinstance(st, SolverState) and st.iterations.dtype == torch.int64
    for b in range(3):
        one = solve_graph(dist[b], alpha[b], beta[b], iterations=300)
        assert torch.allclose(one, adj[b], rtol=1e-5, atol=1e-6)


def test_permutation_equivariance() -> None:
    dist = _problem(15, seed=2)[0]
    perm = torch.randperm(15, generator=torch.Generator().manual_seed(0))
    adj = solve_graph(dist, 1.0, 0.5, iterations=3000, tol=1e-10)
    adj_p = solve_graph(dist[perm][:, perm], 1.0, 0.5, iterations=3000, tol=1e-10)
    assert torch.allclose(adj_p, adj[perm][:, perm], atol=1e-9)


def test_objective_non_increasing_to_optimum_and_finite() -> None:
    dist = _problem(20, seed=3)[0]
    vals = [
        objective(solve_graph(dist, 1.0, 0.5, iterations=k, tol=0.0), dist, 1.0, 0.5)
        for k in (1, 50, 500)
    ]
    assert all(torch.isfinite(v) for v in vals)
    assert vals[2] <= vals[1] + 1e-9
    empty = torch.zeros(20, 20, dtype=torch.float64)
    assert torch.isfinite(objective(empty, dist, 1.0, 0.5))


def test_gradcheck_through_unrolled_iterations() -> None:
    g = torch.Generator().manual_seed(4)
    x = torch.randn(1, 5, 3, 1, generator=g, dtype=torch.float64, requires_grad=True)
    alpha = torch.tensor(1.0, dtype=torch.float64, requires_grad=True)
    beta = torch.tensor(0.5, dtype=torch.float64, requires_grad=True)

    # A fixed dual start: the default start is data-driven but deliberately not differentiated.
    lam = torch.full((1, 5), 3.0, dtype=torch.float64)
    start = SolverState(
        lam, lam, torch.ones(1, dtype=torch.float64), torch.zeros(1), torch.zeros(1)
    )

    def fn(pos, a, b):
        return solve_graph(pairwise_sq_dists(pos), a, b, iterations=5, tol=0.0, state=start)

    assert torch.autograd.gradcheck(fn, (x, alpha, beta), eps=1e-6, atol=1e-5)


@pytest.mark.parametrize("grad_iterations", [None, 3])
def test_gradients_reach_inputs(grad_iterations: int | None) -> None:
    dist = _problem(10, seed=5)[0].requires_grad_(True)
    alpha = torch.tensor(1.0, dtype=torch.float64, requires_grad=True)
    beta = torch.tensor(0.5, dtype=torch.float64, requires_grad=True)
    adj = solve_graph(dist, alpha, beta, iterations=50, grad_iterations=grad_iterations)
    (adj * torch.arange(100.0, dtype=torch.float64).view(10, 10)).sum().backward()
    for t in (dist, alpha, beta):
        assert t.grad is not None and torch.isfinite(t.grad).all() and t.grad.abs().sum() > 0


def test_warm_start_needs_fewer_iterations() -> None:
    g = torch.Generator().manual_seed(6)
    x = torch.randn(40, 8, 2, generator=g, dtype=torch.float64)
    x_next = x + 0.01 * torch.randn(40, 8, 2, generator=g, dtype=torch.float64)
    dist0, dist1 = pairwise_sq_dists(x[None]), pairwise_sq_dists(x_next[None])
    # tol is the relative KKT residual since issue 15 (it was the relative change of λ): 1e-3
    # stops this problem at a 1e-7 objective gap, tighter than the old 1e-5 (1e-6 cold, 5e-5
    # warm), in 5233 / 633 iterations (the old test's 5000-iteration cap is raised to match).
    kw = {"iterations": 20000, "tol": 1e-3, "return_state": True}
    _, st0 = solve_graph(dist0, 1.0, 0.3, **kw)  # type: ignore[call-overload]
    _, cold = solve_graph(dist1, 1.0, 0.3, **kw)  # type: ignore[call-overload]
    _, warm = solve_graph(dist1, 1.0, 0.3, state=st0.restart(), **kw)  # type: ignore[call-overload]
    assert bool(cold.converged.all()) and bool(warm.converged.all())
    assert int(warm.iterations) < int(cold.iterations)


def test_resume_continues_exactly() -> None:
    dist = _problem(10, seed=7)
    full = solve_graph(dist, 1.0, 0.5, iterations=40, tol=0.0)
    _, st = solve_graph(dist, 1.0, 0.5, iterations=15, tol=0.0, return_state=True)
    rest = solve_graph(dist, 1.0, 0.5, iterations=25, tol=0.0, state=st)
    assert torch.allclose(full, rest, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dist": torch.ones(3, 4, dtype=torch.float64)}, "dist must be square"),
        ({"dist": torch.tensor([[0.0, 1.0], [2.0, 0.0]])}, "dist must be symmetric"),
        ({"dist": -torch.ones(3, 3)}, "dist must be non-negative"),
        ({"dist": torch.full((3, 3), float("nan"))}, "dist must be finite"),
        ({"dist": torch.zeros(1, 1)}, "n = 1"),
        ({"alpha": 0.0}, r"alpha must be > 0, got 0\.0"),
        ({"beta": -1.0}, r"beta must be > 0, got -1\.0"),
        ({"alpha": float("inf")}, "alpha must be finite"),
    ],
)
def test_invalid_input(kwargs: dict, match: str) -> None:
    args = {"dist": _problem(3, seed=0)[0], "alpha": 1.0, "beta": 1.0} | kwargs
    with pytest.raises(ValueError, match=match):
        solve_graph(args["dist"], args["alpha"], args["beta"])
