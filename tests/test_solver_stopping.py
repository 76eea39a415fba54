"""The stopping test is scale-free: "converged" means near-optimal in every back-end and unit.

Regression (issue 15, "the five worst", item 4): on squared distances in cm² instead of m² the
old test (relative change of λ, whose step 1/L does not follow the units of Y) stopped after one
iteration with ``converged=True`` and isolated nodes. The relative KKT residual of
:func:`identifier.solver_kernels.kkt_small` cannot be met by a graph with an isolated node.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from identifier import solve_graph, solve_graph_knn
from identifier import solver_kernels as K
from identifier.edges import pairwise_sq_dists
from identifier.solver import objective
from identifier.solver_knn import to_dense

SCALES = (1e-4, 1e-2, 1.0, 1e2, 1e4)  # distances in km²-like … cm² units of the same flock
ALPHA, BETA, TOL = 1.0, 1.0, 1e-4


def _positions() -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    return torch.rand(30, 2, generator=g, dtype=torch.float64) * 3.5  # metres


@pytest.fixture(scope="module")
def references() -> dict[float, float]:
    """Optimal objective per scale from cvxpy + Clarabel (independent of Algorithm 1)."""
    cp = pytest.importorskip("cvxpy")
    x = _positions()
    out = {}
    for s in SCALES:
        dist = (pairwise_sq_dists(x[None, :, None]) * s)[0].numpy()
        n = dist.shape[0]
        iu = np.triu_indices(n, 1)
        s_mat = np.zeros((n, len(iu[0])))
        s_mat[iu[0], np.arange(len(iu[0]))] = 1.0
        s_mat[iu[1], np.arange(len(iu[0]))] = 1.0
        w = cp.Variable(len(iu[0]))
        cost = 2 * dist[iu] @ w + BETA * cp.sum_squares(w) - ALPHA * cp.sum(cp.log(s_mat @ w))
        prob = cp.Problem(cp.Minimize(cost), [w >= 0])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate" at 1e-10
            prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
        assert prob.status in ("optimal", "optimal_inaccurate"), (s, prob.status)
        out[s] = float(prob.value)
    return out


def _solve(backend: str, s: float, dtype: torch.dtype) -> tuple[torch.Tensor, bool]:
    """(adjacency, converged) of one back-end on the flock at distance scale s."""
    x = _positions()
    dist = (pairwise_sq_dists(x[None, :, None]) * s)[0].to(dtype)
    kw = {"iterations": 3000 if backend == "compile" else 20000, "tol": TOL}
    if backend in ("eager", "cpp", "compile"):
        adj, st = solve_graph(dist, ALPHA, BETA, method=backend, return_state=True, **kw)  # type: ignore[call-overload]
    else:  # kNN solvers with k′ = n − 1: the full problem on the candidate-table code paths
        method = "eager" if backend == "knn-eager" else "cpp"
        arg = {"dist": dist} if backend != "knn-points" else {"points": (x * s**0.5).to(dtype)}
        graph = solve_graph_knn(**arg, k_prime=29, alpha=ALPHA, beta=BETA, method=method, **kw)  # type: ignore[arg-type]
        adj, st = to_dense(graph), graph.state
    return adj, bool(st.converged.all())


@pytest.mark.parametrize(
    ("backend", "dtype"),
    [
        ("eager", torch.float64),
        ("cpp", torch.float64),
        ("cpp", torch.float32),
        ("compile", torch.float64),
        ("knn-eager", torch.float64),
        ("knn-cpp", torch.float64),
        ("knn-points", torch.float64),
    ],
)
def test_converged_means_near_optimal_at_every_distance_scale(
    backend: str, dtype: torch.dtype, references: dict[float, float], monkeypatch
) -> None:
    monkeypatch.setattr(K, "COMPILE_BACKEND", "eager")  # dynamo tracing without code generation
    x = _positions()
    converged_at = []
    for s in SCALES:
        adj, converged = _solve(backend, s, dtype)
        if not converged:
            continue  # allowed (the iteration cap), as long as it is not reported as done
        converged_at.append(s)
        dist = (pairwise_sq_dists(x[None, :, None]) * s)[0]
        gap = (float(objective(adj.double(), dist, ALPHA, BETA)) - references[s]) / abs(
            references[s]
        )
        assert bool((adj.sum(-1) > 0).all()), f"scale {s}: converged with an isolated node"
        # a KKT residual of 1e-4 leaves a gap of order 1e-8; 1e-6 allows for Clarabel's accuracy
        assert gap <= (1e-6 if dtype == torch.float64 else 1e-5), f"scale {s}: gap {gap:.2e}"
    assert {1e-4, 1e-2, 1.0} <= set(converged_at)  # not vacuous: it does converge where it can
    if dtype == torch.float64 and backend != "compile":
        assert 1e2 in converged_at  # 5.5·10³ iterations here, within the cap
