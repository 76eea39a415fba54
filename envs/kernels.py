"""Compiled (numba) per-step kernels: pair offsets, dense pairs, flocking weights and graph.

This module also holds what the other kernel modules share: the ``@njit`` options and the array
aliases; :mod:`envs.kernels_actions` holds the control law and the action clips, and
:mod:`envs.kernels_observations` the K-nearest observations, the rewards and the fused step.

Every per-edge loop of an env step runs in these modules instead of as tens of small numpy
operations; a fault-free all-pairs flocking step is one call
(:func:`envs.kernels_observations.flocking_step`: graph, rewards and observations), since each
compiled call costs microseconds to dispatch. The arithmetic is plain IEEE double (no
``fastmath``: no reassociation, no fused multiply-add), so the dense and the cell-list searches,
which both compute their pair offsets with the same formula, and the fused and the separate
kernels stay bit-identical. Compiled once and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "dense_pairs",
    "flocking_graph",
    "flocking_weights",
    "pair_offsets",
]

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
IdxArray = NDArray[np.intp]

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")
_inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
"""A helper compiled into its callers (numba IR inlining): no call and no array reference
counting per call, so a kernel can be split into small functions at no run-time cost."""


@_jit
def _offset(x: F64, y: F64, a: int, b: int) -> tuple[float, float, float]:
    """``(x_b − x_a, y_b − y_a, dx² + dy²)``: the one formula of every pair offset."""
    dx = x[b] - x[a]
    dy = y[b] - y[a]
    d2 = dx * dx
    d2 += dy * dy
    return dx, dy, d2


@_jit
def pair_offsets(x: F64, y: F64, i: IdxArray, j: IdxArray) -> F64:
    """(4, E) rows ``dx, dy, d2, dist`` of the pairs ``(i, j)``."""
    m = i.shape[0]
    out = np.empty((4, m))
    for e in range(m):
        dx, dy, d2 = _offset(x, y, i[e], j[e])
        out[0, e] = dx
        out[1, e] = dy
        out[2, e] = d2
        out[3, e] = math.sqrt(d2)
    return out


@_jit
def _count_within(x: F64, y: F64, r2: float) -> int:
    """Number of pairs ``i < j`` with ``d2 < r2``."""
    n, m = x.shape[0], 0
    for a in range(n):
        for b in range(a + 1, n):
            if _offset(x, y, a, b)[2] < r2:
                m += 1
    return m


@_jit
def dense_pairs(x: F64, y: F64, r2: float) -> tuple[IdxArray, F64]:
    """All pairs ``i < j`` with ``d2 < r2``, sorted by ``(i, j)``.

    Returns (3, E) rows ``i, j, key = i n + j`` and (4, E) rows ``dx, dy, d2, dist``.
    """
    n = x.shape[0]
    cap = _count_within(x, y, r2)  # exact-size output: no large fresh buffer to page in
    idx = np.empty((3, cap), dtype=np.intp)
    out = np.empty((4, cap))
    e = 0
    for a in range(n):
        for b in range(a + 1, n):
            dx, dy, d2 = _offset(x, y, a, b)
            if d2 < r2:
                idx[0, e] = a
                idx[1, e] = b
                idx[2, e] = a * n + b
                out[0, e] = dx
                out[1, e] = dy
                out[2, e] = d2
                e += 1
    for k in range(e):
        out[3, k] = math.sqrt(out[2, k])
    return idx[:, :e], out[:, :e]


# Taylor coefficients of sin(x) / x in x² (highest first) up to x¹⁶: on |x| <= π/2 the first
# omitted term is (π/2)¹⁹ / 19! < 5e-14 (the same roll-off as envs.graphs.bump on large arrays).
_SIN = (
    1.0 / 355687428096000.0,
    -1.0 / 1307674368000.0,
    1.0 / 6227020800.0,
    -1.0 / 39916800.0,
    1.0 / 362880.0,
    -1.0 / 5040.0,
    1.0 / 120.0,
    -1.0 / 6.0,
    1.0,
)


@_jit
def _weight(d2: float, eps: float, inv_r_sigma: float, h: float) -> tuple[float, float]:
    """σ-norm ``(sqrt(1 + ε d2) − 1) / ε`` of one pair and its bump weight ``ρ_h(σ / r_σ)``.

    The roll-off ``(1 + cos(π t)) / 2`` is evaluated as ``(1 − sin(π (t − ½))) / 2`` with a
    degree-17 odd polynomial (absolute error < 3e-14); plateau (1) and zero region are exact.
    """
    s = (math.sqrt(1.0 + eps * d2) - 1.0) * (1.0 / eps)
    z = s * inv_r_sigma
    t = (z - h) * (1.0 / (1.0 - h))
    if t >= 1.0 or z < 0.0:
        return s, 0.0
    if t <= 0.0:
        return s, 1.0
    x = (t - 0.5) * math.pi
    x2 = x * x
    c0, c1, c2, c3, c4, c5, c6, c7, c8 = _SIN
    poly = c0
    poly = poly * x2 + c1
    poly = poly * x2 + c2
    poly = poly * x2 + c3
    poly = poly * x2 + c4
    poly = poly * x2 + c5
    poly = poly * x2 + c6
    poly = poly * x2 + c7
    poly = poly * x2 + c8
    return s, min(0.5 - 0.5 * (poly * x), 1.0)


@_jit
def _bump(d2: float, eps: float, inv_r_sigma: float, h: float) -> tuple[float, float]:
    """:func:`_weight` without branches (the polynomial is evaluated and selected): same bits.

    Vectorises in a loop over edges, and keeps independent calls overlapped.
    """
    s = (math.sqrt(1.0 + eps * d2) - 1.0) * (1.0 / eps)
    z = s * inv_r_sigma
    t = (z - h) * (1.0 / (1.0 - h))
    x = (t - 0.5) * math.pi
    x2 = x * x
    c0, c1, c2, c3, c4, c5, c6, c7, c8 = _SIN
    poly = c0
    poly = poly * x2 + c1
    poly = poly * x2 + c2
    poly = poly * x2 + c3
    poly = poly * x2 + c4
    poly = poly * x2 + c5
    poly = poly * x2 + c6
    poly = poly * x2 + c7
    poly = poly * x2 + c8
    roll = min(0.5 - 0.5 * (poly * x), 1.0)
    w = 1.0 if t <= 0.0 else roll
    return s, 0.0 if (t >= 1.0) | (z < 0.0) else w


@_jit
def _weights_into(d2: F64, eps: float, inv_r_sigma: float, h: float, s: F64, w: F64) -> int:
    """σ-norms into ``s`` and bump weights into ``w`` (each (E,)) of ``d2``; returns #(w == 0).

    :func:`_bump` per edge: the loop compiles to SIMD, with the bits of :func:`_weight`.
    """
    zeros = 0
    for e in range(d2.shape[0]):
        se, we = _bump(d2[e], eps, inv_r_sigma, h)
        s[e] = se
        w[e] = we
        zeros += we == 0.0
    return zeros


@_jit
def flocking_weights(d2: F64, eps: float, inv_r_sigma: float, h: float) -> F64:
    """(2, E) rows: σ-norms and bump weights of the squared lengths ``d2`` (see _weight)."""
    out = np.empty((2, d2.shape[0]))
    _weights_into(d2, eps, inv_r_sigma, h, out[0], out[1])
    return out


@_jit
def flocking_graph(
    x: F64, y: F64, r2: float, eps: float, inv_r_sigma: float, h: float
) -> tuple[IdxArray, F64]:
    """:func:`dense_pairs` then :func:`flocking_weights`, keeping the edges with w > 0.

    Returns (3, E) rows ``i, j, key`` and (6, E) rows ``dx, dy, d2, dist, sdist, w``.
    """
    n = x.shape[0]
    cap = _count_within(x, y, r2)  # exact-size output: no large fresh buffer to page in
    idx = np.empty((3, cap), dtype=np.intp)
    out = np.empty((6, cap))
    e = 0
    for a in range(n):
        for b in range(a + 1, n):
            dx, dy, d2 = _offset(x, y, a, b)
            if d2 < r2:
                idx[0, e] = a
                idx[1, e] = b
                out[0, e] = dx
                out[1, e] = dy
                out[2, e] = d2
                e += 1
    for e in range(cap):
        idx[2, e] = idx[0, e] * n + idx[1, e]
        out[3, e] = math.sqrt(out[2, e])
    zeros = _weights_into(out[2], eps, inv_r_sigma, h, out[4], out[5])
    if zeros == 0:
        return idx, out
    keep = out[5] > 0.0  # a roll-off weight can round to 0 just inside r
    return idx[:, keep], out[:, keep]
