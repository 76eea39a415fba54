"""envs.graphs: adjacency invariants against brute force, samplers, conversions."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import envs


def _brute_bump(pos: np.ndarray, r: float, h: float, eps: float) -> np.ndarray:
    def sig(z: float) -> float:
        return (math.sqrt(1 + eps * z * z) - 1) / eps

    n = len(pos)
    adj = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            s = sig(float(np.hypot(*(pos[j] - pos[i])))) / sig(r)
            if s < h:
                adj[i, j] = 1.0
            elif s <= 1.0:
                adj[i, j] = 0.5 * (1 + math.cos(math.pi * (s - h) / (1 - h)))
    return adj


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 12), st.integers(0, 2**31 - 1), st.floats(0.3, 2.0))
def test_bump_adjacency_equals_brute_force(n: int, seed: int, radius: float) -> None:
    pos = np.random.default_rng(seed).uniform(-2, 2, size=(n, 2))
    _, dist = envs.pairwise(pos)
    adj = envs.bump_adjacency(dist, radius, 0.2, 0.1)
    np.testing.assert_allclose(adj, _brute_bump(pos, radius, 0.2, 0.1), atol=1e-12)
    assert (adj == adj.T).all() and (adj >= 0).all() and (adj <= 1).all()
    assert not np.diag(adj).any()
    assert ((adj > 0) <= (dist < radius)).all()
    prox = envs.proximity_adjacency(pos, radius)
    np.testing.assert_array_equal(prox, (dist < radius) & ~np.eye(n, dtype=bool))


def test_bump_profile() -> None:
    s = np.array([-0.1, 0.0, 0.1, 0.2, 0.6, 1.0, 1.1])
    np.testing.assert_allclose(envs.bump(s, 0.2), [0, 1, 1, 1, 0.5, 0, 0], atol=1e-12)
    # Paper defaults: weight 1 up to ≈ 0.53 m, 0 at 1.2 m.
    _, dist = envs.pairwise(np.array([[0.0, 0.0], [0.52, 0.0], [1.2, 0.0]]))
    adj = envs.bump_adjacency(dist, 1.2, 0.2, 0.1)
    assert adj[0, 1] == 1.0 and adj[0, 2] == 0.0


def test_laplacian_and_edge_vector_round_trip() -> None:
    adj = envs.erdos_renyi(9, 0.4, np.random.default_rng(3))
    lap = envs.laplacian(adj)
    np.testing.assert_allclose(lap.sum(axis=1), 0.0)
    w = envs.edge_vector(adj)
    assert w.shape == (36,)
    np.testing.assert_array_equal(envs.to_adjacency(w, 9), adj)


def test_erdos_renyi_properties() -> None:
    adj = envs.erdos_renyi(200, 0.2, np.random.default_rng(0))
    assert adj.dtype == np.float64 and set(np.unique(adj)) == {0.0, 1.0}
    assert (adj == adj.T).all() and not np.diag(adj).any()
    assert envs.edge_vector(adj).mean() == pytest.approx(0.2, abs=0.01)
    again = envs.erdos_renyi(200, 0.2, np.random.default_rng(0))
    np.testing.assert_array_equal(adj, again)
    with pytest.raises(ValueError, match=re.escape("p must be in [0, 1], got 2")):
        envs.erdos_renyi(5, 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match=re.escape("n must be an int >= 2, got 1")):
        envs.erdos_renyi(1, 0.5, np.random.default_rng(0))


def test_formation_signals_have_paper_covariance() -> None:
    adj = envs.erdos_renyi(6, 0.6, np.random.default_rng(1))
    x = envs.sample_formation_signals(adj, 40000, sigma=0.1, rng=np.random.default_rng(2))
    assert x.shape == (6, 40000, 2) and x.dtype == np.float64
    expected = np.linalg.pinv(envs.laplacian(adj)) + 0.1 * np.eye(6)
    for axis in range(2):
        np.testing.assert_allclose(np.cov(x[:, :, axis]), expected, atol=0.03)
    np.testing.assert_allclose(np.cov(x[:, :, 0], x[:, :, 1])[:6, 6:], 0.0, atol=0.03)


def test_formation_signals_validation() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match=re.escape("got shape (2, 3)")):
        envs.sample_formation_signals(np.zeros((2, 3)), 5, rng=rng)
    with pytest.raises(ValueError, match=re.escape("n_samples must be an int >= 1, got 0")):
        envs.sample_formation_signals(np.zeros((3, 3)), 0, rng=rng)


def test_is_connected() -> None:
    path = envs.to_adjacency(np.array([1.0, 0.0, 1.0]), 3)  # edges 0-1, 1-2
    assert envs.is_connected(path)
    assert not envs.is_connected(envs.to_adjacency(np.array([1.0, 0.0, 0.0]), 3))
