"""The second-order encoder block (identifier.precision) and its use in GraphIdentifier."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import envs
from identifier import GraphIdentifier, IdentifierConfig
from identifier.metrics import auroc
from identifier.precision import normalized_scores, spectral_precision


def _signals(adj: np.ndarray, d: int, seed: int, sigma: float = 0.1) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    x = envs.sample_formation_signals(adj, d, sigma=sigma, rng=rng)
    return torch.from_numpy(x).unsqueeze(0)  # (1, n, d, 2)


def _centred_pinv_scores(x: torch.Tensor) -> torch.Tensor:
    """−C⁺ of the robot-centred covariance: the plain precision the block improves on."""
    x = x - x.mean(dim=2, keepdim=True)
    x = x - x.mean(dim=1, keepdim=True)
    flat = x.flatten(start_dim=2)
    prec = torch.linalg.pinv(flat @ flat.transpose(1, 2) / flat.shape[-1], hermitian=True)
    return -prec * (1 - torch.eye(x.shape[1], dtype=prec.dtype))


def _components_graph() -> np.ndarray:
    """Ten robots: a triangle, a path of three, an edge and two isolated robots (5 components)."""
    adj = np.zeros((10, 10))
    for i, j in [(0, 1), (1, 2), (0, 2), (3, 4), (4, 5), (6, 7)]:
        adj[i, j] = adj[j, i] = 1.0
    return adj


def test_disconnected_graph_is_recovered_where_plain_precision_fails() -> None:
    adj = _components_graph()
    x = _signals(adj, 10000, seed=0)
    truth = torch.from_numpy(adj).unsqueeze(0)
    ours = auroc(spectral_precision(x), truth)
    plain = auroc(_centred_pinv_scores(x), truth)
    assert float(ours) == 1.0
    assert float(plain) < 0.9  # the σ-modes of the extra components swamp the plain precision


def test_connected_graph_matches_population_precision() -> None:
    rng = np.random.default_rng(3)
    adj = envs.erdos_renyi(12, 0.5, rng)
    lap = np.diag(adj.sum(1)) - adj
    assert np.linalg.matrix_rank(lap) == 11  # connected
    sigma = 0.1
    expected = -(lap @ np.linalg.inv(np.eye(12) + sigma * lap)) * (1 - np.eye(12))
    got = spectral_precision(_signals(adj, 50000, seed=1, sigma=sigma))[0].numpy()
    assert np.abs(got - expected).max() < 0.1
    # Edge entries are ≈ w/(1 + σ·degree)-sized; non-edges are near zero.
    assert got[adj > 0].min() > 0.4
    assert np.abs(got[(adj == 0) & ~np.eye(12, dtype=bool)]).max() < 0.25


def test_permutation_equivariant_and_translation_invariant() -> None:
    rng = np.random.default_rng(4)
    adj = envs.erdos_renyi(9, 0.3, rng)
    x = _signals(adj, 3000, seed=2)
    perm = torch.from_numpy(rng.permutation(9))
    base = spectral_precision(x)
    permuted = spectral_precision(x[:, perm])
    torch.testing.assert_close(permuted, base[:, perm][:, :, perm], atol=1e-9, rtol=1e-7)
    offsets = torch.from_numpy(rng.normal(size=(1, 9, 1, 2)) * 5.0)  # per-robot slots
    torch.testing.assert_close(spectral_precision(x + offsets), base, atol=1e-8, rtol=1e-6)
    out = base[0]
    torch.testing.assert_close(out, out.T)
    assert torch.all(torch.diagonal(out) == 0)


def test_short_window_abstains() -> None:
    x = torch.randn(2, 30, 5, 2, generator=torch.Generator().manual_seed(0))  # d·s = 10 < n
    assert torch.equal(spectral_precision(x), torch.zeros(2, 30, 30, dtype=torch.float64))


def test_model_with_precision_block_is_equivariant_and_trains_the_gain() -> None:
    torch.manual_seed(0)
    cfg = IdentifierConfig().replace(
        encoder={"pre_layers": (2, 8, 2), "attention": False, "post_layers": None},
        features={"precision": True}, calibration={"kind": "pairwise"},
        solver={"iterations": 50, "grad_iterations": 10},
    )  # fmt: skip
    model = GraphIdentifier(cfg)
    adj = _components_graph()
    x = _signals(adj, 2000, seed=5).float()
    perm = torch.from_numpy(np.random.default_rng(0).permutation(10))
    out = model(x)
    assert torch.isfinite(out).all()
    torch.testing.assert_close(model(x[:, perm]), out[:, perm][:, :, perm], atol=1e-5, rtol=1e-4)
    loss = (out - torch.from_numpy(adj).float()).abs().sum()
    loss.backward()
    assert model.raw_precision_gain is not None and model.raw_precision_gain.grad is not None
    assert model.raw_precision_gain.grad.abs() > 0


def test_normalized_scores_are_unit_free_and_put_edges_near_one() -> None:
    adj = _components_graph()
    x = _signals(adj, 10000, seed=6)
    q = normalized_scores(spectral_precision(x))
    q_cm = normalized_scores(spectral_precision(100.0 * x))  # the same team in centimetres
    torch.testing.assert_close(q_cm, q, atol=1e-9, rtol=1e-6)
    edges = q[0][torch.from_numpy(adj) > 0]
    assert 0.6 < float(edges.min()) and float(edges.max()) < 1.6


def test_standardized_model_ignores_units() -> None:
    torch.manual_seed(1)
    cfg = IdentifierConfig().replace(
        encoder={"pre_layers": (2, 8, 2), "attention": False, "post_layers": None},
        features={"standardize": True, "precision": True}, calibration={"kind": "pairwise"},
        solver={"iterations": 50, "grad_iterations": 10},
    )  # fmt: skip
    model = GraphIdentifier(cfg).double()
    x = _signals(_components_graph(), 2000, seed=7)
    with torch.no_grad():
        torch.testing.assert_close(model(250.0 * x), model(x), atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize(
    "window",
    [
        torch.full((1, 4, 10, 2), 3.0),  # nobody moves, all at one point
        torch.arange(8.0).reshape(1, 4, 1, 2).expand(1, 4, 10, 2).contiguous(),  # static, apart
        torch.randn(1, 4, 1, 2, generator=torch.Generator().manual_seed(2)),  # one step
        5.0 + 1e-30 * torch.randn(1, 4, 10, 2, generator=torch.Generator().manual_seed(3)),
    ],
    ids=["constant", "static", "one-step", "sub-ulp-motion"],
)
def test_formation_model_is_finite_on_degenerate_windows(window: torch.Tensor) -> None:
    cfg = IdentifierConfig.formation().replace(solver={"iterations": 50})
    with torch.no_grad():
        out = GraphIdentifier(cfg)(window)
    assert out.shape == (1, 4, 4) and torch.isfinite(out).all()
