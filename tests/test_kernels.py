"""envs.kernels*: the fused flocking step and its shortcuts give the reference kernels' bits."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import envs
from envs import kernels, kernels_actions, kernels_observations, kernels_sweep
from envs.base import SwarmEnv

EPS, R, H, D = 0.1, 1.2, 0.2, 0.7
INV_R_SIGMA = EPS / (math.sqrt(1.0 + EPS * R * R) - 1.0)
PARAMS = np.array((R * R, EPS, INV_R_SIGMA, H, D))


def _bounds(k: int) -> tuple[np.ndarray, np.ndarray]:
    high = np.full(4 + 5 * k, 3.0, dtype=np.float32)
    return -high, high


def _reference(state: np.ndarray, k: int) -> tuple[np.ndarray, ...]:
    """Graph, observations and rewards from the separate (edge-list) kernels."""
    x, y = state[:, 0].copy(), state[:, 1].copy()
    idx, geo = kernels.flocking_graph(x, y, R * R, EPS, INV_R_SIGMA, H)
    low, high = _bounds(k)
    vel = state[:, 2:].copy()
    obs = kernels_observations.observations(state, idx[0], idx[1], geo[3], geo[5], k, low, high)
    rew = kernels_observations.flocking_rewards(vel, idx[0], idx[1], geo[3], geo[5], D)
    return idx, geo, obs, rew


def _states() -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    out = []
    for n, side in [(2, 1.0), (3, 5.0), (9, 2.0), (40, 6.0), (60, 1.5), (120, 2.5)]:
        state = np.concatenate(
            [rng.uniform(-side / 2, side / 2, (n, 2)), rng.normal(size=(n, 2))], 1
        )
        out.append(state)
        tied = state.copy()
        tied[:, :2] = np.round(tied[:, :2], 1)  # equal distances and coincident x
        out.append(tied)
        line = state.copy()
        line[:, 0] = line[0, 0]  # every robot at the same x
        out.append(line)
    return out


@pytest.mark.parametrize("k", [1, 6, 50])
def test_flocking_step_matches_the_separate_kernels(k: int) -> None:
    rng = np.random.default_rng(k)
    for state in _states():
        n = state.shape[0]
        idx, geo, obs, rew = _reference(state, k)
        low, high = _bounds(k)
        for seeds in (np.full((n, k), -1), rng.integers(-3, n + 3, size=(n, k + 2))):
            own = np.zeros_like(state)
            got = kernels_observations.flocking_step(
                state, own, PARAMS, k, low, high, seeds.astype(np.intp)
            )
            assert got[0].tobytes() == idx.tobytes() and got[1].tobytes() == geo.tobytes()
            assert got[4].tobytes() == obs.tobytes() and got[5].tobytes() == rew.tobytes()
            assert np.array_equal(own, state)
            assert np.array_equal(got[2], state[:, :2]) and np.array_equal(got[3], state[:, 2:])
        x, y = state[:, 0].copy(), state[:, 1].copy()  # the sweep alone, on any graph density
        seeds = rng.integers(-3, n + 3, size=(n, 3)).astype(np.intp)
        sweep = kernels_sweep.sweep_observations(
            x, y, state, k, R * R, EPS, INV_R_SIGMA, H, low, high, seeds
        )
        assert sweep.tobytes() == obs.tobytes()


def test_sweep_skips_a_pair_inside_r_whose_weight_rounds_to_zero() -> None:
    x = R
    while not (x * x < R * R and kernels._weight(x * x, EPS, INV_R_SIGMA, H)[1] == 0.0):
        x = float(np.nextafter(x, 0.0))  # the largest offset inside r: weight 0, not an edge
    pos = np.array([[0.0, 0.0], [x, 0.0], [0.0, 1.19], [-1.1, 0.0], [0.0, -1.18], [-1.15, 0.1]])
    state = np.concatenate([pos, np.arange(12.0).reshape(6, 2) / 10], 1)
    for k in (1, 2, 6):
        _, geo, obs, _ = _reference(state, k)
        assert (geo[5] > 0).all()
        low, high = _bounds(k)
        for seeds in (np.full((6, k), -1), np.tile(np.arange(6), (6, 1))):
            got = kernels_sweep.sweep_observations(
                pos[:, 0].copy(), pos[:, 1].copy(), state, k, R * R, EPS, INV_R_SIGMA, H, low, high,
                seeds.astype(np.intp),
            )  # fmt: skip
            assert got.tobytes() == obs.tobytes()
        assert not obs[1, 4:].any()  # robot 1's only pair is not an edge


def _sequential_accel(
    pos: Any, vel: Any, i: Any, j: Any, dx: Any, dy: Any, w: Any, sdist: Any, p: Any
) -> np.ndarray:
    """flocking_accel with one += / -= per edge in plain Python floats (the reference order)."""
    eps, d_sigma, a, _, c1, c2, tx, ty = (float(v) for v in p)
    acc = [
        [-c1 * (pos[r, 0] - tx) - c2 * vel[r, 0], -c1 * (pos[r, 1] - ty) - c2 * vel[r, 1]]
        for r in range(len(pos))
    ]
    for e in range(len(i)):
        z = sdist[e] - d_sigma
        coef = w[e] * (a * z / math.sqrt(1.0 + z * z)) / (1.0 + eps * sdist[e])
        fx = coef * dx[e] + w[e] * (vel[j[e], 0] - vel[i[e], 0])
        fy = coef * dy[e] + w[e] * (vel[j[e], 1] - vel[i[e], 1])
        acc[i[e]][0] += fx
        acc[i[e]][1] += fy
        acc[j[e]][0] -= fx
        acc[j[e]][1] -= fy
    return np.array(acc)


def test_register_sums_keep_the_per_edge_order_for_any_edge_order() -> None:
    state = _states()[9]  # 40 robots
    n = state.shape[0]
    idx, geo = kernels.flocking_graph(
        state[:, 0].copy(), state[:, 1].copy(), R * R, EPS, INV_R_SIGMA, H
    )
    pos, vel = state[:, :2].copy(), state[:, 2:].copy()
    params = np.array((EPS, 0.5, 5.0, 5.0, 0.4, 0.8, 0.1, -0.2))
    for perm in (np.arange(idx.shape[1]), np.random.default_rng(0).permutation(idx.shape[1])):
        i, j, dx, dy, dist, sdist, w = (
            a[perm].copy() for a in (idx[0], idx[1], geo[0], geo[1], geo[3], geo[4], geo[5])
        )
        want = _sequential_accel(pos, vel, i, j, dx, dy, w, sdist, params)
        got = kernels_actions.flocking_accel(pos, vel, i, j, dx, dy, w, sdist, params)
        assert got.tobytes() == want.tobytes()
        fused = kernels_actions.flocking_actions(pos, vel, i, j, dx, dy, w, sdist, params, 0.3)
        assert fused.tobytes() == kernels_actions.clip_to_f32(want, 0.3).tobytes()
        want_rew = kernels_observations.flocking_rewards(vel, i, j, dist, w, D)
        assert (
            kernels_observations._edge_rewards(vel, i, j, dist, w, D).tobytes()
            == want_rew.tobytes()
        )
    assert n == 40


def test_action_conversions() -> None:
    arr = np.array([[0.5, -3.0], [2.5, 0.25], [-0.1, 1e9]], dtype=np.float32)
    want = np.clip(arr.astype(np.float64), -2.0, 2.0)
    out = np.full((3, 2), np.nan)
    assert kernels_actions.widen_finite_clip(arr, 2.0, out) and out.tobytes() == want.tobytes()
    assert (
        kernels_actions.forces_from_f32(arr, 2.0, 0.3, out)
        and out.tobytes() == (0.3 * want).tobytes()
    )
    arr[1, 0] = np.nan
    before = out.copy()
    assert not kernels_actions.forces_from_f32(arr, 2.0, 0.3, out) and np.array_equal(out, before)


class _Unfused(envs.FlockingEnv):
    """FlockingEnv on the generic path: _update + _observations_rewards, separate kernels."""

    def _advance(self, state: np.ndarray) -> Any:
        return SwarmEnv._advance(self, state)


@pytest.mark.parametrize(("n", "spawn"), [(12, 5.0), (60, 2.5)], ids=["sparse", "dense"])
def test_fused_env_step_matches_the_generic_path(n: int, spawn: float) -> None:
    kw: dict[str, Any] = {"n_robots": n, "max_cycles": 40, "spawn_size": spawn}
    fast, slow = envs.FlockingEnv(**kw), _Unfused(**kw)
    policy = envs.FlockingPolicy()
    for env in (fast, slow):
        env.reset(seed=3)
    for _ in range(40):
        a_fast, a_slow = policy(fast), policy(slow)
        assert all(a_fast[k].tobytes() == a_slow[k].tobytes() for k in a_fast)
        copies = {agent: row.copy() for agent, row in a_slow.items()}  # the generic parse
        out_fast, out_slow = fast.step(a_fast), slow.step(copies)
        for d_fast, d_slow in zip(out_fast, out_slow, strict=True):
            assert list(d_fast) == list(d_slow)
            for key in d_fast:
                v_fast, v_slow = d_fast[key], d_slow[key]
                if isinstance(v_fast, dict):  # infos
                    assert v_fast == v_slow == {}
                else:
                    assert np.asarray(v_fast).tobytes() == np.asarray(v_slow).tobytes()
        assert np.array_equal(fast.adjacency(), slow.adjacency())
        assert fast.joint_state().tobytes() == slow.joint_state().tobytes()
    if n == 60:
        assert fast.geometry.edges.i.size >= 12 * n  # the sweep ran


def test_fresh_dicts_each_step() -> None:
    env = envs.FlockingEnv(n_robots=6, max_cycles=3)
    env.reset(seed=0)
    policy = envs.FlockingPolicy()
    first = env.step(policy(env))
    for d in first[1:]:
        d["robot_0"] = "edited"
    first[0]["robot_1"][:] = 99.0  # the caller owns its observation rows
    second = env.step(policy(env))
    assert second[1]["robot_0"] != "edited" and second[2]["robot_0"] is False
    assert second[3]["robot_0"] is False and second[4]["robot_0"] == {}
    assert not np.shares_memory(first[0]["robot_1"], second[0]["robot_1"])
    last = env.step(policy(env))
    assert all(last[3].values()) and not any(last[2].values())
    assert second[3]["robot_0"] is False  # earlier dicts are not shared with later ones
