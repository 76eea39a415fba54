"""Compiled (numba) observation kernels: masked K-nearest observations, rewards, fused step.

The (n, 4 + 5 k) K-nearest observations from an edge list (:func:`observations`; on a dense
flocking graph :func:`envs.kernels_sweep.sweep_observations` finds the same slots by a sweep
along x), the flocking rewards (:func:`flocking_rewards`, :func:`_edge_rewards`), both in one
pass (:func:`flocking_observations`), and the fault-free flocking step that builds the graph of
:func:`envs.kernels.flocking_graph` and returns it with its observations and rewards in one
compiled call (:func:`flocking_step`). Plain IEEE double, compiled once and cached on disk, as
:mod:`envs.kernels`.
"""

from __future__ import annotations

import numpy as np

from envs.kernels import F32, F64, IdxArray, _inline, _jit, flocking_graph
from envs.kernels_sweep import sweep_observations

__all__ = [
    "flocking_observations",
    "flocking_rewards",
    "flocking_step",
    "observations",
]


@_jit
def flocking_rewards(vel: F64, i: IdxArray, j: IdxArray, dist: F64, w: F64, d: float) -> F64:
    """Minus the weighted mean of ``(‖q_ij‖ − d)² + ‖p_ij‖²`` per robot (−1 without edges)."""
    n = vel.shape[0]
    cost, deg = np.zeros(n), np.zeros(n)
    for e in range(i.shape[0]):
        p, q = i[e], j[e]
        gap = dist[e] - d
        dvx = vel[q, 0] - vel[p, 0]
        dvy = vel[q, 1] - vel[p, 1]
        c = w[e] * (gap * gap + dvx * dvx + dvy * dvy)
        cost[p] += c
        cost[q] += c
        deg[p] += w[e]
        deg[q] += w[e]
    return _mean_rewards(cost, deg)


@_inline
def _mean_rewards(cost: F64, deg: F64) -> F64:
    """Per robot ``−max(cost / deg, 0)`` (−1 without edges): the reward of summed costs."""
    out = np.empty(cost.shape[0])
    for r in range(cost.shape[0]):
        out[r] = -max(cost[r] / max(deg[r], 1e-12), 0.0) if deg[r] > 0 else -1.0
    return out


@_jit
def observations(
    own: F64,
    i: IdxArray,
    j: IdxArray,
    dist: F64,
    w: F64,
    k: int,
    low: F32,
    high: F32,
) -> F32:
    """(n, 4 + 5 k) float32 observations (see :func:`envs.observations.observations`), clipped.

    Slots hold the k nearest graph neighbours, nearest first, ties to the lower index.
    """
    none = np.zeros((0, 0), dtype=np.intp)
    return _observations(own, own, i, j, dist, w, k, low, high, 0.0, False, none)[0]


@_jit
def flocking_observations(
    own: F64,
    vel: F64,
    i: IdxArray,
    j: IdxArray,
    dist: F64,
    w: F64,
    k: int,
    low: F32,
    high: F32,
    d: float,
) -> tuple[F32, F64]:
    """:func:`observations` and :func:`flocking_rewards` in one pass over the edges."""
    none = np.zeros((0, 0), dtype=np.intp)
    return _observations(own, vel, i, j, dist, w, k, low, high, d, True, none)


@_jit
def _observations(
    own: F64,
    vel: F64,
    i: IdxArray,
    j: IdxArray,
    dist: F64,
    w: F64,
    k: int,
    low: F32,
    high: F32,
    d_reward: float,
    rewards: bool,
    seeds: IdxArray,
) -> tuple[F32, F64]:
    """The K-nearest slots of every robot from an edge list, its observation rows, and (with
    ``rewards``) the flocking rewards; ``seeds`` (n, s) gets the slot neighbours (-1: empty)."""
    n = own.shape[0]
    kc = min(k, n - 1)
    bd = np.full((n, kc), np.inf)  # per robot: slot distances, sorted (inf = empty) ...
    bn = np.zeros((n, kc), dtype=np.intp)  # ... neighbour indices ...
    be = np.zeros((n, kc), dtype=np.intp)  # ... and edges
    cost, deg = _offer_edges(vel, i, j, dist, w, d_reward, rewards, bd, bn, be)
    for r in range(seeds.shape[0]):  # the slot neighbours, as the sweep kernel leaves them
        for t in range(seeds.shape[1]):
            seeds[r, t] = bn[r, t] if t < kc and bd[r, t] != np.inf else -1
    return _slot_rows(own, w, k, low, high, bd, bn, be), _mean_rewards(cost, deg)


@_inline
def _offer_edges(
    vel: F64, i: IdxArray, j: IdxArray, dist: F64, w: F64, d_reward: float, rewards: bool,
    bd: F64, bn: IdxArray, be: IdxArray,
) -> tuple[F64, F64]:  # fmt: skip
    """Offer each edge to both endpoints' sorted slots, ordered by (distance, index); with
    ``rewards`` also sum each robot's ``Σ_j a_ij ((‖q_ij‖ − d)² + ‖p_j − p_i‖²)`` and
    ``Σ_j a_ij`` (returned; empty arrays otherwise)."""
    n, m, kc = bd.shape[0], i.shape[0], bd.shape[1]
    cost, deg = np.zeros(n if rewards else 0), np.zeros(n if rewards else 0)
    for u in range(2 * m):  # each edge offered to both endpoints; order by (distance, index)
        e = u if u < m else u - m
        r, q = (i[e], j[e]) if u < m else (j[e], i[e])
        d = dist[e]
        if rewards and u < m:  # Σ_j a_ij ((‖q_ij‖ − d)² + ‖p_j − p_i‖²) and Σ_j a_ij
            gap = d - d_reward
            dvx = vel[q, 0] - vel[r, 0]
            dvy = vel[q, 1] - vel[r, 1]
            c = w[e] * (gap * gap + dvx * dvx + dvy * dvy)
            cost[r] += c
            cost[q] += c
            deg[r] += w[e]
            deg[q] += w[e]
        last = bd[r, kc - 1]
        if d > last or (d == last and q > bn[r, kc - 1]):
            continue
        s = kc - 1
        while s > 0:
            prev = bd[r, s - 1]
            if prev < d or (prev == d and bn[r, s - 1] < q):
                break
            bd[r, s] = prev
            bn[r, s] = bn[r, s - 1]
            be[r, s] = be[r, s - 1]
            s -= 1
        bd[r, s] = d
        bn[r, s] = q
        be[r, s] = e
    return cost, deg


@_inline
def _slot_rows(
    own: F64, w: F64, k: int, low: F32, high: F32, bd: F64, bn: IdxArray, be: IdxArray
) -> F32:
    """(n, 4 + 5 k) float32 rows: own state, then the slots' relative states and edge
    weights, clipped to ``[low, high]``."""
    n, kc = own.shape[0], bd.shape[1]
    width = 4 + 5 * k
    obs = np.zeros((n, width), dtype=np.float32)
    for r in range(n):
        for c in range(4):
            obs[r, c] = own[r, c]
        for t in range(kc):
            if bd[r, t] == np.inf:
                break
            q = bn[r, t]
            base = 4 + 5 * t
            for c in range(4):
                obs[r, base + c] = own[q, c] - own[r, c]
            obs[r, base + 4] = w[be[r, t]]
        for c in range(width):
            v = obs[r, c]
            if v < low[c]:
                v = low[c]
            if v > high[c]:
                v = high[c]
            obs[r, c] = v
    return obs


@_jit
def _edge_rewards(vel: F64, i: IdxArray, j: IdxArray, dist: F64, w: F64, d: float) -> F64:
    """:func:`flocking_rewards`, summing each robot's run of consecutive ``i`` in registers.

    The same additions in the same order as one += per edge (same bits for any edge order).
    """
    n = vel.shape[0]
    cost, deg = np.zeros(n), np.zeros(n)
    cur, cc, dc = -1, 0.0, 0.0
    for e in range(i.shape[0]):
        p, q = i[e], j[e]
        if p != cur:
            if cur >= 0:
                cost[cur], deg[cur] = cc, dc
            cur, cc, dc = p, cost[p], deg[p]
        gap = dist[e] - d
        dvx = vel[q, 0] - vel[p, 0]
        dvy = vel[q, 1] - vel[p, 1]
        c = w[e] * (gap * gap + dvx * dvx + dvy * dvy)
        cc += c
        dc += w[e]
        if q == cur:  # a self-pair (never in a canonical list)
            cc += c
            dc += w[e]
        else:
            cost[q] += c
            deg[q] += w[e]
    if cur >= 0:
        cost[cur], deg[cur] = cc, dc
    return _mean_rewards(cost, deg)


@_jit
def flocking_step(
    state: F64, own: F64, params: F64, k: int, low: F32, high: F32, seeds: IdxArray
) -> tuple[IdxArray, F64, F64, F64, F32, F64]:
    """One fault-free flocking env step after the physics, in one compiled call.

    ``params`` = (r², ε, 1 / ‖r‖_σ, h, d): the graph of :func:`flocking_graph`, the
    observations of :func:`observations` (on a dense graph by
    :func:`envs.kernels_sweep.sweep_observations`) and the rewards of :func:`flocking_rewards`,
    bit for bit, from the (n, 4) ``state`` (x, y, vx, vy), which is first copied into the
    (n, 4) ``own`` (the env's state array, read by the slots). The K-nearest search offers
    every edge to both ends on a sparse graph (mean degree < 24) and runs the x sweep on a
    dense one (both give the same slots).
    ``seeds``: the (n, s) scratch of :func:`envs.kernels_sweep.sweep_observations` (updated
    in place).

    Returns:
        (3, E) ``i, j, key``; (6, E) ``dx, dy, d2, dist, sdist, w``; (n, 2) positions and
        (n, 2) velocities (fresh copies); (n, 4 + 5 k) float32 observations; (n,) rewards.
    """
    r2, eps, inv_r_sigma, h, d = params[0], params[1], params[2], params[3], params[4]
    n = state.shape[0]
    pos = np.empty((n, 2))
    vel = np.empty((n, 2))
    for r in range(n):
        for c in range(4):
            own[r, c] = state[r, c]
        pos[r, 0], pos[r, 1] = state[r, 0], state[r, 1]
        vel[r, 0], vel[r, 1] = state[r, 2], state[r, 3]
    state = own
    x, y = pos[:, 0].copy(), pos[:, 1].copy()
    idx, geo = flocking_graph(x, y, r2, eps, inv_r_sigma, h)
    i, j, dist, w = idx[0], idx[1], geo[3], geo[5]
    if i.shape[0] < 12 * n:  # sparse graph: offering each edge is cheaper than the sweep
        obs, rew = _observations(state, vel, i, j, dist, w, k, low, high, d, True, seeds)
    else:
        rew = _edge_rewards(vel, i, j, dist, w, d)
        obs = sweep_observations(x, y, state, k, r2, eps, inv_r_sigma, h, low, high, seeds)
    return idx, geo, pos, vel, obs, rew
