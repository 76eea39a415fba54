"""Communication-link faults: scheduled outages, random link drops, one degraded graph for all."""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest
from swarm_suite import rollouts_equal, seeded_rollout

import envs


def _complete_flock(**kw: Any) -> envs.FlockingEnv:
    """Six robots spawned 0.8 m apart at most: every pair is linked (comm radius 1.2 m)."""
    return envs.FlockingEnv(n_robots=6, spawn_size=0.8, **kw)


def _complete_formation(**kw: Any) -> envs.FormationEnv:
    return envs.FormationEnv(n_robots=6, p=1.0, **kw)


@pytest.mark.parametrize("make", [_complete_flock, _complete_formation], ids=["flock", "form"])
def test_outage_zeroes_the_link_exactly_during_its_window(make: Any) -> None:
    env = make(max_cycles=20)
    env.reset(seed=0, options={"outages": [(1, 3, 4, 9)]})
    env.schedule_outage(5, 2, 12, 14)  # i > j is the same undirected link
    policy = envs.FlockingPolicy() if isinstance(env, envs.FlockingEnv) else envs.FormationPolicy()
    seen = []
    for t in range(17):
        adj, nominal = env.adjacency(), env.nominal_adjacency()
        for (i, j), (start, end) in (((1, 3), (4, 9)), ((2, 5), (12, 14))):
            assert nominal[i, j] > 0  # the link exists: the check is not vacuous
            down = start <= t < end
            assert (adj[i, j] == 0 and adj[j, i] == 0) == down, (t, i, j)
            if not down:
                assert adj[i, j] == nominal[i, j]
        untouched = np.ones_like(adj, dtype=bool)
        untouched[[1, 3, 2, 5], [3, 1, 5, 2]] = False
        np.testing.assert_array_equal(adj[untouched], nominal[untouched])
        seen.append(adj[1, 3] == 0)
        env.step(policy(env))
    assert sum(seen) == 5


def test_outage_applies_at_once_and_reset_clears_it() -> None:
    env = _complete_flock()
    env.reset(seed=1)
    assert env.adjacency()[0, 4] > 0
    env.schedule_outage(0, 4, 0, 3)  # covers the current step (t = 0)
    assert env.adjacency()[0, 4] == 0 and env.nominal_adjacency()[0, 4] > 0
    env.reset(seed=1)
    assert env.adjacency()[0, 4] > 0


def _teleport(env: envs.FlockingEnv | envs.FormationEnv, j: int, pos: Any, vel: Any) -> None:
    """Move robot j in the physics world and recompute the step's geometry (white box)."""
    body = env._world.bodies[j]  # type: ignore[union-attr]
    body.position, body.velocity = tuple(pos), tuple(vel)
    env._update(env._world.read())  # type: ignore[union-attr]


@pytest.mark.parametrize("make", [_complete_flock, _complete_formation], ids=["flock", "form"])
@pytest.mark.parametrize("outage", [True, False])
def test_policy_and_observation_of_i_ignore_j_during_outage(make: Any, outage: bool) -> None:
    env = make()
    options = {"outages": [(0, 2, 3, 50)]} if outage else {}
    env.reset(seed=2, options=options)
    policy = envs.FlockingPolicy() if isinstance(env, envs.FlockingEnv) else envs.FormationPolicy()
    for _ in range(5):
        env.step(policy(env))
    before, obs_before = policy(env), env._observations(env.geometry)
    i_pos = env.joint_state()[0, :2]
    _teleport(env, 2, i_pos + np.array([0.35, 0.1]), [0.7, -0.4])  # j moves next to i, and fast
    after, obs_after = policy(env), env._observations(env.geometry)
    assert not np.array_equal(before["robot_2"], after["robot_2"])
    assert np.array_equal(before["robot_0"], after["robot_0"]) == outage
    assert np.array_equal(obs_before["robot_0"], obs_after["robot_0"]) == outage


@pytest.mark.parametrize("make", [_complete_flock, _complete_formation], ids=["flock", "form"])
def test_zero_drop_probability_is_the_fault_free_run_bit_for_bit(make: Any) -> None:
    kw = {"max_cycles": 50, "process_noise_std": 0.3}
    plain = seeded_rollout(make(**kw), seed=5, n_steps=120)
    zero = seeded_rollout(make(link_drop_prob=0.0, **kw), seed=5, n_steps=120)
    assert rollouts_equal(plain, zero)
    env = make(**kw)
    env.reset(seed=5, options={"link_drop_prob": 0.0, "outages": []})
    env.reset(seed=5, options={"link_drop_prob": 0.0, "outages": []})
    ref = make(**kw)
    ref.reset(seed=5)
    for _ in range(30):
        env.step({a: np.full(2, 0.5) for a in env.agents})
        ref.step({a: np.full(2, 0.5) for a in ref.agents})
        np.testing.assert_array_equal(env.joint_state(), ref.joint_state())
        np.testing.assert_array_equal(env.adjacency(), ref.adjacency())


@pytest.mark.parametrize("prob", [0.1, 0.5])
def test_drop_probability_drops_a_binomial_fraction_of_links(prob: float) -> None:
    env = envs.FormationEnv(n_robots=20, p=1.0, max_cycles=400)
    env.reset(seed=3, options={"link_drop_prob": prob})
    assert env.config.link_drop_prob == prob
    dropped = trials = 0
    policy = envs.FormationPolicy()
    for _ in range(150):
        nominal, adj = env.nominal_adjacency(), env.adjacency()
        up = np.triu(nominal > 0, k=1)
        trials += int(up.sum())
        dropped += int((adj[up] == 0).sum())
        np.testing.assert_array_equal(adj[adj > 0], nominal[adj > 0])  # survivors keep weight
        env.step(policy(env))
    sigma = np.sqrt(prob * (1 - prob) / trials)
    assert abs(dropped / trials - prob) < 5 * sigma  # binomial bound, ≈ 6e-7 false alarm
    flock = envs.FlockingEnv(n_robots=30, link_drop_prob=prob)
    flock.reset(seed=3)
    up = np.triu(flock.nominal_adjacency() > 0, k=1)
    frac = float((flock.adjacency()[up] == 0).mean())
    assert abs(frac - prob) < 5 * np.sqrt(prob * (1 - prob) / up.sum())


def test_faulty_runs_are_deterministic() -> None:
    def run(seed: int) -> list[np.ndarray]:
        env = envs.FlockingEnv(n_robots=12, spawn_size=2.0, link_drop_prob=0.3, max_cycles=40)
        env.reset(seed=seed, options={"outages": [(0, 1, 2, 30), (3, 7, 0, 10)]})
        policy, out = envs.FlockingPolicy(), []
        while env.agents:
            env.step(policy(env))
            out += [env.adjacency(), env.joint_state()]
        return out

    first, again, other = run(4), run(4), run(5)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not all(np.array_equal(a, b) for a, b in zip(first, other, strict=True))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda e: e.schedule_outage(0, 6, 0, 5), "outage j must be an int in [0, 6), got 6"),
        (lambda e: e.schedule_outage(-1, 2, 0, 5), "outage i must be an int in [0, 6), got -1"),
        (lambda e: e.schedule_outage(1, 1, 0, 5), "outage j must differ from i"),
        (
            lambda e: e.schedule_outage(0, 1, 5, 3),
            "outage end_step must be >= start_step = 5, got 3",
        ),
        (lambda e: e.schedule_outage(0, 1, -2, 3), "outage start_step must be an int >= 0, got -2"),
        (lambda e: e.reset(options={"link_drop_prob": 1.5}), "link_drop_prob option must be in"),
        (lambda e: e.reset(options={"outages": [(0, 1, 2)]}), "outage must be (i, j, start_step"),
        (lambda e: e.reset(options={"outages": 3}), "outages must be a sequence of (i, j"),
        (lambda e: e.reset(options={"outages": [(0, 9, 0, 1)]}), "outage j must be an int in"),
    ],
)
def test_fault_arguments_are_validated(call: Any, message: str) -> None:
    env = _complete_flock()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=re.escape(message)):
        call(env)


@pytest.mark.parametrize("value", [-0.1, 1.5, float("nan")])
def test_drop_probability_config_is_validated(value: float) -> None:
    with pytest.raises(
        ValueError, match=re.escape(f"link_drop_prob must be in [0, 1], got {value}")
    ):
        envs.FormationEnv(n_robots=4, link_drop_prob=value)
