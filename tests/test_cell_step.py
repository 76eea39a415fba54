"""The fused cell-list flocking step equals the edge-list kernels bit for bit, and builds the
graph only on request."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest

import envs
from envs import kernels, kernels_actions, kernels_cells, kernels_grid, kernels_observations
from envs.controllers import flocking_actions_edges, flocking_params
from envs.geometry import LazyGeometry
from envs.neighbors import cell_side
from envs.spaces import build_spaces

CFG = envs.FlockingConfig()
EPS, R, H = CFG.epsilon, CFG.comm_radius, CFG.h
INV_R_SIGMA = EPS / (math.sqrt(1.0 + EPS * R * R) - 1.0)


def _states() -> list[np.ndarray]:
    """Layouts that stress the search: spread, clumped, on cell borders with exact duplicates,
    every robot at one x, and a pair whose weight rounds to 0 just inside r."""
    rng = np.random.default_rng(3)
    out = []
    for n, side in ((2, 1.0), (40, 3.0), (400, 6.0), (600, 2.0)):
        pos = rng.uniform(-side / 2, side / 2, (n, 2))
        out.append(np.concatenate([pos, rng.normal(size=(n, 2))], 1))
    grid = out[2].copy()
    grid[:, :2] = rng.integers(-4, 4, size=(400, 2)) * R  # borders, duplicates
    out.append(grid)
    line = out[1].copy()
    line[:, 0] = line[0, 0]
    out.append(line)
    x = R
    while not (x * x < R * R and kernels._weight(x * x, EPS, INV_R_SIGMA, H)[1] == 0.0):
        x = float(np.nextafter(x, 0.0))
    edge = out[1].copy()
    edge[1, :2] = edge[0, :2] + (x, 0.0)  # inside r, weight 0: not an edge
    out.append(edge)
    return out


@pytest.mark.parametrize("k", [1, 6, 50])
def test_cell_step_equals_the_edge_list_kernels(k: int) -> None:
    law = flocking_params(CFG)
    params = np.array((R * R, EPS, INV_R_SIGMA, H, CFG.desired_distance, cell_side(R)))
    edges = 0.0
    for state in _states():
        n = state.shape[0]
        spaces = build_spaces(envs.FlockingConfig(n_neighbors=k), [f"r{i}" for i in range(n)])
        low, high = spaces.obs_low, spaces.obs_high
        x, y = state[:, 0].copy(), state[:, 1].copy()
        idx, geo = kernels.flocking_graph(x, y, R * R, EPS, INV_R_SIGMA, H)
        grid_idx, grid_geo = kernels_grid.flocking_grid_graph(
            x, y, R * R, EPS, INV_R_SIGMA, H, cell_side(R)
        )
        assert grid_idx.tobytes() == idx.tobytes() and grid_geo.tobytes() == geo.tobytes()
        vel = state[:, 2:].copy()
        obs, rew = kernels_observations.flocking_observations(
            state, vel, idx[0], idx[1], geo[3], geo[5], k, low, high, CFG.desired_distance
        )
        act = kernels_actions.flocking_step_actions(
            state[:, :2].copy(), vel, idx, geo, law, CFG.max_accel
        )
        for seeds in _seed_hints(n, k, idx[:2]):  # the hint prunes, it never changes a bit
            own = np.zeros_like(state)
            got = kernels_cells.flocking_cell_step(
                state, own, params, law, CFG.max_accel, k, low, high, seeds
            )
            assert np.array_equal(own, state)
            assert np.array_equal(got[0], state[:, :2]) and np.array_equal(got[1], vel)
            assert got[2].tobytes() == obs.tobytes()
            assert got[3].tobytes() == rew.tobytes()
            assert got[4].tobytes() == act.tobytes()
            assert np.array_equal(seeds, _k_nearest(idx[:2], geo[3], n, k))
        edges = max(edges, idx.shape[1] / n)
    assert edges > 20  # some layout has a dense graph: the sums are long


def _k_nearest(ij: np.ndarray, dist: np.ndarray, n: int, k: int) -> np.ndarray:
    """(n, k) each robot's k nearest graph neighbours by (distance, index), -1 past its degree."""
    out = np.full((n, k), -1, dtype=np.intp)
    for r in range(n):
        mine = np.flatnonzero((ij[0] == r) | (ij[1] == r))
        other = ij[0, mine] + ij[1, mine] - r
        order = np.lexsort((other, dist[mine]))[: min(k, n - 1)]
        out[r, : order.size] = other[order]
    return out


def _seed_hints(n: int, k: int, ij: np.ndarray) -> Iterator[np.ndarray]:
    """Hints for the slot search, each used (and overwritten) by one step: none, the exact
    answer (filled in by the step before: the bound is tight, ties sit on it), stale ones
    (another robot's answer), and garbage (out of range, the robot itself, repeats)."""
    seeds = np.full((n, k), -1, dtype=np.intp)
    yield seeds
    yield seeds  # now the exact k nearest, written by the previous step
    stale = np.roll(seeds, 1, axis=0)
    yield stale
    rng = np.random.default_rng(n)
    junk = rng.integers(-2, n + 2, size=(n, k))
    junk[:, 0] = np.arange(n)  # the robot itself
    if k > 1:
        junk[::2, 1] = junk[::2, 0]  # a repeat
    yield junk.astype(np.intp)
    near = np.zeros((n, k), dtype=np.intp)  # real neighbours, but maybe fewer than k distinct
    near[ij[0], 0], near[ij[1], 0] = ij[1], ij[0]
    yield near


def test_the_cell_step_builds_the_graph_only_on_request() -> None:
    env = envs.FlockingEnv(n_robots=400, spawn_size=6.0, max_cycles=5)
    env.reset(seed=0)
    policy = envs.FlockingPolicy()
    env.step(policy(env))
    geom = env.geometry
    assert isinstance(geom, LazyGeometry) and geom.scripted is not None
    assert "_graph" not in geom.__dict__  # observations, rewards, actions: no edge list
    act = policy(env)
    assert "_graph" not in geom.__dict__
    expected = flocking_actions_edges(geom, env.config)  # reads the edges: builds them now
    assert "_graph" in geom.__dict__ and geom.edges.i.size > 400
    assert np.stack(list(act.values())).tobytes() == expected.tobytes()
    act["robot_0"][0] = 123.0  # the policy's rows are a copy, not the geometry's cache
    assert geom.scripted[0, 0] != 123.0
    adj = env.adjacency()
    np.testing.assert_array_equal(adj, env.nominal_adjacency())
    assert adj[geom.edges.i, geom.edges.j].tolist() == geom.edge_weight.tolist()


def test_an_outage_mid_step_rebuilds_the_lazy_graph_degraded() -> None:
    env = envs.FlockingEnv(n_robots=400, spawn_size=6.0, max_cycles=5)
    env.reset(seed=1)
    env.step(envs.FlockingPolicy()(env))
    i, j = int(env.geometry.edges.i[0]), int(env.geometry.edges.j[0])
    nominal = env.nominal_adjacency()
    env.schedule_outage(i, j, 0, 10)
    adj = env.adjacency()
    assert nominal[i, j] > 0 and adj[i, j] == 0 and adj[j, i] == 0
    nominal[i, j] = nominal[j, i] = 0.0
    np.testing.assert_array_equal(adj, nominal)
