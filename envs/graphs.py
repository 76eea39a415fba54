"""Pure-numpy graph helpers: σ-norm, bump function, ground-truth adjacencies and samplers.

Conventions: ``pos`` is (n, 2) in metres, ``adj`` an (n, n) float64 symmetric, non-negative
weighted adjacency with zero diagonal, ``lap = diag(adj 1) − adj``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "bump",
    "bump_adjacency",
    "distances",
    "edge_vector",
    "erdos_renyi",
    "is_connected",
    "laplacian",
    "pairwise",
    "proximity_adjacency",
    "sample_formation_signals",
    "sigma_norm",
    "to_adjacency",
]

F64 = NDArray[np.float64]


def pairwise(pos: F64) -> tuple[F64, F64]:
    """Relative positions and distances of all pairs.

    Args:
        pos: (n, 2) positions.

    Returns:
        ``diff`` (n, n, 2) with ``diff[i, j] = pos[j] − pos[i]`` and ``dist`` (n, n) its norms.
    """
    diff = pos[None, :, :] - pos[:, None, :]
    dist = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
    return diff, dist


def distances(pos: F64) -> F64:
    """(n, n) pairwise Euclidean distances of (n, 2) positions (no (n, n, 2) temporary)."""
    x, y = pos[:, 0], pos[:, 1]
    dx = x[None, :] - x[:, None]
    dy = y[None, :] - y[:, None]
    return np.sqrt(dx * dx + dy * dy)


def sigma_norm(z_norm: F64 | float, epsilon: float) -> F64:
    """σ-norm of vectors given their Euclidean norms: ``(sqrt(1 + ε‖z‖²) − 1) / ε``.

    Args:
        z_norm: Euclidean norms (any shape), in metres.
        epsilon: ε > 0.

    Returns:
        Array of the same shape.
    """
    z = np.asarray(z_norm, dtype=np.float64)
    return (np.sqrt(1.0 + epsilon * z * z) - 1.0) / epsilon


# Taylor coefficients of sin(x) / x in x² up to x¹⁶: on |x| <= π/2 the first omitted term is
# (π/2)¹⁹ / 19! < 5e-14, so the bump below is within 3e-14 of the cosine form.
_POLY_MIN_SIZE = 2048
_SIN_COEFFS = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(8, -1, -1))


def bump(s: F64, h: float) -> F64:
    """Bump function ρ_h: 1 on [0, h), ``(1 + cos(π (s − h)/(1 − h)))/2`` on [h, 1], else 0.

    On arrays of 2048 or more entries the roll-off is evaluated as ``(1 − sin(π (t − ½)))/2``
    with a degree-17 odd polynomial for the sine (absolute error < 3e-14, about 2× cheaper than
    ``np.cos`` here); the plateau (exactly 1) and the zero region (exactly 0) are exact.

    Args:
        s: Arguments (any shape).
        h: Plateau end, in [0, 1).

    Returns:
        Values in [0, 1], same shape as ``s``.
    """
    s = np.asarray(s, dtype=np.float64)
    t = (s - h) * (1.0 / (1.0 - h))
    x = np.minimum(np.maximum(t, 0.0), 1.0)
    if x.size < _POLY_MIN_SIZE:  # small arrays: fewer array passes beat a cheaper cosine
        out = 0.5 + 0.5 * np.cos(np.pi * x)
    else:
        x -= 0.5
        x *= np.pi  # x in [−π/2, π/2]; ρ = (1 − sin x) / 2
        x2 = x * x
        poly = np.full_like(x2, _SIN_COEFFS[0])
        for c in _SIN_COEFFS[1:]:
            poly *= x2
            poly += c
        poly *= x
        out = np.minimum(0.5 - 0.5 * poly, 1.0)
    out = np.where(t <= 0.0, 1.0, out)  # the plateau, exactly
    out[(t >= 1.0) | (s < 0.0)] = 0.0  # beyond the roll-off (and invalid s), exactly
    return out


def bump_adjacency(
    dist: F64, comm_radius: float, h: float, epsilon: float, *, sdist: F64 | None = None
) -> F64:
    """Olfati-Saber weights ``a_ij = ρ_h(‖q_j − q_i‖_σ / ‖r‖_σ)``, zero diagonal.

    The weight is 1 up to the plateau, rolls off as a cosine and is 0 at ``comm_radius`` and
    beyond, so its support is the proximity graph of radius ``comm_radius``.

    Args:
        dist: (n, n) pairwise distances, in metres.
        comm_radius: r, in metres.
        h: Bump plateau parameter.
        epsilon: σ-norm ε.
        sdist: Optional precomputed ``sigma_norm(dist, epsilon)`` (shared with the controller).

    Returns:
        (n, n) float64 weighted adjacency in [0, 1].
    """
    sdist = sigma_norm(dist, epsilon) if sdist is None else sdist
    adj = bump(sdist * (1.0 / float(sigma_norm(comm_radius, epsilon))), h)
    adj[dist >= comm_radius] = 0.0
    np.fill_diagonal(adj, 0.0)
    return adj


def proximity_adjacency(pos: F64, radius: float) -> F64:
    """Binary disc graph: ``adj_ij = 1`` iff ``0 < ‖pos_j − pos_i‖ < radius`` and i ≠ j.

    Args:
        pos: (n, 2) positions, in metres.
        radius: Communication radius, in metres.

    Returns:
        (n, n) float64 binary adjacency.
    """
    _, dist = pairwise(pos)
    adj = (dist < radius).astype(np.float64)
    np.fill_diagonal(adj, 0.0)
    return adj


def laplacian(adj: F64) -> F64:
    """Graph Laplacian ``diag(adj 1) − adj`` of an (n, n) adjacency."""
    return np.diag(adj.sum(axis=1)) - adj


def is_connected(adj: F64) -> bool:
    """Whether the graph with support ``adj > 0`` is connected (breadth-first search)."""
    n = adj.shape[0]
    seen = np.zeros(n, dtype=bool)
    seen[0] = True
    frontier = seen.copy()
    while frontier.any():
        frontier = (adj[frontier] > 0).any(axis=0) & ~seen
        seen |= frontier
    return bool(seen.all())


def edge_vector(adj: F64) -> F64:
    """Upper-triangle half-vectorisation ``w = vech(adj)``, shape (n (n − 1) / 2,)."""
    rows, cols = np.triu_indices(adj.shape[0], k=1)
    return adj[rows, cols].copy()


def to_adjacency(w: F64, n: int) -> F64:
    """Inverse of :func:`edge_vector`: a symmetric (n, n) adjacency with zero diagonal."""
    adj = np.zeros((n, n), dtype=np.float64)
    rows, cols = np.triu_indices(n, k=1)
    adj[rows, cols] = w
    adj[cols, rows] = w
    return adj


def erdos_renyi(n: int, p: float, rng: np.random.Generator) -> F64:
    """Erdős–Rényi graph G(n, p): each pair i < j is an edge with probability p.

    Args:
        n: Number of nodes (>= 2).
        p: Edge probability in [0, 1].
        rng: The generator that draws the edges.

    Returns:
        (n, n) float64 binary symmetric adjacency with zero diagonal.
    """
    if not isinstance(n, int | np.integer) or n < 2:
        raise ValueError(f"n must be an int >= 2, got {n!r}")
    if not 0.0 <= float(p) <= 1.0:
        raise ValueError(f"p must be in [0, 1], got {p!r}")
    n_pairs = int(n) * (int(n) - 1) // 2
    w = (rng.random(n_pairs) < p).astype(np.float64)
    return to_adjacency(w, int(n))


def sample_formation_signals(
    adj: F64, n_samples: int, *, sigma: float = 0.1, rng: np.random.Generator
) -> F64:
    """The paper's formation signals: per axis ``x ~ N(0, L⁺ + σ I)``, i.i.d. over samples.

    Args:
        adj: (n, n) symmetric non-negative adjacency.
        n_samples: d, the number of samples (time steps) per robot.
        sigma: σ >= 0, the isotropic variance added to the Laplacian pseudo-inverse.
        rng: The generator that draws the samples.

    Returns:
        (n, n_samples, 2) float64 positions (robot, sample, axis).
    """
    adj = np.asarray(adj, dtype=np.float64)
    if adj.ndim != 2 or adj.shape[0] != adj.shape[1]:
        raise ValueError(f"adj must be a square (n, n) array, got shape {adj.shape}")
    if not np.allclose(adj, adj.T) or (adj < 0).any():
        raise ValueError("adj must be symmetric and non-negative")
    if not isinstance(n_samples, int | np.integer) or n_samples < 1:
        raise ValueError(f"n_samples must be an int >= 1, got {n_samples!r}")
    if not np.isfinite(sigma) or sigma < 0:
        raise ValueError(f"sigma must be a finite float >= 0, got {sigma!r}")
    n = adj.shape[0]
    cov = np.linalg.pinv(laplacian(adj), hermitian=True) + sigma * np.eye(n)
    evals, evecs = np.linalg.eigh(cov)
    root = evecs * np.sqrt(np.clip(evals, 0.0, None))  # cov = root @ root.T
    z = rng.standard_normal((n, int(n_samples) * 2))
    return (root @ z).reshape(n, int(n_samples), 2)
