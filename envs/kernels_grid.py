"""Compiled (numba) cell-list radius search: the pairs of :func:`envs.kernels.dense_pairs` in O(n).

Cells are squares of side ``cell >= radius`` (a hair larger, see :mod:`envs.neighbors`), so every
pair closer than the radius lies in the same or adjacent cells. Each robot ``a`` collects the
robots ``b > a`` of its 3 × 3 block of cells that pass the one test ``dx² + dy² < r²`` of
:func:`envs.kernels._offset`, sorts them and writes its row: the output is the canonical list
(``i < j``, sorted by ``(i, j)``) with the offsets and distances of :func:`dense_pairs`, bitwise.
"""

from __future__ import annotations

import math

import numpy as np

from envs.kernels import F64, IdxArray, _jit, _offset

__all__ = ["grid_pairs"]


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
    for a in range(n):
        order[fill[cid[a]]] = a
        fill[cid[a]] += 1
    return cid, order, start, width


@_jit
def _row(a: int, x: F64, y: F64, xs: F64, ys: F64, r2: float, cid: IdxArray, order: IdxArray,
         start: IdxArray, width: int, buf: IdxArray) -> int:  # fmt: skip
    """Sorted neighbours ``b > a`` of robot ``a`` within the radius into ``buf``; their count.

    ``xs, ys`` are the coordinates in cell order (the same values as ``x[order]``), so a cell's
    robots are read contiguously; the test is :func:`envs.kernels._offset`'s.
    """
    m = 0
    xa, ya = x[a], y[a]
    for ox in range(-1, 2):
        for oy in range(-1, 2):
            c = cid[a] + ox * width + oy
            for s in range(start[c], start[c + 1]):  # branch-free: the tests are unpredictable
                b = order[s]
                dx = xs[s] - xa
                dy = ys[s] - ya
                d2 = dx * dx
                d2 += dy * dy
                buf[m] = b
                m += (d2 < r2) & (b > a)
    buf[:m].sort()
    return m


@_jit
def grid_pairs(x: F64, y: F64, r2: float, cell: float) -> tuple[IdxArray, F64]:
    """All pairs ``i < j`` with ``d2 < r2`` (cells of side ``cell`` ≥ √r2), sorted by ``(i, j)``.

    Returns (3, E) rows ``i, j, key = i n + j`` and (4, E) rows ``dx, dy, d2, dist``, identical
    to :func:`envs.kernels.dense_pairs`. One pass: rows are appended in robot order to buffers
    that double when full.
    """
    n = x.shape[0]
    cid, order, start, width = _bucket(x, y, cell)
    xs, ys = x[order], y[order]
    buf = np.empty(n, dtype=np.intp)
    cap = 16 * n + 16
    nbr = np.empty(cap, dtype=np.intp)
    first = np.empty(n + 1, dtype=np.intp)
    e = 0
    for a in range(n):
        first[a] = e
        m = _row(a, x, y, xs, ys, r2, cid, order, start, width, buf)
        if e + m > cap:
            cap = 2 * (e + m)
            grown = np.empty(cap, dtype=np.intp)
            grown[:e] = nbr[:e]
            nbr = grown
        nbr[e : e + m] = buf[:m]
        e += m
    first[n] = e
    idx = np.empty((3, e), dtype=np.intp)
    out = np.empty((4, e))
    for a in range(n):
        for t in range(first[a], first[a + 1]):
            b = nbr[t]
            dx, dy, d2 = _offset(x, y, a, b)
            idx[0, t] = a
            idx[1, t] = b
            idx[2, t] = a * n + b
            out[0, t] = dx
            out[1, t] = dy
            out[2, t] = d2
            out[3, t] = math.sqrt(d2)
    return idx, out
