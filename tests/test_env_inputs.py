"""One rule for numbers at the env's door; impossible teams and misused steps refused at once."""

from __future__ import annotations

import dataclasses
import re
import time

import numpy as np
import pytest

import envs
from envs.config import FlockingConfig, FormationConfig


def _numeric_fields(cls: type) -> list[tuple[str, str]]:
    return [(f.name, f.type) for f in dataclasses.fields(cls) if f.type in ("float", "int")]


FIELDS = [
    (cls, name, kind)
    for cls in (FlockingConfig, FormationConfig)
    for name, kind in _numeric_fields(cls)
]


@pytest.mark.parametrize(
    ("cls", "name", "kind"), FIELDS, ids=[f"{c.__name__}.{n}" for c, n, _ in FIELDS]
)
def test_every_number_field_takes_numpy_scalars_and_refuses_non_numbers(
    cls: type, name: str, kind: str
) -> None:
    default = getattr(cls(), name)
    as_numpy = np.float32(default) if kind == "float" else np.int64(default)
    cfg = cls(**{name: as_numpy})
    stored = getattr(cfg, name)
    assert type(stored) is (float if kind == "float" else int) and stored == pytest.approx(default)
    bad = [True, np.bool_(False), 1 + 0j, str(default), np.array([default])]
    if kind == "int":
        bad.append(float(default))  # 8.0 is not an int
    for value in bad:
        with pytest.raises(ValueError, match=rf"^{name} must be .*, got {re.escape(repr(value))}$"):
            cls(**{name: value})


def test_numpy_scalars_give_the_same_episode_as_python_numbers() -> None:
    a = envs.FlockingEnv(np.int64(6), max_cycles=np.int32(5), dt=np.float64(0.04))
    b = envs.FlockingEnv(6, max_cycles=5, dt=0.04)
    for env in (a, b):
        env.reset(seed=3)
        for _ in range(5):
            env.step(envs.FlockingPolicy()(env))
    np.testing.assert_array_equal(a.joint_state(), b.joint_state())
    assert a.config == b.config


@pytest.mark.parametrize("n", [10**6, 10**5, 9000])
def test_a_team_that_cannot_fit_the_arena_is_refused_at_construction(n: int) -> None:
    start = time.perf_counter()
    with pytest.raises(ValueError, match=rf"n_robots must fit the arena, got {n}: at most about"):
        envs.FlockingEnv(n)
    assert time.perf_counter() - start < 2.0


def test_a_spawn_too_small_for_the_team_is_refused_at_reset_without_trying() -> None:
    env = envs.FlockingEnv(2000)  # fits the arena, not the default 5 m spawn square
    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"cannot place 2000 robots .* more than random placement"):
        env.reset(seed=0)
    assert time.perf_counter() - start < 2.0
    env.reset(seed=0, options={"spawn_size": 11.0})  # the same team fits a larger square
    assert env.joint_state().shape == (2000, 4)


def test_step_with_an_array_or_after_the_end_is_a_clear_error() -> None:
    env = envs.FlockingEnv(4, max_cycles=2)
    env.reset(seed=0)
    with pytest.raises(TypeError, match=r"got ndarray of shape \(4, 2\).*actions_from_array"):
        env.step(np.zeros((4, 2)))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="got list"):
        env.step([[0.0, 0.0]] * 4)  # type: ignore[arg-type]
    env.step({})
    env.step({})
    assert env.agents == []
    with pytest.raises(RuntimeError, match=r"after the episode ended .* at step 2\); call reset"):
        env.step({})


@pytest.mark.parametrize(
    "action",
    [
        np.array(["1", "2"]),
        ["1.5", "2"],
        np.array([1 + 2j, 0]),
        [1j, 0],
        np.array([True, False]),
        [None, 1.0],
        {"x": 1},
    ],
    ids=["str array", "str list", "complex array", "complex list", "bool", "None", "dict"],
)
def test_non_real_actions_are_refused_not_cast(action: object) -> None:
    env = envs.FlockingEnv(3)
    env.reset(seed=0)
    for actions in ({"robot_1": action}, dict.fromkeys(env.agents, action)):
        with pytest.raises(ValueError, match=r"action of robot_\d must hold real numbers"):
            env.step(actions)


def test_integer_actions_equal_float_actions() -> None:
    steps = []
    for act in (np.array([1, -2]), np.array([1.0, -2.0])):
        env = envs.FlockingEnv(3)
        env.reset(seed=0)
        env.step(dict.fromkeys(env.agents, act))
        steps.append(env.joint_state())
    np.testing.assert_array_equal(*steps)
