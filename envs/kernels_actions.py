"""Compiled (numba) action kernels: the flocking control law and the action clips.

The Olfati-Saber law (:func:`flocking_accel`, fused with the float32 clip of the scripted policy
in :func:`flocking_actions` / :func:`flocking_step_actions`) and the clips that turn actions into
forces (:func:`clip_to_f32`, :func:`finite_clip`, :func:`widen_finite_clip`,
:func:`forces_from_f32`). Plain IEEE double, compiled once and cached on disk, as
:mod:`envs.kernels`.
"""

from __future__ import annotations

import math

import numpy as np

from envs.kernels import F32, F64, IdxArray, _inline, _jit

__all__ = [
    "clip_to_f32",
    "finite_clip",
    "flocking_accel",
    "flocking_actions",
    "flocking_step_actions",
    "forces_from_f32",
    "forces_into_rows",
    "law_coef",
    "widen_finite_clip",
]


@_jit
def flocking_accel(
    pos: F64,
    vel: F64,
    i: IdxArray,
    j: IdxArray,
    dx: F64,
    dy: F64,
    w: F64,
    sdist: F64,
    params: F64,
) -> F64:
    """Olfati-Saber flocking per robot, summed over the edges.

    ``params`` = (ε, d_σ, a, b, c1, c2, target_x, target_y).
    """
    eps, d_sigma, a, b = params[0], params[1], params[2], params[3]
    c1, c2, tx, ty = params[4], params[5], params[6], params[7]
    n, m = pos.shape[0], i.shape[0]
    acc = np.empty((n, 2))
    for r in range(n):
        acc[r, 0] = -c1 * (pos[r, 0] - tx) - c2 * vel[r, 0]
        acc[r, 1] = -c1 * (pos[r, 1] - ty) - c2 * vel[r, 1]
    shift = abs(a - b) / math.sqrt(4.0 * a * b) if a * b > 0 else 0.0
    coef = np.empty(m)
    if a == b:  # the paper's case: φ(z) = a z / sqrt(1 + z²)
        for e in range(m):
            z = sdist[e] - d_sigma
            coef[e] = w[e] * (a * z / math.sqrt(1.0 + z * z)) / (1.0 + eps * sdist[e])
    else:
        for e in range(m):
            zc = sdist[e] - d_sigma + shift
            phi = 0.5 * ((a + b) * zc / math.sqrt(1.0 + zc * zc) + (a - b))
            coef[e] = w[e] * phi / (1.0 + eps * sdist[e])
    # Σ per robot in registers while consecutive edges share i (canonical lists are sorted by
    # i): the same additions in the same order as one += per edge, so the same bits for any
    # edge order, without a store-to-load chain through acc[p].
    cur, ax, ay = -1, 0.0, 0.0
    for e in range(m):
        p, q = i[e], j[e]
        if p != cur:
            if cur >= 0:
                acc[cur, 0], acc[cur, 1] = ax, ay
            cur, ax, ay = p, acc[p, 0], acc[p, 1]
        fx = coef[e] * dx[e] + w[e] * (vel[q, 0] - vel[p, 0])
        fy = coef[e] * dy[e] + w[e] * (vel[q, 1] - vel[p, 1])
        ax += fx
        ay += fy
        if q == cur:  # a self-pair (never in a canonical list)
            ax -= fx
            ay -= fy
        else:
            acc[q, 0] -= fx
            acc[q, 1] -= fy
    if cur >= 0:
        acc[cur, 0], acc[cur, 1] = ax, ay
    return acc


@_inline
def law_coef(
    s: float, w: float, eps: float, d_sigma: float, a: float, b: float, shift: float
) -> float:
    """One edge's ``a_ij φ_α(‖q_ij‖_σ) / (1 + ε ‖q_ij‖_σ)`` of σ-norm ``s`` and weight ``w``: the
    expressions of :func:`flocking_accel` (same bits), for a kernel that walks its own edges."""
    if a == b:
        z = s - d_sigma
        return w * (a * z / math.sqrt(1.0 + z * z)) / (1.0 + eps * s)
    zc = s - d_sigma + shift
    phi = 0.5 * ((a + b) * zc / math.sqrt(1.0 + zc * zc) + (a - b))
    return w * phi / (1.0 + eps * s)


@_jit
def flocking_actions(
    pos: F64,
    vel: F64,
    i: IdxArray,
    j: IdxArray,
    dx: F64,
    dy: F64,
    w: F64,
    sdist: F64,
    params: F64,
    bound: float,
) -> F32:
    """:func:`flocking_accel` then :func:`clip_to_f32` (the scripted policy's actions), (n, 2)."""
    return clip_to_f32(flocking_accel(pos, vel, i, j, dx, dy, w, sdist, params), bound)


@_jit
def flocking_step_actions(
    pos: F64, vel: F64, idx: IdxArray, geo: F64, params: F64, bound: float
) -> F32:
    """:func:`flocking_actions` on the (3, E) / (6, E) outputs of the fused step.

    ``idx`` and ``geo`` as returned by :func:`envs.kernels_observations.flocking_step`.
    """
    return flocking_actions(pos, vel, idx[0], idx[1], geo[0], geo[1], geo[5], geo[4], params, bound)


@_jit
def clip_to_f32(accel: F64, bound: float) -> F32:
    """(n, 2) ``max(min(accel, bound), −bound)`` cast to float32 (NaN stays NaN)."""
    n = accel.shape[0]
    out = np.empty((n, 2), dtype=np.float32)
    for r in range(n):
        for c in range(2):
            v = accel[r, c]
            if v > bound:
                v = bound
            if v < -bound:
                v = -bound
            out[r, c] = v
    return out


@_jit
def finite_clip(accel: F64, bound: float) -> bool:
    """Clip (n, 2) ``accel`` to ±``bound`` in place if every entry is finite; else False."""
    n = accel.shape[0]
    for r in range(n):
        for c in range(2):
            if not math.isfinite(accel[r, c]):
                return False
    for r in range(n):
        for c in range(2):
            v = accel[r, c]
            if v > bound:
                v = bound
            if v < -bound:
                v = -bound
            accel[r, c] = v
    return True


@_jit
def widen_finite_clip(arr: F32, bound: float, out: F64) -> bool:
    """Copy (n, 2) float32 ``arr`` into float64 ``out``, then :func:`finite_clip` it in place."""
    for r in range(arr.shape[0]):
        for c in range(2):
            out[r, c] = arr[r, c]
    return finite_clip(out, bound)


@_jit
def forces_from_f32(arr: F32, bound: float, mass: float, out: F64) -> bool:
    """``out = mass * clip(arr, ±bound)`` for (n, 2) float32 ``arr`` if all of it is finite.

    The float64 widening, clip and product of :func:`widen_finite_clip` then ``mass * accel``
    (same bits); returns False, leaving ``out`` untouched, if an entry is not finite.
    """
    return forces_into_rows(arr, bound, mass, out, np.arange(arr.shape[0]))


@_jit
def forces_into_rows(arr: F32, bound: float, mass: float, out: F64, rows: IdxArray) -> bool:
    """:func:`forces_from_f32` into rows ``rows[r]`` of ``out``: robot r's force goes to row
    ``rows[r]`` (a physics buffer in another order); False, ``out`` untouched, if not finite."""
    n = arr.shape[0]
    for r in range(n):
        for c in range(2):
            if not math.isfinite(arr[r, c]):
                return False
    for r in range(n):
        row = rows[r]
        for c in range(2):
            v = float(arr[r, c])
            if v > bound:
                v = bound
            if v < -bound:
                v = -bound
            out[row, c] = mass * v
    return True
