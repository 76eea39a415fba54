"""normalize=True: observations and actions in [-1, 1], the same physics underneath."""

from __future__ import annotations

import functools
import pickle
import re

import numpy as np
import pytest
from swarm_suite import run_pettingzoo_suite

import envs
from envs.scaling import observation_scale


def _pair(cls: type, **kw: object) -> tuple[envs.SwarmEnv, envs.SwarmEnv]:
    kw.setdefault("max_cycles", 30)
    return cls(6, **kw), cls(6, normalize=True, **kw)


@pytest.mark.parametrize("cls", [envs.FlockingEnv, envs.FormationEnv])
def test_pettingzoo_suite_normalized(cls: type) -> None:
    run_pettingzoo_suite(lambda **kw: cls(5, normalize=True, **{"max_cycles": 30, **kw}))


@pytest.mark.parametrize("cls", [envs.FlockingEnv, envs.FormationEnv])
def test_same_physics_scaled_io(cls: type) -> None:
    raw, norm = _pair(cls)
    box = norm.action_space("robot_0")
    assert (box.low == -1).all() and (box.high == 1).all()
    assert norm.observation_space("robot_3").bounded_below.all()
    assert (norm.observation_space("robot_3").high == 1).all()
    scale = observation_scale(raw.config)
    obs_r, _ = raw.reset(seed=4)
    obs_n, _ = norm.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-1.2, 1.2, (6, 2))  # partly outside the Box: clipped
        expected = np.clip(np.stack(list(obs_r.values())) / scale, -1, 1)
        np.testing.assert_allclose(np.stack(list(obs_n.values())), expected, atol=1e-6)
        assert all(norm.observation_space(k).contains(v) for k, v in obs_n.items())
        # normalised actions are float32 (the Box dtype) and scaled in float32
        accel = np.clip(a.astype(np.float32), -1, 1) * np.float32(raw.config.max_accel)
        obs_r, rew_r, *_ = raw.step(dict(zip(raw.agents, accel, strict=True)))
        obs_n, rew_n, *_ = norm.step(dict(zip(norm.agents, a, strict=True)))
        assert rew_r == rew_n  # identical physics, rewards in SI units
    np.testing.assert_array_equal(raw.state(), norm.state())


def test_scripted_policy_and_actions_from_array_keep_working() -> None:
    raw, norm = _pair(envs.FlockingEnv)
    policy = envs.FlockingPolicy()
    raw.reset(seed=1)
    norm.reset(seed=1)
    for _ in range(10):
        act = policy(norm)
        assert all(np.abs(v).max() <= 1 for v in act.values())  # in the env's action units
        raw.step(policy(raw))
        norm.step(act)
    # float32 rounding of accel / max_accel * max_accel only
    np.testing.assert_allclose(norm.joint_state(), raw.joint_state(), atol=1e-4)
    act = norm.actions_from_array(np.full((6, 2), 10.0))  # m/s² in, fractions out
    np.testing.assert_allclose(np.stack(list(act.values())), 0.5)
    act["robot_0"][:] = 0.0  # edits to the handed-out rows count, as in SwarmEnv
    norm.step(act)
    assert norm.config.max_accel == 20.0


def test_bad_normalized_actions_and_flags_raise() -> None:
    _, norm = _pair(envs.FormationEnv)
    norm.reset(seed=0)
    with pytest.raises(ValueError, match="action of robot_2 must be numeric, got 'x'"):
        norm.step({"robot_2": "x"})
    with pytest.raises(ValueError, match="action of robot_1 is not finite"):
        norm.step({"robot_1": [np.nan, 0.0]})
    with pytest.raises(ValueError, match=re.escape("normalize must be a bool, got 1")):
        envs.FlockingEnv(4, normalize=1)  # type: ignore[arg-type]
    clone = pickle.loads(pickle.dumps(norm))
    assert clone.normalize and clone.action_space("robot_0").high[0] == 1.0


def test_vector_env_takes_normalized_rows() -> None:
    make = functools.partial(envs.FlockingEnv, 5, max_cycles=8, normalize=True)
    venv = envs.SwarmVectorEnv(make, 2)
    assert venv.action_space.high[0] == 1.0
    obs, _ = venv.reset(seed=2)
    alone = make()
    alone.reset(seed=2)
    for _ in range(5):
        rows = np.full((10, 2), 0.3, np.float32)
        obs, *_ = venv.step(rows)
        ref, *_ = alone.step(dict(zip(alone.agents, rows[:5], strict=True)))
        assert np.abs(obs).max() <= 1.0
        np.testing.assert_allclose(obs[:5], np.stack(list(ref.values())), atol=1e-6)
