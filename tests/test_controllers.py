"""Measured properties of the control laws running in the envs (and their locality)."""

from __future__ import annotations

import numpy as np
import pytest

import envs


def _edge_deviation(env: envs.FlockingEnv) -> float:
    """Mean |‖q_j − q_i‖ − d| over the communication graph's edges, m."""
    g = env.geometry
    return float(np.abs(g.dist[g.adj > 0] - env.config.desired_distance).mean())


def test_velocity_spread_falls_tenfold_in_paper_horizon() -> None:
    env = envs.FlockingEnv(n_robots=30, initial_speed=1.0)  # paper's 5x5 m spawn, 150 steps
    env.reset(seed=0)
    start = env.joint_state()[:, 2:].std(axis=0).sum()
    policy = envs.FlockingPolicy()
    while env.agents:
        env.step(policy(env))
    assert env.sim_time == pytest.approx(6.0)
    assert env.joint_state()[:, 2:].std(axis=0).sum() <= start / 10


def test_connected_start_stays_connected() -> None:
    env = envs.FlockingEnv(n_robots=50)
    seed = next(s for s in range(50) if _connected_at_reset(env, s))
    env.reset(seed=seed)
    policy = envs.FlockingPolicy()
    while env.agents:
        env.step(policy(env))
        assert envs.is_connected(env.adjacency())


def _connected_at_reset(env: envs.FlockingEnv, seed: int) -> bool:
    env.reset(seed=seed)
    return envs.is_connected(env.adjacency())


@pytest.mark.parametrize("n", [2, 3])
def test_small_groups_reach_the_lattice_without_navigation(n: int) -> None:
    env = envs.FlockingEnv(n_robots=n, spawn_size=0.4, c1=0.0, c2=0.0)
    env.reset(seed=1)
    assert _edge_deviation(env) > 0.2
    policy = envs.FlockingPolicy()
    while env.agents:
        env.step(policy(env))
    assert _edge_deviation(env) < 0.02


@pytest.mark.parametrize("seed", [0, 1])
def test_spacing_moves_toward_desired_distance_without_navigation(seed: int) -> None:
    """Without navigation, neighbour spacing approaches d (paper gains; not an exact lattice)."""
    env = envs.FlockingEnv(n_robots=16, spawn_size=4.0, c1=0.0, c2=0.0)
    env.reset(seed=seed)
    start = _edge_deviation(env)
    policy = envs.FlockingPolicy()
    while env.agents:
        env.step(policy(env))
    assert _edge_deviation(env) < 0.85 * start


@pytest.mark.parametrize("noise", [0.0, 4.0])
def test_formation_error_falls(noise: float) -> None:
    env = envs.FormationEnv(n_robots=10, p=0.5, process_noise_std=noise)
    env.reset(seed=0)
    start = env.formation_error()
    policy = envs.FormationPolicy()
    errors = []
    while env.agents:
        env.step(policy(env))
        errors.append(env.formation_error())
    late = float(np.mean(errors[-50:]))
    assert late < (0.2 if noise == 0 else 0.5) * start


def test_flocking_law_is_local() -> None:
    """Robot 0's command does not change when a robot outside its radius moves."""
    cfg = envs.FlockingConfig()
    pos = np.array([[0.0, 0.0], [0.5, 0.0], [3.0, 0.0], [3.5, 0.4]])
    vel = np.array([[0.1, 0.0], [0.0, 0.2], [0.3, 0.3], [-0.2, 0.0]])

    def control(p: np.ndarray) -> np.ndarray:
        _, dist = envs.pairwise(p)
        adj = envs.bump_adjacency(dist, cfg.comm_radius, cfg.h, cfg.epsilon)
        return envs.flocking_control(p, vel, dist, adj, cfg)

    moved = pos.copy()
    moved[3] += [0.3, -0.2]
    np.testing.assert_array_equal(control(pos)[:2], control(moved)[:2])
    assert not np.allclose(control(pos)[2:], control(moved)[2:])


def test_flocking_pair_forces_vanish_at_desired_distance() -> None:
    cfg = envs.FlockingConfig(c1=0.0, c2=0.0)
    pos = np.array([[0.0, 0.0], [cfg.desired_distance, 0.0]])
    vel = np.zeros((2, 2))
    _, dist = envs.pairwise(pos)
    adj = envs.bump_adjacency(dist, cfg.comm_radius, cfg.h, cfg.epsilon)
    np.testing.assert_allclose(envs.flocking_control(pos, vel, dist, adj, cfg), 0, atol=1e-12)
    near = pos * 0.5  # closer than d: repulsion along the pair axis
    _, dist = envs.pairwise(near)
    adj = envs.bump_adjacency(dist, cfg.comm_radius, cfg.h, cfg.epsilon)
    u = envs.flocking_control(near, vel, dist, adj, cfg)
    assert u[0, 0] < 0 < u[1, 0]
