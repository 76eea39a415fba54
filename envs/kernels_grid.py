"""Compiled (numba) cell-list radius search: the pairs of :func:`envs.kernels.dense_pairs` in O(n).

Cells are squares of side ``cell >= radius`` (a hair larger, see :mod:`envs.neighbors`), so every
pair closer than the radius lies in the same or adjacent cells. Robots are bucketed by cell in
increasing index, so each cell's robots are sorted; the robots of a cell's 3 × 3 block are merged
once into one sorted candidate list (:func:`_blocks`), shared by every robot of the cell. Robot
``a`` scans that list from its first entry ``b > a`` with the one test ``dx² + dy² < r²``: its
neighbours come out sorted, with no per-robot sort and half the distance tests. With the offsets
of :func:`envs.kernels._offset` the output is the canonical list (``i < j``, sorted by ``(i,
j)``) of :func:`dense_pairs`, bitwise; :func:`flocking_grid_graph` adds the
σ-norms and weights of :func:`envs.kernels.flocking_graph`, bitwise too.
"""

from __future__ import annotations

import math

import numpy as np

from envs.kernels import F64, IdxArray, _jit, _offset, _weights_into

__all__ = ["flocking_grid_graph", "grid_pairs"]


@_jit
def _bucket(x: F64, y: F64, cell: float) -> tuple[IdxArray, IdxArray, IdxArray, int]:
    """Cell of every robot (with an empty guard ring), robots sorted by cell, cell starts."""
    n = x.shape[0]
    x0, y0 = x.min(), y.min()
    inv = 1.0 / cell
    cx = np.empty(n, dtype=np.intp)
    cy = np.empty(n, dtype=np.intp)
    for a in range(n):
        cx[a] = np.intp((x[a] - x0) * inv) + 1
        cy[a] = np.intp((y[a] - y0) * inv) + 1
    width = cy.max() + 2
    cid = cx * width + cy
    n_cells = (cx.max() + 2) * width
    start = np.zeros(n_cells + 1, dtype=np.intp)
    for a in range(n):
        start[cid[a] + 1] += 1
    for c in range(n_cells):
        start[c + 1] += start[c]
    order = np.empty(n, dtype=np.intp)
    fill = start[:-1].copy()
    for a in range(n):  # increasing a: each cell's robots are sorted
        order[fill[cid[a]]] = a
        fill[cid[a]] += 1
    return cid, order, start, width


@_jit
def _block(c: int, order: IdxArray, start: IdxArray, width: int, x: F64, y: F64,
           cand: IdxArray, cx: F64, cy: F64, tmp: IdxArray, runs: IdxArray) -> int:  # fmt: skip
    """The robots of cell ``c``'s 3 × 3 block, sorted, into ``cand`` (coordinates into ``cx,
    cy``); their count. Each cell's robots are sorted already, so the nine runs are merged
    pairwise (``tmp``: scratch as long as ``cand``, ``runs``: (10,) scratch)."""
    m, nr = 0, 0
    runs[0] = 0
    for ox in range(-1, 2):
        for oy in range(-1, 2):
            d = c + ox * width + oy
            for s in range(start[d], start[d + 1]):
                cand[m] = order[s]
                m += 1
            if m > runs[nr]:
                nr += 1
                runs[nr] = m
    src, dst = cand, tmp
    while nr > 1:
        for r in range(0, nr, 2):
            lo, mid = runs[r], runs[r + 1]
            hi = runs[r + 2] if r + 2 <= nr else mid
            _merge(src, dst, lo, mid, hi)
        for r in range(0, nr, 2):  # run j of the next round is runs 2j and 2j + 1 of this one
            runs[r // 2] = runs[r]
        nr = (nr + 1) // 2
        runs[nr] = m
        src, dst = dst, src
    for t in range(m):
        cand[t] = src[t]
        cx[t] = x[src[t]]
        cy[t] = y[src[t]]
    return m


@_jit
def _merge(src: IdxArray, dst: IdxArray, lo: int, mid: int, hi: int) -> None:
    """Merge the sorted runs ``src[lo:mid]`` and ``src[mid:hi]`` into ``dst[lo:hi]``."""
    i, j, o = lo, mid, lo
    while i < mid and j < hi:
        a, b = src[i], src[j]
        first = a < b
        dst[o] = a if first else b
        i += first
        j += 1 - first
        o += 1
    while i < mid:
        dst[o] = src[i]
        i += 1
        o += 1
    while j < hi:
        dst[o] = src[j]
        j += 1
        o += 1


@_jit
def _blocks(x: F64, y: F64, cell: float) -> tuple[IdxArray, F64, F64, IdxArray, IdxArray]:
    """Every non-empty cell's sorted 3 × 3 block, concatenated: robot indices and coordinates;
    per robot, where its block's entries ``b > a`` start and where the block ends."""
    n = x.shape[0]
    _cid, order, start, width = _bucket(x, y, cell)
    cand, tmp, runs = np.empty(n, dtype=np.intp), np.empty(n, dtype=np.intp), np.empty(10, np.intp)
    cx, cy = np.empty(n), np.empty(n)
    blk = np.empty(9 * n, dtype=np.intp)  # each robot is in 9 blocks at most
    bx, by = np.empty(9 * n), np.empty(9 * n)
    first = np.empty(n, dtype=np.intp)
    end = np.empty(n, dtype=np.intp)
    e = 0
    for c in range(start.shape[0] - 1):
        if start[c] == start[c + 1]:
            continue
        m = _block(c, order, start, width, x, y, cand, cx, cy, tmp, runs)
        blk[e : e + m] = cand[:m]
        bx[e : e + m] = cx[:m]
        by[e : e + m] = cy[:m]
        p = 0
        for s in range(start[c], start[c + 1]):  # the cell's robots, increasing
            a = order[s]
            while p < m and cand[p] <= a:
                p += 1
            first[a] = e + p
            end[a] = e + m
        e += m
    return blk, bx, by, first, end


@_jit
def _rows(x: F64, y: F64, r2: float, cell: float) -> tuple[IdxArray, IdxArray]:
    """Every robot's sorted neighbours ``b > a`` with ``d2 < r2``, in robot order.

    Returns ``nbr`` (the rows, concatenated) and ``row`` (n + 1,): robot a's row is
    ``nbr[row[a]:row[a + 1]]``.
    """
    n = x.shape[0]
    blk, bx, by, first, end = _blocks(x, y, cell)
    row = np.empty(n + 1, dtype=np.intp)
    cap = 16 * n + 16
    nbr = np.empty(cap, dtype=np.intp)
    e = 0
    for a in range(n):
        row[a] = e
        if e + end[a] - first[a] > cap:  # room for every candidate of this row
            cap = 2 * (e + end[a] - first[a])
            grown = np.empty(cap, dtype=np.intp)
            grown[:e] = nbr[:e]
            nbr = grown
        xa, ya = x[a], y[a]
        for t in range(first[a], end[a]):  # branch-free: the tests are unpredictable
            dx = bx[t] - xa
            dy = by[t] - ya
            d2 = dx * dx
            d2 += dy * dy
            nbr[e] = blk[t]
            e += d2 < r2
    row[n] = e
    return nbr, row


@_jit
def _canonical(x: F64, y: F64, nbr: IdxArray, row: IdxArray, n_geo: int) -> tuple[IdxArray, F64]:
    """The rows as (3, E) ``i, j, key`` and (n_geo, E) rows whose first four are ``dx, dy,
    d2, dist`` of :func:`envs.kernels._offset` (the rest left unset)."""
    n = x.shape[0]
    idx = np.empty((3, row[n]), dtype=np.intp)
    out = np.empty((n_geo, row[n]))
    e = 0
    for a in range(n):
        for t in range(row[a], row[a + 1]):
            b = nbr[t]
            dx, dy, d2 = _offset(x, y, a, b)
            idx[0, e] = a
            idx[1, e] = b
            idx[2, e] = a * n + b
            out[0, e] = dx
            out[1, e] = dy
            out[2, e] = d2
            out[3, e] = math.sqrt(d2)
            e += 1
    return idx, out


@_jit
def grid_pairs(x: F64, y: F64, r2: float, cell: float) -> tuple[IdxArray, F64]:
    """All pairs ``i < j`` with ``d2 < r2`` (cells of side ``cell`` ≥ √r2), sorted by ``(i, j)``.

    Returns (3, E) rows ``i, j, key = i n + j`` and (4, E) rows ``dx, dy, d2, dist``, identical
    to :func:`envs.kernels.dense_pairs`.
    """
    nbr, row = _rows(x, y, r2, cell)
    return _canonical(x, y, nbr, row, 4)


@_jit
def flocking_grid_graph(
    x: F64, y: F64, r2: float, eps: float, inv_r_sigma: float, h: float, cell: float
) -> tuple[IdxArray, F64]:
    """:func:`envs.kernels.flocking_graph` by the cell list: the same (3, E) rows ``i, j, key``
    and (6, E) rows ``dx, dy, d2, dist, sdist, w`` (edges with w > 0), bit for bit."""
    nbr, row = _rows(x, y, r2, cell)
    idx, out = _canonical(x, y, nbr, row, 6)
    zeros = _weights_into(out[2], eps, inv_r_sigma, h, out[4], out[5])
    if zeros == 0:
        return idx, out
    keep = out[5] > 0.0  # a roll-off weight can round to 0 just inside r
    return idx[:, keep], out[:, keep]
