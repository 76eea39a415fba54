"""pymunk's spatial hash (teams from ``physics_hash_threshold`` robots): deterministic per seed
and physical (contacts resolved, walls hold). Its statistics against the tree are a benchmark:
benchmarks/physics_hash.py."""

from __future__ import annotations

import re

import numpy as np
import pytest

import envs
from envs.physics import HASH_CELL_RADII, World, z_order

RADIUS = envs.FlockingConfig().robot_radius


def _rollout(n: int, seed: int, steps: int, **kw: object) -> np.ndarray:
    env = envs.FlockingEnv(n_robots=n, max_cycles=steps, **kw)  # type: ignore[arg-type]
    env.reset(seed=seed)
    policy = envs.FlockingPolicy()
    while env.agents:
        env.step(policy(env))
    return env.joint_state()


def test_spatial_hash_runs_are_deterministic_and_physical() -> None:
    kw = {"physics_hash_threshold": 0, "spawn_size": 1.5, "arena_size": 2.0}
    first = _rollout(60, 4, 80, **kw)
    np.testing.assert_array_equal(first, _rollout(60, 4, 80, **kw))  # same seed, same run
    assert not np.array_equal(first, _rollout(60, 5, 80, **kw))
    tree = _rollout(60, 4, 80, **{**kw, "physics_hash_threshold": 10**9})
    assert not np.array_equal(first, tree)  # the threshold switches the index: other bits
    pos = first[:, :2]
    gaps = envs.distances(pos) + np.eye(60) * 1e9
    assert gaps.min() >= 2 * RADIUS - 0.01  # contacts resolved as under the tree
    assert gaps.min() < 2 * RADIUS + 0.02  # and robots do touch: not vacuous
    assert np.abs(pos).max() <= 1.0 - RADIUS + 0.005


def test_spatial_hash_threshold_validation() -> None:
    assert envs.FlockingConfig().physics_hash_threshold == 5000
    for bad in (-1, 2.5, True):
        with pytest.raises(
            ValueError,
            match=f"^physics_hash_threshold must be an int.*, got {re.escape(repr(bad))}$",
        ):
            envs.FlockingEnv(physics_hash_threshold=bad)


def test_hashed_world_adds_bodies_in_z_order_and_still_maps_rows_to_robots() -> None:
    rng = np.random.default_rng(2)
    pos = rng.uniform(-3, 3, size=(200, 2))
    cfg = envs.FlockingConfig(physics_hash_threshold=0)
    world = World(pos, cfg, vel=rng.normal(size=(200, 2)))
    order = z_order(pos, HASH_CELL_RADII * cfg.robot_radius)
    assert [b.id for b in world.space.bodies] == [world.bodies[r].id for r in order]
    assert not np.array_equal(order, np.arange(200))  # not the robot order: rows are remapped
    state = world.step(rng.normal(size=(200, 2)))
    for i, body in enumerate(world.bodies):  # row i is robot i, whatever the body order
        np.testing.assert_array_equal(state[i, :2], tuple(body.position))
        np.testing.assert_array_equal(state[i, 2:], tuple(body.velocity))
    near = np.linalg.norm(np.diff(pos[order], axis=0), axis=1).mean()
    assert near < 0.5 * np.linalg.norm(np.diff(pos, axis=0), axis=1).mean()  # local in memory


@pytest.mark.parametrize("threshold", [0, 10**9])  # bodies in Z-order, and in robot order
def test_packed_force_write_equals_step_whatever_the_body_order(threshold: int) -> None:
    rng = np.random.default_rng(5)
    pos = rng.uniform(-3, 3, size=(200, 2))
    cfg = envs.FlockingConfig(physics_hash_threshold=threshold)
    accel = rng.normal(scale=cfg.max_accel, size=(5, 200, 2)).astype(np.float32)  # some clipped
    stepped, written = World(pos, cfg), World(pos, cfg)
    for a in accel:
        want = stepped.step(np.clip(a.astype(np.float64), -cfg.max_accel, cfg.max_accel))
        assert written.write_accel(a, cfg.max_accel)
        assert written.advance().tobytes() == want.tobytes()
    bad = accel[0].copy()
    bad[7, 1] = np.inf
    before = written._forces.copy()
    assert not written.write_accel(bad, cfg.max_accel)  # refused, nothing written
    assert np.array_equal(written._forces, before)
