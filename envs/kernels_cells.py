"""Compiled (numba) fault-free flocking step on the cell list, without materialising the graph.

:func:`flocking_cell_step` returns what the large-team step needs — observations, rewards and the
scripted policy's actions — bit for bit those of the edge-list kernels on the graph of
:func:`envs.kernels.flocking_graph`, but it never writes that graph's (E,) arrays (at n = 10⁴ a
contracted flock has 10⁶ edges: writing and paging in nine such arrays cost more than the rest).
The graph itself is built on request (:func:`envs.kernels_grid.flocking_grid_graph`).

Why the bits agree: robots are visited in increasing index, each pairs with its neighbours
``b > a`` in increasing ``b`` (from its cell's 3 × 3 block, merged once per cell into one sorted
candidate list), and every per-robot sum is updated at both ends of the pair. So each robot's
sums see its edges in canonical order (``i < j``, sorted by ``(i, j)``), as in
:func:`envs.kernels_actions.flocking_accel` and :func:`envs.kernels_observations._edge_rewards`,
with the same offsets, σ-norms, weights and law. The K-nearest slots are a strict total order on
``(distance, index)``, so the order of the offers does not change them.

The slot offers are pruned by a bound from the last step's K nearest (``seeds``): if those robots
are still distinct graph neighbours, no slot lies farther than the farthest of them, so an offer
beyond it is refused at once (ties on it are still offered). A stale or wrong hint only loosens
the bound (inf): the slots, hence the observations, never depend on it (``tests/test_cell_step``).
At n = 10⁴ this removes most insertions: 0.85x the kernel time on 75 saved states of an episode.
"""

from __future__ import annotations

import math

import numpy as np

from envs.kernels import F32, F64, IdxArray, _bump, _jit
from envs.kernels_actions import clip_to_f32, law_coef
from envs.kernels_grid import _blocks
from envs.kernels_observations import _mean_rewards, _slot_rows

__all__ = ["flocking_cell_step"]


@_jit
def _unpack(state: F64, own: F64, law: F64) -> tuple[F64, F64, F64]:
    """Copy ``state`` into ``own``; (n, 2) positions and velocities, and the (n, 8) rows
    every edge updates, one cache line per robot: the acceleration sum ``ax, ay`` (started at
    the law's navigation term ``−c1 (q − target) − c2 p``), the reward's cost and weight sums
    (0), the velocity ``vx, vy``, the distance of the last K-nearest slot (inf) and padding."""
    c1, c2, tx, ty = law[4], law[5], law[6], law[7]
    n = state.shape[0]
    pos, vel, hot = np.empty((n, 2)), np.empty((n, 2)), np.zeros((n, 8))
    for r in range(n):
        for c in range(4):
            own[r, c] = state[r, c]
        pos[r, 0], pos[r, 1] = state[r, 0], state[r, 1]
        vel[r, 0], vel[r, 1] = state[r, 2], state[r, 3]
        hot[r, 0] = -c1 * (pos[r, 0] - tx) - c2 * vel[r, 0]
        hot[r, 1] = -c1 * (pos[r, 1] - ty) - c2 * vel[r, 1]
        hot[r, 4], hot[r, 5], hot[r, 6] = vel[r, 0], vel[r, 1], np.inf
    return pos, vel, hot


@_jit
def _offer(bd: F64, bn: IdxArray, bw: F64, dist: float, q: int, w: float) -> float:
    """Insert neighbour ``q`` (distance ``dist``, weight ``w``) into one robot's K-nearest
    slots ``bd, bn, bw`` (each (kc,), sorted by (distance, index); it beats the last slot);
    return the new last slot's distance."""
    s = bd.shape[0] - 1
    while s > 0 and (bd[s - 1] > dist or (bd[s - 1] == dist and bn[s - 1] > q)):
        bd[s], bn[s], bw[s] = bd[s - 1], bn[s - 1], bw[s - 1]
        s -= 1
    bd[s], bn[s], bw[s] = dist, q, w
    return bd[bd.shape[0] - 1]


@_jit
def _candidates(a: int, x: F64, y: F64, blocks: tuple[IdxArray, F64, F64, IdxArray, IdxArray],
                params: F64, law: F64, lb: IdxArray, loc: F64) -> int:  # fmt: skip
    """Robot ``a``'s neighbours ``b > a`` with ``d2 < r2``, increasing, into ``lb`` and the
    rows ``dx, dy, d2, sdist, w, dist, coef`` of ``loc`` (7, n); their count (w may be 0)."""
    blk, bx, by, first, end = blocks
    r2, eps, inv_r_sigma, h = params[0], params[1], params[2], params[3]
    xa, ya, m = x[a], y[a], 0
    for t in range(first[a], end[a]):  # branch-free: the tests are unpredictable
        dx = bx[t] - xa
        dy = by[t] - ya
        d2 = dx * dx
        d2 += dy * dy
        lb[m], loc[0, m], loc[1, m], loc[2, m] = blk[t], dx, dy, d2
        m += d2 < r2
    e_, d_sigma, a_, b_ = law[0], law[1], law[2], law[3]
    shift = abs(a_ - b_) / math.sqrt(4.0 * a_ * b_) if a_ * b_ > 0 else 0.0
    for u in range(m):  # branch-free, so it compiles to SIMD square roots and divisions
        s, w = _bump(loc[2, u], eps, inv_r_sigma, h)
        loc[3, u], loc[4, u], loc[5, u] = s, w, math.sqrt(loc[2, u])
        loc[6, u] = law_coef(s, w, e_, d_sigma, a_, b_, shift)
    return m


@_jit
def _slot_bounds(x: F64, y: F64, seeds: IdxArray, params: F64, kc: int) -> F64:
    """Per robot, an upper bound (m) on the distance of its K-th nearest graph neighbour: the
    largest distance to its ``kc`` seeds if they are distinct graph neighbours now (the very
    distance and weight tests of the step), else inf. No K-nearest slot lies beyond it."""
    r2, eps, inv_r_sigma, h = params[0], params[1], params[2], params[3]
    n = x.shape[0]
    out = np.full(n, np.inf)
    for a in range(n):
        far = 0.0
        for t in range(kc):
            q = seeds[a, t]
            if q < 0 or q >= n or q == a:
                far = np.inf
                break
            for u in range(t):
                if seeds[a, u] == q:
                    far = np.inf
            dx = x[q] - x[a]
            dy = y[q] - y[a]
            d2 = dx * dx
            d2 += dy * dy
            if not d2 < r2 or _bump(d2, eps, inv_r_sigma, h)[1] == 0.0:
                far = np.inf
            far = max(far, math.sqrt(d2))
        out[a] = far
    return out


@_jit
def _keep_seeds(bd: F64, bn: IdxArray, seeds: IdxArray) -> None:
    """Write the (n, kc) K-nearest slots' robots into the (n, ≥ kc) ``seeds``, -1 where a
    slot (or column) is empty: the next step's :func:`_slot_bounds`."""
    kc = bd.shape[1]
    for r in range(bd.shape[0]):
        for t in range(seeds.shape[1]):
            seeds[r, t] = bn[r, t] if t < kc and bd[r, t] < np.inf else -1


@_jit
def flocking_cell_step(state: F64, own: F64, params: F64, law: F64, bound: float, k: int,
                       low: F32, high: F32,
                       seeds: IdxArray) -> tuple[F64, F64, F32, F64, F32]:  # fmt: skip
    """One fault-free flocking env step after the physics, from the cell list: (n, 2)
    positions and velocities (fresh copies), (n, 4 + 5 k) float32 observations clipped to
    ``[low, high]``, (n,) rewards and (n, 2) float32 scripted actions clipped to ±``bound``
    (m/s²), bit for bit those of :func:`envs.kernels_observations.flocking_step` and
    :func:`envs.kernels_actions.flocking_step_actions`. The (n, 4) ``state`` is copied into
    ``own`` (the env's state, read by the slots); ``params`` = (r², ε, 1 / ‖r‖_σ, h, d, cell
    side ≥ r); ``law``: the (8,) gains of :func:`envs.controllers.flocking_params`.
    ``seeds`` (n, ≥ k) holds the last step's K nearest (-1: none) and gets this step's: a hint
    that prunes the slot offers (:func:`_slot_bounds`), never a change of the result."""
    d_rew, cell = params[4], params[5]
    n = state.shape[0]
    pos, vel, hot = _unpack(state, own, law)
    x, y = pos[:, 0].copy(), pos[:, 1].copy()
    blocks = _blocks(x, y, cell)
    kc = min(k, n - 1)
    bd, bn, bw = np.full((n, kc), np.inf), np.full((n, kc), n), np.zeros((n, kc))
    hot[:, 6] = _slot_bounds(x, y, seeds, params, kc)
    lb, loc = np.empty(n, dtype=np.intp), np.empty((7, n))
    for a in range(n):  # increasing a, then b > a increasing: every sum in canonical order
        m = _candidates(a, x, y, blocks, params, law, lb, loc)
        ax, ay, cc, dc = hot[a, 0], hot[a, 1], hot[a, 2], hot[a, 3]
        vax, vay, ta = hot[a, 4], hot[a, 5], hot[a, 6]
        for u in range(m):
            w = loc[4, u]
            if w == 0.0:  # a roll-off weight can round to 0 just inside r: not an edge
                continue
            b, dist, coef = lb[u], loc[5, u], loc[6, u]
            dvx = hot[b, 4] - vax
            dvy = hot[b, 5] - vay
            fx = coef * loc[0, u] + w * dvx
            fy = coef * loc[1, u] + w * dvy
            ax += fx
            ay += fy
            hot[b, 0] -= fx
            hot[b, 1] -= fy
            gap = dist - d_rew
            cr = w * (gap * gap + dvx * dvx + dvy * dvy)
            cc += cr
            dc += w
            hot[b, 2] += cr
            hot[b, 3] += w
            # Offer b to a's slots and a to b's, by (distance, index).
            if dist < ta or (dist == ta and b < bn[a, kc - 1]):
                ta = min(_offer(bd[a], bn[a], bw[a], dist, b, w), ta)
            if dist < hot[b, 6] or (dist == hot[b, 6] and a < bn[b, kc - 1]):
                hot[b, 6] = min(_offer(bd[b], bn[b], bw[b], dist, a, w), hot[b, 6])
        hot[a, 0], hot[a, 1], hot[a, 2], hot[a, 3], hot[a, 6] = ax, ay, cc, dc, ta
    _keep_seeds(bd, bn, seeds)
    slot = np.arange(n * kc).reshape(n, kc)  # each slot's weight sits in bw at its own index
    obs = _slot_rows(own, bw.ravel(), k, low, high, bd, bn, slot)
    rew = _mean_rewards(hot[:, 2].copy(), hot[:, 3].copy())
    return pos, vel, obs, rew, clip_to_f32(hot[:, :2].copy(), bound)
