"""envs.physics.World and the env's physical invariants (bounds, contacts, actuation)."""

from __future__ import annotations

import numpy as np
import pytest

import envs
from envs.config import SwarmConfig
from envs.physics import World

# Stated tolerances (metres). Contacts are soft in pymunk: overlap is corrected over a few
# substeps. Under the scripted controllers overlaps stay tiny; under random full-scale
# accelerations in a crowded 2 m arena they stay below 0.7 radius (robots and walls).
CONTROLLER_OVERLAP_TOL = 0.01
RANDOM_TOL = 0.7 * 0.05
CONTROLLER_WALL_TOL = 0.005


def test_constant_accel_from_rest_is_integrated_exactly() -> None:
    cfg = SwarmConfig(damping=1.0)
    world = World(np.array([[0.0, 0.0], [2.0, 2.0]]), cfg)
    accel = np.array([[1.5, -0.5], [0.0, 0.0]])
    state = world.step(accel)
    h, k = cfg.dt / cfg.substeps, cfg.substeps
    np.testing.assert_allclose(state[0, 2:], accel[0] * cfg.dt, rtol=1e-12)
    # pymunk moves each substep with the previous substep's velocity: x_k = a h² k (k − 1) / 2
    np.testing.assert_allclose(state[0, :2], accel[0] * h * h * k * (k - 1) / 2, rtol=1e-12)
    np.testing.assert_array_equal(state[1], [2.0, 2.0, 0.0, 0.0])


def test_batched_read_maps_rows_by_body_id() -> None:
    rng = np.random.default_rng(0)
    pos = rng.uniform(-3, 3, size=(30, 2))
    world = World(pos, SwarmConfig(), vel=rng.normal(size=(30, 2)))
    state = world.step(rng.normal(size=(30, 2)))
    for i, body in enumerate(world.bodies):
        np.testing.assert_array_equal(state[i, :2], tuple(body.position))
        np.testing.assert_array_equal(state[i, 2:], tuple(body.velocity))


def test_fresh_space_per_reset_gives_identical_rollouts() -> None:
    env = envs.FlockingEnv(n_robots=20, spawn_size=2.0, max_cycles=400)
    runs = []
    for _ in range(2):
        env.reset(seed=9)
        space = env._world.space  # private on purpose: a new Space per reset
        for _ in range(100):
            env.step(envs.FlockingPolicy()(env))
        runs.append((space, env.joint_state()))
    assert runs[0][0] is not runs[1][0]
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def _check_invariants(env: envs.FlockingEnv, overlap_tol: float, wall_tol: float) -> None:
    g, cfg = env.geometry, env.config
    dist = g.dist + np.eye(env.n_robots) * 1e9
    assert dist.min() >= 2 * cfg.robot_radius - overlap_tol
    assert np.abs(g.pos).max() <= cfg.arena_size / 2 - cfg.robot_radius + wall_tol


def test_invariants_every_step_under_random_full_scale_actions() -> None:
    env = envs.FlockingEnv(n_robots=20, arena_size=2.0, spawn_size=1.5, max_cycles=300)
    env.reset(seed=0)
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(i)
    collided = False
    while env.agents:
        env.step({a: env.action_space(a).sample() for a in env.agents})
        _check_invariants(env, RANDOM_TOL, RANDOM_TOL)
        collided |= bool((env.geometry.dist + np.eye(20) < 0.101).any())
    assert collided  # the check is not vacuous: robots did touch


@pytest.mark.parametrize("n", [50, 200])
def test_invariants_every_step_under_flocking_controller(n: int) -> None:
    env = envs.FlockingEnv(n_robots=n, max_cycles=150)
    env.reset(seed=1)
    policy = envs.FlockingPolicy()
    while env.agents:
        env.step(policy(env))
        _check_invariants(env, CONTROLLER_OVERLAP_TOL, CONTROLLER_WALL_TOL)
