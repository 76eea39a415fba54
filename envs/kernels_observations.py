"""Compiled (numba) observation kernels: masked K-nearest observations, rewards, fused step.

The (n, 4 + 5 k) K-nearest observations from an edge list (:func:`observations`) or by a sweep
along x (:func:`_sweep_observations`), the flocking rewards (:func:`flocking_rewards`,
:func:`_edge_rewards`), both in one pass (:func:`flocking_observations`), and the fault-free
flocking step that builds the graph of :func:`envs.kernels.flocking_graph` and returns it with
its observations and rewards in one compiled call (:func:`flocking_step`). Plain IEEE double,
compiled once and cached on disk, as :mod:`envs.kernels`.
"""

from __future__ import annotations

import math

import numpy as np

from envs.kernels import F32, F64, IdxArray, _jit, _weight, flocking_graph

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
    out = np.empty(n)
    for r in range(n):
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
    """(n, 4 + 5 k) float32 observations (see :func:`envs.io.observations`), clipped.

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
    n, m = own.shape[0], i.shape[0]
    cost, deg = np.zeros(n if rewards else 0), np.zeros(n if rewards else 0)
    kc = min(k, n - 1)
    bd = np.full((n, kc), np.inf)  # per robot: slot distances, sorted (inf = empty) ...
    bn = np.zeros((n, kc), dtype=np.intp)  # ... neighbour indices ...
    be = np.zeros((n, kc), dtype=np.intp)  # ... and edges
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
    for r in range(seeds.shape[0]):  # the slot neighbours, as _sweep_observations leaves them
        for t in range(seeds.shape[1]):
            seeds[r, t] = bn[r, t] if t < kc and bd[r, t] != np.inf else -1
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
    rew = np.empty(n if rewards else 0)
    for r in range(rew.shape[0]):
        rew[r] = -max(cost[r] / max(deg[r], 1e-12), 0.0) if deg[r] > 0 else -1.0
    return obs, rew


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
    out = np.empty(n)
    for r in range(n):
        out[r] = -max(cost[r] / max(deg[r], 1e-12), 0.0) if deg[r] > 0 else -1.0
    return out


@_jit
def _sweep_observations(
    x: F64,
    y: F64,
    own: F64,
    k: int,
    r2: float,
    eps: float,
    inv_r_sigma: float,
    h: float,
    low: F32,
    high: F32,
    seeds: IdxArray,
) -> F32:
    """:func:`observations` of the fault-free flocking graph, found by a sweep along x.

    The graph is every pair with ``d2 < r2`` and bump weight ``w > 0`` (as
    :func:`flocking_graph`). Each robot walks the x-sorted robots away from itself, to the
    right and then to the left, and stops each walk once ``|x_c − x_r|`` exceeds its k-th slot
    distance: every robot further along has ``dist >= |dx| >`` that distance (and a robot with
    ``|dy|`` beyond it is skipped); or once ``dx² >= r2``: ``d2 >= dx²`` (rounding is monotone),
    so no robot further along is an edge. The slots hold the same k nearest, ordered by
    ``(distance, index)``, as the edge-list kernel (the selection is a strict total order, so
    the visiting order does not matter), with the same distance and weight bits: ``d2`` is
    ``dx² + dy²`` of the same coordinate differences (their sign does not change a square).

    ``seeds`` (n, s) holds candidate neighbours per robot (any ints; -1 = none), offered first
    so the walks stop early; the kernel overwrites it with this step's slot neighbours (-1 for
    empty slots): pass it back next step. The result does not depend on it.

    Returns:
        (n, 4 + 5 k) float32 observations, clipped to ``[low, high]``.
    """
    n, n_seeds = x.shape[0], seeds.shape[1]
    kc = min(k, n - 1)
    width = 4 + 5 * k
    order = np.argsort(x)
    xs = x[order]
    ys = y[order]
    tiny = 1e-150  # below this dx² may underflow, and dist >= |dx| may fail
    bd = np.empty(kc)  # this robot's slots: distances (inf = empty), sorted ...
    bn = np.empty(kc, dtype=np.intp)  # ... neighbour indices ...
    bq = np.empty(kc)  # ... squared distances ...
    bw = np.empty(kc)  # ... and edge weights
    seen = np.full(n, -1, dtype=np.intp)  # seen[c] == r: c already offered to r
    obs = np.zeros((n, width), dtype=np.float32)
    # One loop body for every candidate (no helper taking the slot arrays: an array argument
    # costs a reference-count round trip per call).
    for p in range(n):
        r = order[p]
        xr, yr = x[r], y[r]
        for exact in (False, True):
            # exact = False: seeds, then the pruned walks, every pair with d2 < r2 taken as an
            # edge. If a chosen pair then has weight 0 (a roll-off weight rounded to 0 just
            # inside r: not an edge), exact = True selects again over all robots, edges only.
            for t in range(kc):
                bd[t] = np.inf
                bn[t] = 0
                bq[t] = 0.0
            last = np.inf
            for phase in range(3):  # the seeds, the robots right of r in x, those left of it
                step = 1 if phase == 1 else -1
                at = 0 if phase == 0 else p + step
                while True:
                    if phase == 0:
                        if exact or at >= n_seeds:
                            break
                        c = seeds[r, at]
                        at += 1
                        if c < 0 or c >= n or c == r or seen[c] == r:
                            continue
                        seen[c] = r
                        dx = x[c] - xr
                        dy = y[c] - yr
                    else:
                        if at < 0 or at >= n:
                            break
                        dx = xs[at] - xr
                        gap = dx * step
                        if gap * gap >= r2 or (gap > last and gap > tiny and not exact):
                            break  # the rest of this side is at least as far in x
                        dy = ys[at] - yr
                        c = order[at]
                        at += step
                        if not exact and ((abs(dy) > last and abs(dy) > tiny) or seen[c] == r):
                            continue
                    d2 = dx * dx
                    d2 += dy * dy
                    if not d2 < r2:
                        continue
                    d = math.sqrt(d2)
                    if d > last or (d == last and c > bn[kc - 1]):
                        continue
                    if exact and not _weight(d2, eps, inv_r_sigma, h)[1] > 0.0:
                        continue
                    s = kc - 1
                    while s > 0:
                        prev = bd[s - 1]
                        if prev < d or (prev == d and bn[s - 1] < c):
                            break
                        bd[s] = prev
                        bn[s] = bn[s - 1]
                        bq[s] = bq[s - 1]
                        s -= 1
                    bd[s] = d
                    bn[s] = c
                    bq[s] = d2
                    last = bd[kc - 1]
            edges_only = True  # the slots' weights, off the search's critical path
            for t in range(kc):
                bw[t] = _weight(bq[t], eps, inv_r_sigma, h)[1] if bd[t] != np.inf else 0.0
                edges_only &= bw[t] > 0.0 or bd[t] == np.inf
            if edges_only:
                break
        for t in range(seeds.shape[1]):
            seeds[r, t] = bn[t] if t < kc and bd[t] != np.inf else -1
        for t in range(4):
            obs[r, t] = own[r, t]
        for t in range(kc):
            if bd[t] == np.inf:
                break
            q = bn[t]
            base = 4 + 5 * t
            for u in range(4):
                obs[r, base + u] = own[q, u] - own[r, u]
            obs[r, base + 4] = bw[t]
        for t in range(width):
            v = obs[r, t]
            if v < low[t]:
                v = low[t]
            if v > high[t]:
                v = high[t]
            obs[r, t] = v
    return obs


@_jit
def flocking_step(
    state: F64, own: F64, params: F64, k: int, low: F32, high: F32, seeds: IdxArray
) -> tuple[IdxArray, F64, F64, F64, F32, F64]:
    """One fault-free flocking env step after the physics, in one compiled call.

    ``params`` = (r², ε, 1 / ‖r‖_σ, h, d): the graph of :func:`flocking_graph`, the
    observations of :func:`observations` (by :func:`_sweep_observations`) and the rewards of
    :func:`flocking_rewards`, bit for bit, from the (n, 4) ``state`` (x, y, vx, vy), which
    is first copied into the (n, 4) ``own`` (the env's state array, read by the slots). The
    K-nearest search offers every edge to both ends on a sparse graph (mean degree < 24) and
    runs the x sweep on a dense one (both give the same slots).
    ``seeds``: the (n, s) scratch of :func:`_sweep_observations` (updated in place).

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
        obs = _sweep_observations(x, y, state, k, r2, eps, inv_r_sigma, h, low, high, seeds)
    return idx, geo, pos, vel, obs, rew
