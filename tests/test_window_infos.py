"""TrajectoryWindow(infos=True): windows and graphs leave any vectorised env through infos."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import supersuit as ss
from swarm_suite import run_pettingzoo_suite

import envs


def _win(length: int = 3, infos: bool = True, **kw: object) -> envs.TrajectoryWindow:
    kw.setdefault("max_cycles", 6)
    env = envs.FlockingEnv(n_robots=5, spawn_size=2.0, **kw)  # type: ignore[arg-type]
    return envs.TrajectoryWindow(env, length=length, infos=infos)


def test_pettingzoo_suite_with_window_infos_and_no_dead_agent_warnings() -> None:
    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=".*given info.*")  # STACK.md gotcha 8
        warnings.filterwarnings("error", message=".*dead.*")
        run_pettingzoo_suite(lambda **kw: _win(2, **kw))


def test_infos_carry_the_window_once_ready_and_the_final_one() -> None:
    win = _win(3)
    _, infos = win.reset(seed=0)
    assert all(info == {} for info in infos.values())
    policy = envs.FlockingPolicy()
    for t in range(1, 7):
        _, _, _, truncs, infos = win.step(policy(win))
        if t < 2:
            assert all("window" not in info for info in infos.values())
            continue
        states, adj = win.window()
        first = infos["robot_0"]
        assert all(info["window"] is first["window"] for info in infos.values())
        np.testing.assert_array_equal(first["window"], states)
        np.testing.assert_array_equal(first["graph"], adj)
        assert not first["window"].flags.writeable
    assert all(truncs.values()) and win.agents == []  # the truncation step had the last window
    with pytest.raises(ValueError, match="assignment destination is read-only"):
        first["window"][0, 0, 0] = 1.0


def test_default_leaves_infos_empty_and_length_one_fills_reset_infos() -> None:
    win = _win(3, infos=False)
    win.reset(seed=0)
    for _ in range(4):
        *_, infos = win.step({})
    assert all(info == {} for info in infos.values())
    one = _win(1)
    _, infos = one.reset(seed=0)
    assert infos["robot_3"]["window"].shape == (5, 1, 2)
    with pytest.raises(ValueError, match="infos must be a bool, actual value: 1"):
        envs.TrajectoryWindow(envs.FlockingEnv(3), infos=1)  # type: ignore[arg-type]


def test_windows_cross_supersuit_process_boundaries() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vec = ss.pettingzoo_env_to_vec_env_v1(_win(3, max_cycles=4))
        venv = ss.concat_vec_envs_v1(vec, 2, num_cpus=2, base_class="stable_baselines3")
    try:
        venv.reset()
        for t in range(1, 5):
            _, _, dones, infos = venv.step(np.zeros((10, 2), np.float32))
            if t >= 2:
                assert infos[0]["window"].shape == (5, 3, 2)
                assert infos[0]["window"] is infos[4]["window"]  # one env, one object
                assert not np.array_equal(infos[0]["window"], infos[5]["window"])
        assert dones.all() and "window" in infos[0]  # the final window survived auto-reset
    finally:
        venv.close()
