"""FormationEnv: PettingZoo contract, determinism, graph options, validation."""

from __future__ import annotations

import re

import numpy as np
import pettingzoo
import pytest
from swarm_suite import rollouts_equal, run_pettingzoo_suite, seeded_rollout

import envs


def _small(**kw: object) -> envs.FormationEnv:
    kw.setdefault("max_cycles", 30)
    return envs.FormationEnv(n_robots=5, p=0.5, **kw)  # type: ignore[arg-type]


def test_pettingzoo_suite() -> None:
    run_pettingzoo_suite(_small)


def test_registered_with_pettingzoo() -> None:
    env = pettingzoo.make("parallel", "swarmgraph/formation-v0", n_robots=4, p=0.3)
    assert isinstance(env, envs.FormationEnv) and env.metadata["name"] == "formation_v0"
    assert env.config.p == 0.3 and env.max_cycles == 150


def test_determinism_300_steps() -> None:
    first = seeded_rollout(_small(max_cycles=100), seed=11, n_steps=300)
    again = seeded_rollout(_small(max_cycles=100), seed=11, n_steps=300)
    other = seeded_rollout(_small(max_cycles=100), seed=12, n_steps=300)
    assert rollouts_equal(first, again)
    assert not rollouts_equal(first, other)


def test_graph_is_erdos_renyi_redrawn_per_reset_and_fixed_within_episode() -> None:
    env = envs.FormationEnv(n_robots=30, p=0.2)
    env.reset(seed=0)
    first = env.adjacency()
    assert set(np.unique(first)) <= {0.0, 1.0} and (first == first.T).all()
    assert not np.diag(first).any()
    for _ in range(5):
        env.step(envs.FormationPolicy()(env))
    np.testing.assert_array_equal(env.adjacency(), first)
    env.reset()
    assert not np.array_equal(env.adjacency(), first)
    density = np.mean([_density(env, 0.2, seed) for seed in range(10)])
    assert density == pytest.approx(0.2, abs=0.02)


def _density(env: envs.FormationEnv, p: float, seed: int) -> float:
    env.reset(seed=seed, options={"p": p})
    n = env.n_robots
    return float(env.adjacency().sum() / (n * (n - 1)))


def test_reset_options_p_and_adjacency() -> None:
    env = _small()
    env.reset(seed=0, options={"p": 0.0})
    assert not env.adjacency().any() and env.config.p == 0.0
    env.reset(seed=0, options={"p": 1.0})
    assert (env.adjacency() == 1 - np.eye(5)).all()
    env.reset(seed=0)
    assert env.config.p == 0.5  # options last one episode
    ring = np.roll(np.eye(5), 1, axis=1)
    ring = ring + ring.T
    env.reset(seed=0, options={"adjacency": ring})
    np.testing.assert_array_equal(env.adjacency(), ring)
    # issue 13: a misspelt key used to be ignored silently; it now raises, naming the key
    with pytest.raises(ValueError, match="unknown reset option 'unknown' for FormationEnv"):
        env.reset(seed=0, options={"adjacency": ring, "unknown": 1})
    with pytest.raises(ValueError, match=re.escape("p must be in [0, 1], got 1.5")):
        env.reset(options={"p": 1.5})
    with pytest.raises(ValueError, match=re.escape("must have shape (5, 5), got shape (4, 4)")):
        env.reset(options={"adjacency": np.zeros((4, 4))})
    with pytest.raises(ValueError, match=re.escape("symmetric and have a zero diagonal")):
        env.reset(options={"adjacency": np.triu(np.ones((5, 5)), k=1)})


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"n_robots": 0}, ValueError, "n_robots must be an int >= 2, got 0"),
        ({"p": -0.1}, ValueError, "p must be in [0, 1], got -0.1"),
        ({"dt": -1.0}, ValueError, "dt must be a finite float > 0, got -1.0"),
        ({"robot_radius": -1.0}, ValueError, "robot_radius must be a finite float > 0, got -1.0"),
        ({"render_mode": "window"}, ValueError, "got 'window'"),
        ({"comm_radius": 1.0}, TypeError, "unknown FormationConfig field(s): comm_radius"),
    ],
)
def test_constructor_validation(kwargs: dict[str, object], error: type, message: str) -> None:
    with pytest.raises(error, match=re.escape(message)):
        envs.FormationEnv(**kwargs)  # type: ignore[arg-type]


def test_observations_report_formation_errors() -> None:
    env = envs.FormationEnv(n_robots=6, p=1.0, formation_radius=1.0, n_neighbors=5)
    obs, _ = env.reset(seed=3)
    err = env.joint_state()[:, :2] - env.formation_targets()
    for i, agent in enumerate(env.possible_agents):
        np.testing.assert_allclose(obs[agent][:2], err[i], atol=1e-5)
        slots = obs[agent][4:].reshape(5, 5)
        expected = np.stack([err[j] - err[i] for j in range(6) if j != i])  # (5, 2)
        gap = np.linalg.norm(slots[:, None, :2] - expected[None], axis=-1)  # (slot, neighbour)
        assert (gap.min(axis=0) < 1e-4).all() and (gap.min(axis=1) < 1e-4).all()
    rewards = env.step({})[1]
    assert all(r <= 0 for r in rewards.values())


def test_formation_policy_ignores_non_neighbours() -> None:
    """Moving a robot that is not robot 0's neighbour leaves robot 0's action unchanged."""
    adj = np.zeros((4, 4))
    adj[0, 1] = adj[1, 0] = adj[2, 3] = adj[3, 2] = 1.0
    env = envs.FormationEnv(n_robots=4)
    env.reset(seed=0, options={"adjacency": adj})
    g = env.geometry
    base = envs.formation_control(g.pos, g.vel, env.formation_targets(), g.adj, env.config)
    moved = g.pos.copy()
    moved[2:] += 3.0
    other = envs.formation_control(moved, g.vel, env.formation_targets(), g.adj, env.config)
    np.testing.assert_array_equal(base[:2], other[:2])
    assert not np.allclose(base[2:], other[2:])
    np.testing.assert_allclose(
        np.stack(list(envs.FormationPolicy()(env).values())),
        np.clip(base, -env.config.max_accel, env.config.max_accel),
        rtol=1e-6,
    )
