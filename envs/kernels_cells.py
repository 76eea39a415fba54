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
    """Copy ``state`` into ``own``; (n, 2) positions, velocities and the law's navigation
    term ``−c1 (q − target) − c2 p`` (the start of every robot's acceleration sum)."""
    c1, c2, tx, ty = law[4], law[5], law[6], law[7]
    n = state.shape[0]
    pos, vel, acc = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    for r in range(n):
        for c in range(4):
            own[r, c] = state[r, c]
        pos[r, 0], pos[r, 1] = state[r, 0], state[r, 1]
        vel[r, 0], vel[r, 1] = state[r, 2], state[r, 3]
        acc[r, 0] = -c1 * (pos[r, 0] - tx) - c2 * vel[r, 0]
        acc[r, 1] = -c1 * (pos[r, 1] - ty) - c2 * vel[r, 1]
    return pos, vel, acc


@_jit
def _candidates(a: int, x: F64, y: F64, blocks: tuple[IdxArray, F64, F64, IdxArray, IdxArray],
                params: F64, lb: IdxArray, loc: F64) -> int:  # fmt: skip
    """Robot ``a``'s neighbours ``b > a`` with ``d2 < r2``, increasing, into ``lb`` and the
    rows ``dx, dy, d2, sdist, w`` of ``loc`` (5, n); their count (w may be 0)."""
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
    for u in range(m):
        loc[3, u], loc[4, u] = _bump(loc[2, u], eps, inv_r_sigma, h)
    return m


@_jit
def flocking_cell_step(
    state: F64, own: F64, params: F64, law: F64, bound: float, k: int, low: F32, high: F32
) -> tuple[F64, F64, F32, F64, F32]:
    """One fault-free flocking env step after the physics, from the cell list: (n, 2)
    positions and velocities (fresh copies), (n, 4 + 5 k) float32 observations clipped to
    ``[low, high]``, (n,) rewards and (n, 2) float32 scripted actions clipped to ±``bound``
    (m/s²), bit for bit those of :func:`envs.kernels_observations.flocking_step` and
    :func:`envs.kernels_actions.flocking_step_actions`. The (n, 4) ``state`` is copied into
    ``own`` (the env's state, read by the slots); ``params`` = (r², ε, 1 / ‖r‖_σ, h, d, cell
    side ≥ r); ``law``: the (8,) gains of :func:`envs.controllers.flocking_params`."""
    d_rew, cell = params[4], params[5]
    eps, d_sigma, a_, b_ = law[0], law[1], law[2], law[3]
    shift = abs(a_ - b_) / math.sqrt(4.0 * a_ * b_) if a_ * b_ > 0 else 0.0
    n = state.shape[0]
    pos, vel, acc = _unpack(state, own, law)
    x, y = pos[:, 0].copy(), pos[:, 1].copy()
    blocks = _blocks(x, y, cell)
    kc = min(k, n - 1)
    bd, bn, bw = np.full((n, kc), np.inf), np.zeros((n, kc), dtype=np.intp), np.zeros((n, kc))
    cost, deg = np.zeros(n), np.zeros(n)
    lb, loc = np.empty(n, dtype=np.intp), np.empty((5, n))
    for a in range(n):  # increasing a, then b > a increasing: every sum in canonical order
        m = _candidates(a, x, y, blocks, params, lb, loc)
        ax, ay, cc, dc = acc[a, 0], acc[a, 1], cost[a], deg[a]
        for u in range(m):
            w = loc[4, u]
            if w == 0.0:  # a roll-off weight can round to 0 just inside r: not an edge
                continue
            b, dist = lb[u], math.sqrt(loc[2, u])
            dvx = vel[b, 0] - vel[a, 0]
            dvy = vel[b, 1] - vel[a, 1]
            coef = law_coef(loc[3, u], w, eps, d_sigma, a_, b_, shift)
            fx = coef * loc[0, u] + w * dvx
            fy = coef * loc[1, u] + w * dvy
            ax += fx
            ay += fy
            acc[b, 0] -= fx
            acc[b, 1] -= fy
            gap = dist - d_rew
            cr = w * (gap * gap + dvx * dvx + dvy * dvy)
            cc += cr
            dc += w
            cost[b] += cr
            deg[b] += w
            for side in range(2):  # offer b to a's slots and a to b's, by (distance, index)
                r, q = (a, b) if side == 0 else (b, a)
                if dist > bd[r, kc - 1] or (dist == bd[r, kc - 1] and q > bn[r, kc - 1]):
                    continue
                s = kc - 1
                while s > 0 and (
                    bd[r, s - 1] > dist or (bd[r, s - 1] == dist and bn[r, s - 1] > q)
                ):
                    bd[r, s], bn[r, s], bw[r, s] = bd[r, s - 1], bn[r, s - 1], bw[r, s - 1]
                    s -= 1
                bd[r, s], bn[r, s], bw[r, s] = dist, q, w
        acc[a, 0], acc[a, 1], cost[a], deg[a] = ax, ay, cc, dc
    slot = np.arange(n * kc).reshape(n, kc)  # each slot's weight sits in bw at its own index
    obs = _slot_rows(own, bw.ravel(), k, low, high, bd, bn, slot)
    return pos, vel, obs, _mean_rewards(cost, deg), clip_to_f32(acc, bound)
