"""FlockingEnv: PettingZoo contract, determinism, validation, observations, ground truth."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pettingzoo
import pytest
from swarm_suite import rollouts_equal, run_pettingzoo_suite, seeded_rollout

import envs


def _small(**kw: object) -> envs.FlockingEnv:
    kw.setdefault("max_cycles", 30)
    return envs.FlockingEnv(n_robots=5, spawn_size=2.0, **kw)  # type: ignore[arg-type]


def test_pettingzoo_suite() -> None:
    run_pettingzoo_suite(_small)


def test_registered_with_pettingzoo() -> None:
    env = pettingzoo.make("parallel", "swarmgraph/flocking-v0", n_robots=4, max_cycles=7)
    assert isinstance(env, envs.FlockingEnv)
    assert env.max_cycles == 7 and env.metadata["name"] == "flocking_v0"
    assert env.possible_agents == ["robot_0", "robot_1", "robot_2", "robot_3"]


def test_determinism_300_steps() -> None:
    def make() -> envs.FlockingEnv:
        return envs.FlockingEnv(n_robots=6, max_cycles=100, process_noise_std=0.05)

    first = seeded_rollout(make(), seed=3, n_steps=300)
    again = seeded_rollout(make(), seed=3, n_steps=300)
    other = seeded_rollout(make(), seed=4, n_steps=300)
    assert rollouts_equal(first, again)
    assert not np.array_equal(first[0][0], other[0][0])
    assert not rollouts_equal(first, other)


def test_spaces_identical_and_truncation_empties_agents() -> None:
    env = _small(max_cycles=3)
    assert env.observation_space("robot_1") is env.observation_space("robot_1")
    assert env.action_space("robot_1") is env.action_space("robot_1")
    env.reset(seed=0)
    for t in range(3):
        _, _, terms, truncs, _ = env.step(envs.FlockingPolicy()(env))
        assert not any(terms.values()) and all(truncs.values()) == (t == 2)
    assert env.agents == []
    assert env.sim_time == pytest.approx(3 * env.dt) and env.dt == 0.04


def test_observations_inside_box_under_extreme_actions() -> None:
    env = envs.FlockingEnv(n_robots=8, max_cycles=60, arena_size=3.0, spawn_size=2.0)
    obs, _ = env.reset(seed=1)
    space = env.observation_space("robot_0")
    while env.agents:
        for o in obs.values():
            assert o.dtype == np.float32 and space.contains(o)
        assert env.state_space.contains(env.state())
        obs, *_ = env.step({a: np.array([1e6, -1e6], dtype=np.float32) for a in env.agents})


def test_observation_layout_matches_geometry() -> None:
    env = envs.FlockingEnv(n_robots=12, n_neighbors=3, spawn_size=2.0)
    obs, _ = env.reset(seed=2)
    g, adj = env.geometry, env.adjacency()
    for i, agent in enumerate(env.possible_agents):
        o = obs[agent].astype(np.float64)
        np.testing.assert_allclose(o[:4], env.joint_state()[i], atol=1e-5)
        nbrs = np.flatnonzero(adj[i] > 0)
        nbrs = nbrs[np.argsort(g.dist[i, nbrs], kind="stable")][:3]
        slots = o[4:].reshape(3, 5)
        for k, j in enumerate(nbrs):
            np.testing.assert_allclose(slots[k, :2], g.pos[j] - g.pos[i], atol=1e-5)
            np.testing.assert_allclose(slots[k, 4], adj[i, j], atol=1e-6)
        assert not slots[len(nbrs) :].any()  # empty slots are masked to zero


def test_adjacency_is_bump_of_positions_brute_force() -> None:
    env = envs.FlockingEnv(n_robots=15, spawn_size=3.0)
    env.reset(seed=5)
    for _ in range(10):
        env.step(envs.FlockingPolicy()(env))
    pos, adj, cfg = env.joint_state()[:, :2], env.adjacency(), env.config
    r_sigma = (np.sqrt(1 + cfg.epsilon * cfg.comm_radius**2) - 1) / cfg.epsilon
    for i in range(15):
        for j in range(15):
            d = float(np.linalg.norm(pos[j] - pos[i]))
            s = (np.sqrt(1 + cfg.epsilon * d * d) - 1) / cfg.epsilon / r_sigma
            expected = 0.0 if i == j else float(envs.bump(np.array(s), cfg.h))
            assert adj[i, j] == pytest.approx(expected, abs=1e-12)
    assert (adj == adj.T).all() and (adj >= 0).all() and not np.diag(adj).any()


def test_actions_clipped_to_box() -> None:
    env_a, env_b = _small(), _small()
    env_a.reset(seed=0)
    env_b.reset(seed=0)
    big = {a: np.array([100.0, -100.0]) for a in env_a.agents}
    edge = {a: np.array([env_a.config.max_accel, -env_a.config.max_accel]) for a in env_b.agents}
    env_a.step(big)
    env_b.step(edge)
    np.testing.assert_array_equal(env_a.joint_state(), env_b.joint_state())


@pytest.mark.parametrize(
    ("actions", "message"),
    [
        ({"robot_0": [np.nan, 0.0]}, "action of robot_0 is not finite"),
        ({"robot_3": [0.0, np.inf]}, "action of robot_3 is not finite"),
        ({"robot_9": [0.0, 0.0]}, "unknown agent 'robot_9'"),
        ({"robot_1": [0.0, 0.0, 0.0]}, "got shape (3,)"),
    ],
)
def test_bad_actions_raise(actions: dict[str, list[float]], message: str) -> None:
    env = _small()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape(message)):
        env.step(actions)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"n_robots": 1}, ValueError, "n_robots must be an int >= 2, got 1"),
        ({"comm_radius": -1.0}, ValueError, "comm_radius must be a finite float > 0, got -1.0"),
        ({"robot_radius": -0.1}, ValueError, "robot_radius must be a finite float > 0, got -0.1"),
        ({"dt": 0.0}, ValueError, "dt must be a finite float > 0, got 0.0"),
        ({"render_mode": "ansi"}, ValueError, "render_mode must be None, 'rgb_array' or 'human'"),
        ({"max_cycles": 0}, ValueError, "max_cycles must be an int >= 1, got 0"),
        ({"spawn_size": 50.0}, ValueError, "spawn_size must be in (0, arena_size"),
        ({"gravity": 9.8}, TypeError, "unknown FlockingConfig field(s): gravity"),
    ],
)
def test_constructor_validation(kwargs: dict[str, object], error: type, message: str) -> None:
    with pytest.raises(error, match=re.escape(message)):
        envs.FlockingEnv(**kwargs)  # type: ignore[arg-type]


def test_reset_options_last_one_episode_and_are_validated() -> None:
    env = _small()
    env.reset(seed=0, options={"desired_distance": 1.0, "spawn_size": 1.0, "comm_radius": 1.5})
    assert (env.config.desired_distance, env.config.comm_radius) == (1.0, 1.5)
    assert np.abs(env.joint_state()[:, :2]).max() <= 0.5
    env.reset(seed=0, options={"options": 1})  # PettingZoo's API-test probe is accepted
    assert env.config == envs.FlockingConfig(spawn_size=2.0)
    with pytest.raises(
        ValueError, match=re.escape("comm_radius must be a finite float > 0, got -2")
    ):
        env.reset(options={"comm_radius": -2})
    with pytest.raises(ValueError, match=re.escape("desired_distance must be < comm_radius")):
        env.reset(options={"desired_distance": 2.0})


def test_render_rgb_array_shows_robots_and_edges() -> None:
    env = envs.FlockingEnv(n_robots=4, render_mode="rgb_array", arena_size=3.0, spawn_size=1.0)
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None and frame.dtype == np.uint8 and frame.shape == (400, 400, 3)
    robot = (frame == [200, 60, 40]).all(axis=-1).sum()
    edge = (frame == [120, 160, 220]).all(axis=-1).sum()
    assert robot >= 4 * 20 and (edge > 0) == bool((env.adjacency() > 0).any())
    human = envs.FlockingEnv(n_robots=4, render_mode="human")
    human.reset(seed=0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert human.render() is None
    assert caught


def test_accessors_before_reset_raise() -> None:
    with pytest.raises(RuntimeError, match=re.escape("call reset() before")):
        envs.FlockingEnv(n_robots=3).adjacency()
