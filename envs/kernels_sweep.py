"""Compiled (numba) K-nearest observations of the fault-free flocking graph, by a sweep along x.

:func:`sweep_observations` gives the observations of :func:`envs.kernels_observations
.observations` on the graph of :func:`envs.kernels.flocking_graph` (every pair with ``d2 < r2``
and bump weight ``w > 0``) without building that graph's neighbour lists: the dense-graph branch
of :func:`envs.kernels_observations.flocking_step`.

Each robot walks the x-sorted robots away from itself, to the right and then to the left, and
stops each walk once ``|x_c − x_r|`` exceeds its k-th slot distance: every robot further along
has ``dist >= |dx| >`` that distance (and a robot with ``|dy|`` beyond it is skipped); or once
``dx² >= r2``: ``d2 >= dx²`` (rounding is monotone), so no robot further along is an edge. The
slots hold the same k nearest, ordered by ``(distance, index)``, as the edge-list kernel (the
selection is a strict total order, so the visiting order does not matter), with the same distance
and weight bits: ``d2`` is ``dx² + dy²`` of the same coordinate differences (their sign does not
change a square).

The selection is a helper inlined at compile time (``inline="always"``); the per-robot slot
bookkeeping and the row writes stay in the kernel's own loop, where an array-taking helper
would cost reference counting per robot (measured: +10–20 % at n = 200).
"""

from __future__ import annotations

import math

import numpy as np

from envs.kernels import F32, F64, IdxArray, _inline, _jit, _weight

__all__ = ["sweep_observations"]

TINY = 1e-150
"""Below this ``dx²`` may underflow, and ``dist >= |dx|`` may fail: no pruning there."""


@_jit
def sweep_observations(
    x: F64, y: F64, own: F64, k: int, r2: float, eps: float, inv_r_sigma: float, h: float,
    low: F32, high: F32, seeds: IdxArray,
) -> F32:  # fmt: skip
    """(n, 4 + 5 k) float32 observations of the fault-free flocking graph, clipped to
    ``[low, high]`` (see the module docstring).

    ``seeds`` (n, s) holds candidate neighbours per robot (any ints; -1 = none), offered first
    so the walks stop early; the kernel overwrites it with this step's slot neighbours (-1 for
    empty slots): pass it back next step. The result does not depend on it.
    """
    n = x.shape[0]
    kc = min(k, n - 1)
    width = 4 + 5 * k
    order = np.argsort(x)
    xs, ys = x[order], y[order]
    bd = np.empty(kc)  # this robot's slots: distances (inf = empty), sorted ...
    bn = np.empty(kc, dtype=np.intp)  # ... neighbour indices ...
    bq = np.empty(kc)  # ... squared distances ...
    bw = np.empty(kc)  # ... and edge weights
    seen = np.full(n, -1, dtype=np.intp)  # seen[c] == r: c already offered to r
    obs = np.zeros((n, width), dtype=np.float32)
    for p in range(n):
        r = order[p]
        for exact in (False, True):
            # exact = False: seeds, then the pruned walks, every pair with d2 < r2 taken as an
            # edge. If a chosen pair then has weight 0 (a roll-off weight rounded to 0 just
            # inside r: not an edge), exact = True selects again over all robots, edges only.
            for t in range(kc):
                bd[t] = np.inf
                bn[t] = 0
                bq[t] = 0.0
            _select(p, r, exact, x, y, xs, ys, order, seeds, seen, bd, bn, bq, r2, eps,
                    inv_r_sigma, h)  # fmt: skip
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


@_inline
def _select(
    p: int, r: int, exact: bool, x: F64, y: F64, xs: F64, ys: F64, order: IdxArray,
    seeds: IdxArray, seen: IdxArray, bd: F64, bn: IdxArray, bq: F64, r2: float, eps: float,
    inv_r_sigma: float, h: float,
) -> None:  # fmt: skip
    """Fill robot r's sorted slots (``bd``, ``bn``, ``bq``, empty on entry): its seeds (not
    when ``exact``), then the robots right of it in x, then those left of it (``p``: r's
    place in x order)."""
    n, n_seeds, kc = x.shape[0], seeds.shape[1], bd.shape[0]
    xr, yr = x[r], y[r]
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
                if gap * gap >= r2 or (gap > last and gap > TINY and not exact):
                    break  # the rest of this side is at least as far in x
                dy = ys[at] - yr
                c = order[at]
                at += step
                if not exact and ((abs(dy) > last and abs(dy) > TINY) or seen[c] == r):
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
