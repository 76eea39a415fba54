"""Property-based tests (hypothesis) for the graph utilities, the metrics and the solver."""

from __future__ import annotations

import numpy as np
import torch
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import envs
from identifier import metrics, solve_graph
from identifier.solver import objective

SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def point_clouds(draw: st.DrawFn, min_n: int = 3, max_n: int = 12) -> np.ndarray:
    """(n, 2) positions in a 4 m box, at least 1 cm apart (well-posed distances)."""
    n = draw(st.integers(min_n, max_n))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    pos = rng.uniform(-2.0, 2.0, (n, 2))
    pos += 0.01 * np.arange(n)[:, None]  # distinct points
    return pos


def _sq_dists(pos: np.ndarray) -> torch.Tensor:
    t = torch.from_numpy(pos)
    return ((t[:, None] - t[None]) ** 2).sum(-1)


def _is_graph(adj: np.ndarray | torch.Tensor) -> bool:
    a = np.asarray(adj)
    return bool(
        np.all(np.isfinite(a)) and np.allclose(a, a.T) and np.all(a >= 0) and not np.diag(a).any()
    )


# ---------------------------------------------------------------------------- graph utilities


@SETTINGS
@given(point_clouds(), st.floats(0.3, 3.0))
def test_bump_adjacency_is_a_graph_and_equivariant(pos: np.ndarray, radius: float) -> None:
    adj = envs.bump_adjacency(envs.distances(pos), radius, 0.2, 0.1)
    assert _is_graph(adj)
    assert adj.max() <= 1.0
    perm = np.random.default_rng(0).permutation(len(pos))
    permuted = envs.bump_adjacency(envs.distances(pos[perm]), radius, 0.2, 0.1)
    np.testing.assert_allclose(permuted, adj[np.ix_(perm, perm)], atol=1e-12)


@SETTINGS
@given(point_clouds(), st.floats(0.3, 3.0))
def test_bump_weights_fall_with_distance(pos: np.ndarray, radius: float) -> None:
    dist = envs.distances(pos)
    adj = envs.bump_adjacency(dist, radius, 0.2, 0.1)
    iu = np.triu_indices(len(pos), 1)
    order = np.argsort(dist[iu], kind="stable")
    assert np.all(np.diff(adj[iu][order]) <= 1e-12)  # monotone non-increasing
    assert np.all(adj[iu][dist[iu] >= radius] == 0)


@SETTINGS
@given(st.integers(2, 15), st.floats(0.0, 1.0), st.integers(0, 10_000))
def test_erdos_renyi_and_laplacian(n: int, p: float, seed: int) -> None:
    adj = envs.erdos_renyi(n, p, np.random.default_rng(seed))
    assert _is_graph(adj) and set(np.unique(adj)) <= {0.0, 1.0}
    lap = envs.laplacian(adj)
    np.testing.assert_allclose(lap.sum(1), 0.0, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(lap) > -1e-9)
    np.testing.assert_array_equal(envs.to_adjacency(envs.edge_vector(adj), n), adj)


# ---------------------------------------------------------------------------- metrics


@st.composite
def graph_pairs(draw: st.DrawFn) -> tuple[torch.Tensor, torch.Tensor]:
    n = draw(st.integers(3, 10))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    true = np.triu((rng.random((n, n)) < 0.4) * rng.uniform(0.2, 1.0, (n, n)), 1)
    pred = np.triu(rng.random((n, n)), 1)
    return torch.from_numpy(pred + pred.T)[None], torch.from_numpy(true + true.T)[None]


@SETTINGS
@given(graph_pairs())
def test_metrics_are_permutation_invariant_and_bounded(pair: tuple) -> None:
    pred, true = pair
    perm = torch.from_numpy(np.random.default_rng(1).permutation(pred.shape[-1]))
    pp, tp = pred[:, perm][:, :, perm], true[:, perm][:, :, perm]
    for fn in (metrics.mae, metrics.l1_sum, metrics.f1_at_k, metrics.auroc, metrics.auprc):
        a, b = fn(pred, true), fn(pp, tp)
        torch.testing.assert_close(a, b, equal_nan=True)
    assert float(metrics.mae(pred, true)) >= 0
    for fn in (metrics.f1_at_k, metrics.auroc, metrics.auprc):
        value = float(fn(pred, true))
        assert np.isnan(value) or 0.0 <= value <= 1.0


@SETTINGS
@given(graph_pairs())
def test_a_perfect_prediction_scores_perfectly(pair: tuple) -> None:
    _, true = pair
    assert float(metrics.mae(true, true)) == 0.0
    assert float(metrics.l1_sum(true, true)) == 0.0
    if true.any():
        assert float(metrics.f1_at_k(true, true)) == 1.0
        assert float(metrics.auroc(true, true)) == 1.0 or not (true == 0).triu(1).any()
        assert float(metrics.f1(true, true, threshold=0.1)) == 1.0


# ---------------------------------------------------------------------------- solver


@SETTINGS
@given(point_clouds(), st.floats(0.05, 5.0), st.floats(0.05, 5.0))
def test_solution_is_a_graph_and_equivariant(pos: np.ndarray, alpha: float, beta: float) -> None:
    dist = _sq_dists(pos)
    w = solve_graph(dist, alpha, beta, iterations=400, tol=1e-10)
    assert _is_graph(w)
    perm = torch.from_numpy(np.random.default_rng(2).permutation(len(pos)))
    wp = solve_graph(dist[perm][:, perm], alpha, beta, iterations=400, tol=1e-10)
    torch.testing.assert_close(wp, w[perm][:, perm], atol=1e-9, rtol=1e-7)


@SETTINGS
@given(point_clouds(), st.floats(0.1, 4.0), st.floats(0.1, 4.0))
def test_scale_invariance_of_the_objective(pos: np.ndarray, alpha: float, beta: float) -> None:
    """(α, β, Z) solves as (1, 1, θZ) scaled by δ: θ = 1/√(αβ), δ = √(α/β)."""
    dist = _sq_dists(pos)
    theta, delta = 1.0 / np.sqrt(alpha * beta), np.sqrt(alpha / beta)
    w = solve_graph(dist, alpha, beta, iterations=2000, tol=1e-12)
    v = solve_graph(theta * dist, 1.0, 1.0, iterations=2000, tol=1e-12)
    torch.testing.assert_close(w, delta * v, atol=1e-7 * float(w.abs().max() + 1), rtol=1e-6)
    # The objective transforms the same way: F(δv; α, β, Z) = α F(v; 1, 1, θZ) − α n log δ.
    n = len(pos)
    lhs = objective(w[None], dist[None], alpha, beta)
    rhs = alpha * objective(v[None], (theta * dist)[None], 1.0, 1.0) - alpha * n * np.log(delta)
    torch.testing.assert_close(lhs, rhs, rtol=1e-8, atol=1e-8)


def _kkt_residual(w: torch.Tensor, dist: torch.Tensor, alpha: float, beta: float) -> float:
    """max over pairs of |min(w_ij, ∂F/∂w_ij)| for 2wᵀy + β‖w‖² − α1ᵀlog(Sw)."""
    deg = w.sum(-1)
    if not torch.all(deg > 0):
        return float("inf")  # an isolated node: the log-barrier is infinite there
    grad = 2 * dist + 2 * beta * w - alpha * (1 / deg[:, None] + 1 / deg[None, :])
    iu = torch.triu_indices(w.shape[0], w.shape[0], 1)
    return float(torch.minimum(w[iu[0], iu[1]], grad[iu[0], iu[1]]).abs().max())


STOPS_BEFORE_60 = np.array([[-0.09764789, 1.3756283], [-1.80694983, -0.91526651],
                            [-1.14373063, 1.10819988], [-1.87604968, -1.01312035],
                            [-0.32903746, 0.35052142]])  # fmt: skip
"""A drawn case (α = 2, β = 3) whose solver converges at iteration 59."""


@SETTINGS
@given(point_clouds(min_n=4), st.floats(0.2, 3.0), st.floats(0.2, 3.0))
@example(STOPS_BEFORE_60, 2.0, 3.0)
def test_kkt_residual_falls_with_iterations(pos: np.ndarray, alpha: float, beta: float) -> None:
    """Run to convergence, the KKT residual is < 1e-6 (scaled) and no node is isolated.

    The 1e-6 tolerance and the isolated-node assertion of the original test are restored. They
    had been loosened (1e-3, assertion dropped) because a fixed 1500 iterations is not enough
    for sparse problems (n = 4, α = β = 0.25 leaves a residual of 7e-5): the final iterate is
    now the solver's own converged one (relative KKT residual < 1e-9), which the scale-free
    stopping test makes meaningful. Early iterates (60, 250) may legitimately have isolated
    nodes (infinite residual), so the isolated-node assertion applies to the converged iterate.
    """
    dist = _sq_dists(pos)
    early = [
        _kkt_residual(solve_graph(dist, alpha, beta, iterations=k, tol=0.0), dist, alpha, beta)
        for k in (60, 250)
    ]
    w, state = solve_graph(dist, alpha, beta, iterations=100_000, tol=1e-9, return_state=True)
    assert bool(state.converged)
    assert torch.all(w.sum(-1) > 0), "isolated node after convergence"
    final = _kkt_residual(w, dist, alpha, beta)
    # Compared only with iterates before the converged one: where the stopping test fires
    # before 60 iterations, the fixed-60 run has gone past it and may be closer still (seen:
    # converged at 59 with 4.6e-9, the 60th iterate 2.0e-9, on main's solver too).
    if int(state.iterations.max()) > 60:
        assert final <= early[0] + 1e-12
    assert final < 1e-6 * (1 + float(dist.max()))
