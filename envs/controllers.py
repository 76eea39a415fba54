"""Pure control laws (numpy, vectorised over robots): no env, no state, no randomness.

Every law only uses a robot's own state and the states of its neighbours on the given graph
(entries of ``adj`` that are zero contribute nothing), so each one is distributed.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from envs import kernels_actions
from envs.config import FlockingConfig, FormationConfig
from envs.geometry import Geometry
from envs.graphs import sigma_norm

__all__ = [
    "action_function",
    "flocking_actions_edges",
    "flocking_control",
    "flocking_control_edges",
    "flocking_params",
    "formation_control",
    "formation_control_edges",
]

F64 = NDArray[np.float64]


def action_function(z: F64, a: float, b: float) -> F64:
    """Olfati-Saber's uneven sigmoid ``φ(z) = ((a + b) σ1(z + c) + (a − b)) / 2``.

    ``σ1(z) = z / sqrt(1 + z²)`` and ``c = |a − b| / sqrt(4ab)`` (so φ(0) = 0).

    Args:
        z: Arguments (any shape), σ-norm units.
        a: Attraction bound (>= 0).
        b: Repulsion bound (>= 0).

    Returns:
        Values of φ, same shape as ``z``.
    """
    if a == b:  # c = 0: the paper's case, fewer array passes
        return a * z / np.sqrt(1.0 + z * z)
    c = abs(a - b) / np.sqrt(4.0 * a * b) if a * b > 0 else 0.0
    zc = z + c
    return 0.5 * ((a + b) * zc / np.sqrt(1.0 + zc * zc) + (a - b))


def flocking_control(
    pos: F64,
    vel: F64,
    dist: F64,
    adj: F64,
    config: FlockingConfig,
    *,
    sdist: F64 | None = None,
) -> F64:
    """Olfati-Saber flocking (algorithm 2: gradient + consensus + navigation feedback).

    ``u_i = Σ_j φ_α(‖q_j − q_i‖_σ) n_ij + Σ_j a_ij (p_j − p_i) − c1 (q_i − q_r) − c2 p_i``,
    with ``φ_α(z) = ρ_h(z / r_σ) φ(z − d_σ)``, ``n_ij = (q_j − q_i) / sqrt(1 + ε‖q_j − q_i‖²)``
    and ``a_ij = ρ_h(‖q_j − q_i‖_σ / r_σ)``: since ``ρ_h(z / r_σ)`` *is* ``a_ij``, the caller's
    adjacency (:func:`envs.graphs.bump_adjacency`) carries the whole neighbourhood.

    Args:
        pos: (n, 2) positions q, in m.
        vel: (n, 2) velocities p, in m/s.
        dist: (n, n) ``‖q_j − q_i‖``.
        adj: (n, n) bump-function adjacency for ``config``.
        config: Gains, ε, a, b, d, r and the target.
        sdist: Optional precomputed σ-norms of ``dist`` (shared with the graph).

    Returns:
        (n, 2) accelerations, in m/s².
    """
    eps = config.epsilon
    d_sigma = float(sigma_norm(config.desired_distance, eps))
    sdist = sigma_norm(dist, eps) if sdist is None else sdist
    phi = action_function(sdist - d_sigma, config.a, config.b)
    coef = adj * phi / (1.0 + eps * sdist)  # 1 + ε‖z‖_σ = sqrt(1 + ε‖z‖²); (n, n)
    # Σ_j coef_ij (q_j − q_i) = coef q − (coef 1) q_i: matrix products, no (n, n, 2) array.
    gradient = coef @ pos - coef.sum(axis=1, keepdims=True) * pos
    consensus = adj @ vel - adj.sum(axis=1, keepdims=True) * vel
    target = np.asarray(config.target, dtype=np.float64)
    navigation = -config.c1 * (pos - target) - config.c2 * vel
    return gradient + consensus + navigation


def formation_control(pos: F64, vel: F64, targets: F64, adj: F64, config: FormationConfig) -> F64:
    """Consensus formation control on the graph ``adj`` (second order).

    With formation errors ``e_i = q_i − c_i`` (c = target slots):
    ``u_i = −k_p (Σ_j a_ij (e_i − e_j) + ε_a e_i) − k_d p_i``, i.e. ``u = −k_p (L + ε_a I) e −
    k_d p``. Driven by white acceleration noise, ``e`` is an Ornstein–Uhlenbeck process whose
    stationary position covariance per axis is ``σ_c² / (2 k_p k_d) (L + ε_a I)⁻¹``, the paper's
    Gaussian graph model ``N(0, L⁺ + …)`` made physical (σ_c² = noise intensity).

    Args:
        pos: (n, 2) positions, in m.
        vel: (n, 2) velocities, in m/s.
        targets: (n, 2) formation slots c, in m.
        adj: (n, n) formation (communication) graph.
        config: Gains ``stiffness`` (k_p), ``damping_gain`` (k_d), ``anchor_gain`` (ε_a).

    Returns:
        (n, 2) accelerations, in m/s².
    """
    err = pos - targets
    lap_err = adj.sum(axis=1, keepdims=True) * err - adj @ err
    return -config.stiffness * (lap_err + config.anchor_gain * err) - config.damping_gain * vel


def flocking_control_edges(geom: Geometry, config: FlockingConfig) -> F64:
    """:func:`flocking_control` on a :class:`envs.geometry.Geometry` edge list (O(n + E)).

    The same law, summed per robot over its graph edges only (the policies' hot path); the
    geometry's edge weights are the bump adjacency and ``edge_sdist`` its σ-norms.

    Args:
        geom: The step's geometry (edges ``i < j`` with weights and σ-norms).
        config: Gains, ε, a, b, d and the target.

    Returns:
        (n, 2) accelerations, in m/s².
    """
    eps, w = config.epsilon, geom.edge_weight
    sdist = geom.edge_sdist if geom.edge_sdist is not None else sigma_norm(geom.edge_dist, eps)
    params = flocking_params(config)
    e = geom.edges  # gradient + consensus per edge (q_j − q_i, p_j − p_i), then navigation
    return kernels_actions.flocking_accel(
        geom.pos, geom.vel, e.i, e.j, e.dx, e.dy, w, sdist, params
    )


def flocking_params(config: FlockingConfig) -> F64:
    """(8,) gains of :func:`envs.kernels_actions.flocking_accel`.

    ε, ‖d‖_σ, a, b, c1, c2, target x, y.
    """
    eps, d = config.epsilon, config.desired_distance
    d_sigma = (math.sqrt(1.0 + eps * d * d) - 1.0) / eps  # ‖d‖_σ
    tx, ty = config.target
    return np.array((eps, d_sigma, config.a, config.b, config.c1, config.c2, tx, ty), float)


def flocking_actions_edges(
    geom: Geometry, config: FlockingConfig, params: F64 | None = None
) -> NDArray[np.float32]:
    """:func:`flocking_control_edges` clipped to ±``max_accel`` as float32, (n, 2), m/s².

    One compiled call (the control law and the clip); ``params`` is
    :func:`flocking_params` of ``config`` (computed when None).
    """
    eps, w = config.epsilon, geom.edge_weight
    sdist = geom.edge_sdist if geom.edge_sdist is not None else sigma_norm(geom.edge_dist, eps)
    params = flocking_params(config) if params is None else params
    e = geom.edges
    return kernels_actions.flocking_actions(
        geom.pos, geom.vel, e.i, e.j, e.dx, e.dy, w, sdist, params, config.max_accel
    )


def formation_control_edges(geom: Geometry, targets: F64, config: FormationConfig) -> F64:
    """:func:`formation_control` on a :class:`envs.geometry.Geometry` edge list (O(n + E)).

    Args:
        geom: The step's geometry (the communication graph's edges and weights).
        targets: (n, 2) formation slots c, in m.
        config: Gains ``stiffness``, ``damping_gain``, ``anchor_gain``.

    Returns:
        (n, 2) accelerations, in m/s².
    """
    err = geom.pos - targets
    w, e = geom.edge_weight, geom.edges
    # Σ_j a_ij (e_i − e_j) = −Σ_j a_ij ((q_j − q_i) − (c_j − c_i))
    dcx = targets[:, 0].take(e.j) - targets[:, 0].take(e.i)
    dcy = targets[:, 1].take(e.j) - targets[:, 1].take(e.i)
    sx, sy = geom.edge_sums(w * (e.dx - dcx), w * (e.dy - dcy), antisymmetric=True)
    lap_err = -np.stack((sx, sy), axis=1)
    return -config.stiffness * (lap_err + config.anchor_gain * err) - config.damping_gain * geom.vel
