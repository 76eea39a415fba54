"""envs.TeamSizes: a team size drawn per episode, inside PettingZoo's API."""

from __future__ import annotations

import functools
import pickle

import numpy as np
import pytest
from swarm_suite import rollouts_equal, run_pettingzoo_suite, seeded_rollout

import envs


def _make(m: int, max_cycles: int = 20, **kw: object) -> envs.FlockingEnv:
    return envs.FlockingEnv(m, max_cycles=max_cycles, spawn_size=2.0, **kw)  # type: ignore[arg-type]


def _team(sizes: tuple[int, ...] = (3, 5, 8), **kw: object) -> envs.TeamSizes:
    return envs.TeamSizes(functools.partial(_make, **kw), sizes)


def test_pettingzoo_suite_and_seeding() -> None:
    # PettingZoo's max_cycles_test resets unseeded and asserts that the *median* agent of
    # possible_agents acts max_cycles + 1 times: that holds only for teams of at least half
    # the possible agents, so the suite runs with sizes (5, 7, 8) of 8 (with (3, 5, 8) a draw
    # of 3 failed it about one run in five).
    run_pettingzoo_suite(lambda **kw: _team((5, 7, 8), **kw))
    assert rollouts_equal(seeded_rollout(_team(), 3, 60), seeded_rollout(_team(), 3, 60))


def test_each_episode_draws_a_size_and_plays_a_prefix_of_the_agents() -> None:
    team = _team()
    assert team.possible_agents == [f"robot_{i}" for i in range(8)]
    seen = set()
    team.reset(seed=0)
    for _ in range(12):
        obs, _ = team.reset()
        m = len(team.agents)
        seen.add(m)
        assert team.agents == team.possible_agents[:m] and list(obs) == team.agents
        assert team.joint_state().shape == (m, 4) and team.adjacency().shape == (m, m)
        assert team.state().shape == team.state_space.shape
        assert team.state_space.contains(team.state())
    assert seen == {3, 5, 8}
    team.reset(seed=1, options={"team_size": 5, "spawn_size": 1.0})
    assert len(team.agents) == 5 and team.current.config.spawn_size == 1.0
    with pytest.raises(ValueError, match=r"team_size option must be one of \(3, 5, 8\), got 4"):
        team.reset(options={"team_size": 4})
    with pytest.raises(ValueError, match="sizes must be a non-empty sequence of ints >= 2"):
        envs.TeamSizes(_make, [1])


def test_window_and_policy_follow_the_team_size() -> None:
    win = envs.TrajectoryWindow(_team(), length=4, infos=True)
    policy = envs.FlockingPolicy()
    win.reset(seed=2)
    for size in (3, 8, 5):
        win.reset(options={"team_size": size})
        m = len(win.agents)
        assert m == size
        for _ in range(4):
            *_, infos = win.step(policy(win.unwrapped.current))
        states, adj = win.window()
        assert states.shape == (m, 4, 2) and adj.shape == (m, m)
        assert infos["robot_0"]["window"].shape == (m, 4, 2)


def test_pickled_copies_are_independent() -> None:
    team = _team()
    a, b = pickle.loads(pickle.dumps(team)), pickle.loads(pickle.dumps(team))
    sizes_a = [len(a.reset()[0]) for _ in range(8)]
    sizes_b = [len(b.reset()[0]) for _ in range(8)]
    assert sizes_a != sizes_b or not np.array_equal(a.joint_state(), b.joint_state())


def test_rl_libraries_cannot_take_a_changing_team_yet() -> None:
    """The reasons docs/rl.md gives; if a library learns it, this fails and the docs move."""
    import warnings

    import supersuit as ss
    from torchrl.envs import PettingZooWrapper

    team = _team((3, 5))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vec = ss.pettingzoo_env_to_vec_env_v1(team)
        with pytest.raises(AssertionError, match="agent death"):
            for _ in range(10):  # some reset draws 3 of 5 robots
                vec.reset()
        with pytest.raises(KeyError, match="robot_"):  # at construction (it resets) or later
            torchrl_env = PettingZooWrapper(env=_team((3, 5)), use_mask=True)
            for _ in range(10):
                torchrl_env.reset()
