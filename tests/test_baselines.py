"""Baselines: graph properties, batching, and that each recovers an easy structure."""

from __future__ import annotations

import pytest
import torch
from synthetic_flock import flock_windows

from identifier import baselines
from identifier.metrics import auroc

FUNCS = [
    baselines.paper_baseline,
    baselines.kalofolias,
    baselines.distance_threshold,
    baselines.partial_correlation,
    baselines.partial_correlation_centred,
    baselines.var1_least_squares,
    baselines.neg_mean_distance,
    baselines.acceleration_regression,
    baselines.spectral_precision,
]


@pytest.mark.parametrize("fn", FUNCS, ids=lambda f: f.__name__)
def test_graph_properties_and_batching(fn) -> None:
    states, _ = flock_windows(2, 9, torch.Generator().manual_seed(0))
    states = states.double()
    adj = fn(states)
    assert adj.shape == (2, 9, 9)
    assert torch.isfinite(adj).all() and (adj >= 0).all()
    assert torch.allclose(adj, adj.transpose(1, 2))
    assert (torch.diagonal(adj, dim1=1, dim2=2) == 0).all()
    assert torch.allclose(fn(states[1]), adj[1], atol=1e-8)


@pytest.mark.parametrize(
    "fn", [baselines.kalofolias, baselines.distance_threshold], ids=lambda f: f.__name__
)
def test_proximity_baselines_rank_flocking_edges(fn) -> None:
    states, adj = flock_windows(3, 25, torch.Generator().manual_seed(1))
    assert auroc(fn(states.double()), adj.double(), true_threshold=0.5).mean() > 0.8


def test_kalofolias_theta_hits_target_degree() -> None:
    g = torch.Generator().manual_seed(2)
    x = torch.randn(1, 60, 5, 2, generator=g, dtype=torch.float64)
    adj = baselines.kalofolias(x, avg_degree=6.0, iterations=3000)
    degree = (adj > 1e-6).sum(-1).double().mean()
    assert 3.0 < degree < 12.0


def test_var1_recovers_linear_coupling() -> None:
    g = torch.Generator().manual_seed(3)
    n, steps = 6, 400
    a_true = torch.zeros(n, n, dtype=torch.float64)
    for i in range(n - 1):
        a_true[i, i + 1] = a_true[i + 1, i] = 0.2
    x = torch.zeros(n, steps, 1, dtype=torch.float64)
    for t in range(steps - 1):
        noise = torch.randn(n, 1, generator=g, dtype=torch.float64)
        x[:, t + 1] = x[:, t] + (a_true - torch.diag(a_true.sum(1))) @ x[:, t] + noise
    est = baselines.var1_least_squares(x)
    assert auroc(est, a_true).item() > 0.95


def test_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="traj must be"):
        baselines.distance_threshold(torch.zeros(4, 2))
    with pytest.raises(ValueError, match="radius must be > 0, got -1"):
        baselines.distance_threshold(torch.zeros(3, 4, 2), radius=-1.0)


def _consensus_positions(adj: torch.Tensor, steps: int, g: torch.Generator) -> torch.Tensor:
    """(n, steps, 2) positions of ``a = −(L + 0.5 I) x − 2 v + noise`` (Euler, Δ = 0.04)."""
    n = adj.shape[0]
    lap = torch.diag(adj.sum(1)) - adj + 0.5 * torch.eye(n, dtype=adj.dtype)
    x = torch.randn(n, 2, generator=g, dtype=adj.dtype)
    v = torch.zeros_like(x)
    out = []
    for _ in range(steps):
        out.append(x)
        a = -lap @ x - 2.0 * v + torch.randn(n, 2, generator=g, dtype=adj.dtype)
        v = v + 0.04 * a
        x = x + 0.04 * v
    return torch.stack(out, dim=1)


def test_acceleration_regression_ranks_a_consensus_graph_and_ignores_units() -> None:
    g = torch.Generator().manual_seed(4)
    n = 10
    adj = (torch.rand(n, n, generator=g) < 0.3).double().triu(1)
    adj = adj + adj.T
    x = _consensus_positions(adj, 8000, g)
    scores = baselines.acceleration_regression(x)
    assert auroc(scores, adj).item() > 0.99
    assert torch.allclose(baselines.acceleration_regression(100.0 * x), scores, atol=1e-8)
    # A first-order law is not what drives these robots: its variant ranks no better.
    first = baselines.acceleration_regression(x, first_order=True)
    assert auroc(first, adj).item() < auroc(scores, adj).item()


def test_spectral_precision_thresholded_is_a_zero_one_cut_of_its_scores() -> None:
    x = torch.randn(2, 8, 300, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(5))
    scores = baselines.spectral_precision(x)
    cut = baselines.spectral_precision(x, threshold=0.5)
    assert set(cut.unique().tolist()) <= {0.0, 1.0}
    assert torch.equal(cut, (scores > 0.5).double())
    with pytest.raises(ValueError, match="threshold must be a finite float, got nan"):
        baselines.spectral_precision(x, threshold=float("nan"))
