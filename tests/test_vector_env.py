"""envs.SwarmVectorEnv: same numbers as the envs stepped alone, auto-reset, seeding, windows."""

from __future__ import annotations

import functools
import re

import numpy as np
import pytest

import envs


def _flock(n: int = 5, max_cycles: int = 6) -> envs.FlockingEnv:
    return envs.FlockingEnv(n, max_cycles=max_cycles, spawn_size=2.0)


def _actions(rng: np.random.Generator, rows: int) -> np.ndarray:
    return rng.uniform(-3.0, 3.0, (rows, 2)).astype(np.float32)


def test_matches_envs_stepped_alone_through_an_auto_reset() -> None:
    k, n, cycles = 3, 5, 6
    venv = envs.SwarmVectorEnv(functools.partial(_flock, n, cycles), num_envs=k)
    alone = [_flock(n, cycles) for _ in range(k)]
    obs, _ = venv.reset(seed=7)
    ref = [e.reset(seed=7 + j)[0] for j, e in enumerate(alone)]  # env j gets seed + j
    np.testing.assert_array_equal(obs, np.concatenate([np.stack(list(o.values())) for o in ref]))
    rng = np.random.default_rng(0)
    for t in range(1, 2 * cycles + 1):
        act = _actions(rng, k * n)
        obs, rew, term, trunc, infos = venv.step(act)
        for j, env in enumerate(alone):
            o, r, _, tr, _ = env.step(dict(zip(env.agents, act[j * n : (j + 1) * n], strict=True)))
            rows = slice(j * n, (j + 1) * n)
            np.testing.assert_array_equal(rew[rows], list(r.values()))
            assert list(trunc[rows]) == list(tr.values()) == [t % cycles == 0] * n
            last = np.stack(list(o.values()))
            if t % cycles:
                np.testing.assert_array_equal(obs[rows], last)
                assert "terminal_observation" not in infos[j * n]
                continue
            # the episode ended: the last obs moved to the infos, the reset obs came back
            term_obs = np.stack(
                [infos[i]["terminal_observation"] for i in range(*rows.indices(k * n))]
            )
            np.testing.assert_array_equal(term_obs, last)
            assert all(infos[i]["TimeLimit.truncated"] for i in range(j * n, (j + 1) * n))
            assert not term[rows].any()
            fresh, _ = env.reset()  # the env's stream continues, as the vector env's did
            np.testing.assert_array_equal(obs[rows], np.stack(list(fresh.values())))


def test_copies_draw_independent_streams_and_seeds_reproduce() -> None:
    make = functools.partial(_flock, 6)
    a, b = envs.SwarmVectorEnv(make, 3), envs.SwarmVectorEnv(make, 3)
    obs, _ = a.reset()
    spawn = obs.reshape(3, 6, -1)[:, :, :2]
    assert not np.array_equal(spawn[0], spawn[1]) and not np.array_equal(spawn[1], spawn[2])
    np.testing.assert_array_equal(a.reset(seed=3)[0], b.reset(seed=3)[0])
    np.testing.assert_array_equal(a.reset(seed=[3, None, 5])[0][:6], b.reset(seed=[3, 9, 9])[0][:6])


def test_mixed_team_sizes_and_attribute_access() -> None:
    venv = envs.SwarmVectorEnv([functools.partial(_flock, 3), functools.partial(_flock, 5)])
    obs, infos = venv.reset(seed=0)
    assert obs.shape == (8, 34) and len(infos) == 8 and venv.num_envs == 2
    assert [venv.agent_env(i) for i in (0, 2, 3, 7)] == [0, 0, 1, 1]
    assert venv.get_attr("n_robots") == [3, 5]
    venv.set_attr("max_cycles", 2, indices=[1])
    assert venv.get_attr("max_cycles") == [6, 2]
    states = venv.call("joint_state", indices=[1])
    assert len(states) == 1 and states[0].shape == (5, 4)
    venv.step(np.zeros((8, 2), np.float32))
    *_, trunc, _ = venv.step(np.zeros((8, 2), np.float32))
    assert list(trunc) == [False] * 3 + [True] * 5  # only env 1 hit its (new) time limit
    with pytest.raises(TypeError, match=r"every env to be an envs\.TrajectoryWindow"):
        venv.windows()
    wins = envs.SwarmVectorEnv(
        [lambda: envs.TrajectoryWindow(_flock(3)), lambda: envs.TrajectoryWindow(_flock(5))]
    )
    with pytest.raises(TypeError, match="one team size in every env"):
        wins.windows()
    with pytest.raises(IndexError, match=re.escape("env indices must be in [0, 2), got [4]")):
        venv.get_attr("n_robots", indices=[4])


def test_windows_batched_and_final_window_in_infos() -> None:
    def make() -> envs.TrajectoryWindow:
        return envs.TrajectoryWindow(_flock(4, 5), length=3, infos=True)

    venv = envs.SwarmVectorEnv(make, 2)
    venv.reset(seed=1)
    states, graphs, ready = venv.windows()
    assert states.shape == (2, 4, 3, 2) and graphs.shape == (2, 4, 4) and not ready.any()
    for t in range(1, 6):
        _, _, _, trunc, infos = venv.step(np.zeros((8, 2), np.float32))
        if t < 5:
            states, graphs, ready = venv.windows()
            assert ready.all() == (t >= 2)
            for j, env in enumerate(venv.envs):
                if t >= 2:
                    np.testing.assert_array_equal(states[j], env.window()[0])
                    assert infos[4 * j]["window"] is infos[4 * j + 3]["window"]
                    np.testing.assert_array_equal(infos[4 * j]["graph"], env.window()[1])
    # truncation step: the infos keep the ended episode's last window; the new one is empty
    assert trunc.all() and not venv.windows()[2].any()
    final = infos[0]["window"]
    own_xy = np.stack([infos[i]["terminal_observation"][:2] for i in range(4)])  # float32
    np.testing.assert_allclose(final[:, -1, :], own_xy, atol=1e-5)


def test_bad_use_raises_clear_errors() -> None:
    venv = envs.SwarmVectorEnv(functools.partial(_flock, 3), 2)
    with pytest.raises(RuntimeError, match=re.escape("call reset() before step()")):
        venv.step(np.zeros((6, 2)))
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape("must have shape (6, 2), got shape (3, 2)")):
        venv.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="num_envs must be an int >= 1, got 0"):
        envs.SwarmVectorEnv(functools.partial(_flock, 3), 0)
    with pytest.raises(ValueError, match="spaces differ"):
        envs.SwarmVectorEnv([_flock, lambda: envs.FlockingEnv(5, n_neighbors=2)])
    with pytest.raises(ValueError, match="one seed and one options entry per env"):
        venv.reset(seed=[1])


@pytest.mark.parametrize(
    "make",
    [
        lambda: envs.FlockingEnv(6),
        lambda: envs.FlockingEnv(6, link_drop_prob=0.3),
        lambda: envs.FlockingEnv(6, spatial_index_threshold=2),
        lambda: envs.FormationEnv(6),
    ],
    ids=["flocking", "flocking-faults", "flocking-grid", "formation"],
)
def test_swarm_observation_dicts_are_the_rows_of_one_array(make: object) -> None:
    """The layout the vector env's no-copy path relies on (envs.SwarmEnv docstring)."""
    env = make()  # type: ignore[operator]
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        rows = list(obs.values())
        base = rows[0].base
        assert base is not None and base.shape == (6, 34) and base.dtype == np.float32
        assert all(r.base is base for r in rows)
        np.testing.assert_array_equal(np.stack(rows), base)  # in agent order
        obs, *_ = env.step(env.actions_from_array(np.ones((6, 2))))


@pytest.mark.parametrize("normalize", [False, True])
def test_fast_action_path_stays_exact_when_the_env_packs_other_actions(normalize: bool) -> None:
    make = functools.partial(envs.FlockingEnv, 6, max_cycles=40, normalize=normalize)
    venv, alone = envs.SwarmVectorEnv(make, 1), make()
    venv.reset(seed=3)
    alone.reset(seed=3)
    policy = envs.FlockingPolicy()
    for t in range(12):
        ref = policy(alone)
        if t % 2:  # the policy packs its own rows inside the vector env's env
            rows = np.stack(list(policy(venv.envs[0]).values()))
        else:
            rows = np.stack(list(ref.values()))
        obs, rew, *_ = venv.step(rows)
        o, r, *_ = alone.step(ref)
        np.testing.assert_array_equal(obs, np.stack(list(o.values())))
        np.testing.assert_array_equal(rew, list(r.values()))
    bad = np.zeros((6, 2), np.float32)
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="action of robot_4 is not finite"):
        venv.step(bad)
