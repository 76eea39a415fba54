"""TrajectoryWindow: raw-vs-wrapped oracle, targets, reset, copies, validation, PettingZoo suite."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest
from swarm_suite import run_pettingzoo_suite

import envs


def _flock(**kw: Any) -> envs.FlockingEnv:
    return envs.FlockingEnv(n_robots=6, spawn_size=2.5, **kw)


@pytest.mark.parametrize(
    "make",
    [
        lambda **kw: envs.TrajectoryWindow(
            envs.FlockingEnv(n_robots=5, spawn_size=2.0, **{"max_cycles": 30, **kw}), 4
        ),
        lambda **kw: envs.TrajectoryWindow(
            envs.FormationEnv(n_robots=5, p=0.5, **{"max_cycles": 30, **kw}), 3, target="last"
        ),
    ],
    ids=["flocking", "formation"],
)
def test_pettingzoo_suite_wrapped(make: Any) -> None:
    run_pettingzoo_suite(make)


def test_window_oracle_against_raw_env() -> None:
    length = 4
    raw, win = _flock(max_cycles=12), envs.TrajectoryWindow(_flock(max_cycles=12), length)
    raw.reset(seed=7)
    obs_w, _ = win.reset(seed=7)
    states, graphs = [raw.joint_state()[:, :2]], [raw.adjacency()]
    policy = envs.FlockingPolicy()
    for t in range(12):
        assert win.ready == (t + 1 >= length)
        if win.ready:
            got, adj = win.window()
            np.testing.assert_array_equal(got, np.stack(states[-length:], axis=1))
            np.testing.assert_array_equal(adj, np.mean(graphs[-length:], axis=0))
        actions = policy(raw)
        out_raw = raw.step(actions)
        out_win = win.step(actions)
        for d_raw, d_win in zip(out_raw, out_win, strict=True):  # pass-through, untouched
            assert d_raw.keys() == d_win.keys()
            for key in d_raw:
                np.testing.assert_array_equal(d_raw[key], d_win[key])
        states.append(raw.joint_state()[:, :2])
        graphs.append(raw.adjacency())
    assert obs_w.keys() == set(raw.possible_agents)


def test_last_target_and_state_dims() -> None:
    win = envs.TrajectoryWindow(_flock(), 3, target="last", state_dims=(2, 3, 0))
    win.reset(seed=1)
    for _ in range(5):
        win.step(envs.FlockingPolicy()(win))
    states, adj = win.window()
    base = win.unwrapped
    assert states.shape == (6, 3, 3)
    np.testing.assert_array_equal(states[:, -1], base.joint_state()[:, [2, 3, 0]])
    np.testing.assert_array_equal(adj, base.adjacency())


def test_reset_clears_and_window_returns_copies() -> None:
    win = envs.TrajectoryWindow(_flock(), 2)
    win.reset(seed=0)
    win.step(envs.FlockingPolicy()(win))
    states, adj = win.window()
    states[:] = 1e9
    adj[:] = -1.0
    again, adj_again = win.window()
    assert np.abs(again).max() < 1e3 and (adj_again >= 0).all()
    win.reset(seed=0)
    assert not win.ready
    with pytest.raises(
        RuntimeError,
        match=re.escape("window() needs 2 buffered states, only 1 buffered since reset"),
    ):
        win.window()


def test_spaces_and_max_cycles_pass_through() -> None:
    env = _flock(max_cycles=5)
    win = envs.TrajectoryWindow(env, 3)
    assert win.observation_space("robot_0") is env.observation_space("robot_0")
    assert win.action_space("robot_2") is env.action_space("robot_2")
    assert win.state_space is env.state_space and win.unwrapped is env


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"length": 0}, ValueError, "length must be an int >= 1, actual value: 0"),
        ({"length": 2.5}, ValueError, "length must be an int >= 1, actual value: 2.5"),
        ({"length": 3, "target": "max"}, ValueError, "actual value: 'max'"),
        ({"length": 3, "state_dims": (0, 4)}, ValueError, "[0, 4), actual value: (0, 4)"),
        ({"length": 3, "state_dims": ()}, ValueError, "actual value: ()"),
    ],
)
def test_argument_validation(kwargs: dict[str, Any], error: type, message: str) -> None:
    with pytest.raises(error, match=re.escape(message)):
        envs.TrajectoryWindow(_flock(), **kwargs)
