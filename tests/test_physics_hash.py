"""pymunk's spatial hash (teams from ``physics_hash_threshold`` robots): deterministic per seed
and physical (contacts resolved, walls hold). Its statistics against the tree are a benchmark:
benchmarks/physics_hash.py."""

from __future__ import annotations

import re

import numpy as np
import pytest

import envs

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
