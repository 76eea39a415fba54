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
    baselines.var1_least_squares,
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
