"""Envs pickle by their constructor arguments, so vectorising libraries make independent copies."""

from __future__ import annotations

import copy
import pickle
import warnings

import numpy as np
import pytest
import supersuit as ss

import envs


def _spawn(env: object, seed: int | None = None) -> np.ndarray:
    env.reset(seed=seed)  # type: ignore[attr-defined]
    return env.unwrapped.joint_state()  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    "make",
    [
        lambda: envs.FlockingEnv(7, max_cycles=9, spawn_size=2.0, render_mode="rgb_array"),
        lambda: envs.FormationEnv(7, p=0.4, max_cycles=9, formation_radius=1.0),
    ],
    ids=["flocking", "formation"],
)
def test_pickle_rebuilds_from_constructor_arguments(make: object) -> None:
    env = make()  # type: ignore[operator]
    env.max_cycles = 4  # set after construction (as parallel_api_test does): kept
    env.reset(seed=0)
    for clone in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert type(clone) is type(env) and clone is not env
        assert clone.config == env._base_config and clone.render_mode == env.render_mode
        assert clone.max_cycles == 4 and clone.possible_agents == env.possible_agents
        with pytest.raises(RuntimeError, match="call reset"):  # a fresh, unreset env
            clone.joint_state()
        assert clone.np_random is not env.np_random
        # seeded, a copy replays the original exactly; unseeded, it draws its own episode
        np.testing.assert_array_equal(_spawn(clone, 5), _spawn(env, 5))
    a, b = pickle.loads(pickle.dumps(env)), pickle.loads(pickle.dumps(env))
    assert not np.array_equal(_spawn(a), _spawn(b))


def test_trajectory_window_pickles_with_a_fresh_env() -> None:
    win = envs.TrajectoryWindow(envs.FormationEnv(5), length=3, target="last", infos=True)
    win.reset(seed=1)
    clone = pickle.loads(pickle.dumps(win))
    assert (clone.length, clone.target, clone.infos) == (3, "last", True)
    assert clone.n_buffered == 0 and isinstance(clone.unwrapped, envs.FormationEnv)
    assert clone.unwrapped is not win.unwrapped


def _supersuit(env: object, k: int, num_cpus: int) -> object:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SuperSuit's own deprecation notes
        vec = ss.pettingzoo_env_to_vec_env_v1(env)
        return ss.concat_vec_envs_v1(vec, k, num_cpus=num_cpus, base_class="stable_baselines3")


def test_supersuit_copies_spawn_different_flocks_and_graphs() -> None:
    flock = _supersuit(envs.FlockingEnv(6, max_cycles=5), 3, num_cpus=0)
    copies = [v.par_env for v in flock.venv.vec_envs]
    for _ in range(2):  # every episode, not only the first
        flock.reset()
        spawns = [c.joint_state() for c in copies]
        assert not np.array_equal(spawns[0], spawns[1])
        assert not np.array_equal(spawns[1], spawns[2])
        for _ in range(5):
            flock.step(np.zeros((18, 2), np.float32))
    form = _supersuit(envs.FormationEnv(8, p=0.5), 3, num_cpus=0)
    form.reset()
    graphs = [v.par_env.adjacency() for v in form.venv.vec_envs]
    assert not np.array_equal(graphs[0], graphs[1]) or not np.array_equal(graphs[1], graphs[2])
    # seeded through SuperSuit's ConcatVecEnv (copy i gets seed + i): reproducible. (Its SB3
    # wrapper's reset(seed=...) raises AttributeError upstream: ConcatVecEnv has no seed().)
    obs_a, _ = form.venv.reset(seed=3)
    np.testing.assert_array_equal(obs_a, form.venv.reset(seed=3)[0])
    assert not np.array_equal(obs_a[:8], obs_a[8:16])


def test_supersuit_process_copies_are_independent() -> None:
    flock = _supersuit(envs.FlockingEnv(6, max_cycles=5), 2, num_cpus=2)
    try:
        obs = flock.reset().reshape(2, 6, -1)  # own (x, y) first: the spawn
        assert not np.array_equal(obs[0, :, :2], obs[1, :, :2])
    finally:
        flock.close()
