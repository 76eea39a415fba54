"""The cell-list neighbour search equals the all-pairs one exactly (graph, obs, actions)."""

from __future__ import annotations

import re

import numpy as np
import pytest

import envs
from envs.neighbors import radius_pairs


def _pair(n: int, **kw: object) -> tuple[envs.FlockingEnv, envs.FlockingEnv]:
    dense = envs.FlockingEnv(n_robots=n, spatial_index_threshold=10**9, **kw)  # type: ignore[arg-type]
    grid = envs.FlockingEnv(n_robots=n, spatial_index_threshold=0, **kw)  # type: ignore[arg-type]
    assert not dense._grid and grid._grid
    return dense, grid


@pytest.mark.parametrize(
    "kw", [{"spawn_size": 10.0}, {"link_drop_prob": 0.2}], ids=["wide", "drops"]
)
def test_grid_path_equals_dense_path_n400(kw: dict[str, object]) -> None:
    dense, grid = _pair(400, max_cycles=12, **kw)
    obs_d, _ = dense.reset(seed=0, options={"outages": [(0, 1, 0, 5)]})
    obs_g, _ = grid.reset(seed=0, options={"outages": [(0, 1, 0, 5)]})
    policy = envs.FlockingPolicy()
    while dense.agents:
        np.testing.assert_array_equal(dense.adjacency(), grid.adjacency())
        np.testing.assert_array_equal(dense.nominal_adjacency(), grid.nominal_adjacency())
        assert all(np.array_equal(obs_d[a], obs_g[a]) for a in obs_d)
        act_d, act_g = policy(dense), policy(grid)
        assert all(np.array_equal(act_d[a], act_g[a]) for a in act_d)
        obs_d, rew_d, *_ = dense.step(act_d)
        obs_g, rew_g, *_ = grid.step(act_g)
        assert rew_d == rew_g
    assert (dense.adjacency() > 0).sum() > 400  # a real graph, not an empty one


def test_radius_pairs_grid_equals_dense_on_hard_layouts() -> None:
    rng = np.random.default_rng(0)
    r = 1.2
    layouts = [
        rng.uniform(-6, 6, size=(500, 2)),
        rng.integers(-5, 5, size=(400, 2)) * r,  # on cell borders, with exact duplicates
        rng.normal(0, 0.4, size=(300, 2)),  # one dense clump
        np.array([[0.0, 0.0], [r, 0.0], [0.0, r * (1 - 1e-15)]]),  # at and just inside r
        rng.uniform(-1.5, 1.5, size=(1500, 2)),  # ~500 neighbours each: the row buffer grows
    ]
    for pos in layouts:
        a, b = radius_pairs(pos, r, grid=False), radius_pairs(pos, r, grid=True)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
        d = envs.distances(pos)
        brute = np.triu(d * d < r * r, k=1)  # the documented test: dx² + dy² < r²
        np.testing.assert_array_equal(np.argwhere(brute), np.stack([a.i, a.j], axis=1))


def test_default_threshold_and_validation() -> None:
    assert not envs.FlockingEnv(n_robots=300)._grid
    assert envs.FlockingEnv(n_robots=301)._grid
    with pytest.raises(
        ValueError, match=re.escape("spatial_index_threshold must be an int >= 0, got -1")
    ):
        envs.FlockingEnv(spatial_index_threshold=-1)


def test_large_flock_adjacency_is_dense_and_matches_brute_force() -> None:
    env = envs.FlockingEnv(n_robots=1000, spawn_size=10.0, max_cycles=3)
    env.reset(seed=0)
    env.step(envs.FlockingPolicy()(env))
    adj, cfg = env.adjacency(), env.config
    assert adj.shape == (1000, 1000) and (adj == adj.T).all() and not np.diag(adj).any()
    brute = envs.bump_adjacency(
        envs.distances(env.geometry.pos), cfg.comm_radius, cfg.h, cfg.epsilon
    )
    np.testing.assert_allclose(adj, brute, rtol=0, atol=1e-12)
