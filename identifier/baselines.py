"""Baselines: trajectories (n, d, s) or (B, n, d, s) -> weighted adjacency (n, n) / (B, n, n).

All are pure torch, deterministic, and return symmetric, non-negative, zero-diagonal graphs.
"""

from __future__ import annotations

import math

import torch

from identifier import motion
from identifier.baselines_common import _batched, _coupling_scores, _out
from identifier.baselines_joint import attractive_regression as attractive_regression
from identifier.baselines_joint import equal_gain_posterior as equal_gain_posterior
from identifier.baselines_joint import reciprocal_regression as reciprocal_regression
from identifier.edges import pairwise_sq_dists
from identifier.precision import normalized_scores
from identifier.precision import spectral_precision as _precision_scores
from identifier.solver import solve_graph


def mean_sq_dists(traj: torch.Tensor) -> torch.Tensor:
    """(B, n, d, s) -> (B, n, n) squared distances averaged over the d time steps."""
    return pairwise_sq_dists(traj) / traj.shape[2]


def paper_baseline(
    traj: torch.Tensor, alpha: float = 0.1, beta: float = 1e-5, *, iterations: int = 2000
) -> torch.Tensor:
    """The paper's baseline: Algorithm 1 with fixed α, β on the raw states, once per state
    dimension (Y from that dimension's time series), the s graphs averaged.

    Defaults are the paper's flocking values (α = 0.1, β = 1e-5); formation uses 0.2, 1e-4.
    """
    x, squeeze = _batched(traj)
    graphs = [
        solve_graph(mean_sq_dists(x[..., k : k + 1]), alpha, beta, iterations=iterations)
        for k in range(x.shape[-1])
    ]
    return _out(torch.stack(graphs).mean(0), squeeze)


def kalofolias_theta(dist: torch.Tensor, avg_degree: float) -> torch.Tensor:
    """Kalofolias & Perraudin (2019) sparsity scale θ for a target average degree k.

    Per node, with its sorted distances z_1 ≤ z_2 ≤ … and b_k = Σ_{j≤k} z_j, the model with
    (α, β) = (1, 1) on θZ gives node i exactly k neighbours for θ between
    ``1/√(k z_{k+1}² − b_k z_{k+1})`` and ``1/√(k z_k² − b_k z_k)``; θ is the mean over nodes of
    the geometric mean of the two bounds.

    Args:
        dist: (B, n, n) squared distances.
        avg_degree: target number of neighbours per node, 1 ≤ k ≤ n − 2.

    Returns:
        (B,) θ.
    """
    n = dist.shape[-1]
    k = round(avg_degree)
    if not 1 <= k <= n - 2:
        raise ValueError(f"avg_degree must be in [1, n - 2] = [1, {n - 2}], got {avg_degree}")
    inf = torch.full((n,), float("inf"), dtype=dist.dtype, device=dist.device)
    z = torch.sort(dist + torch.diag_embed(inf), dim=-1).values[..., : n - 1]
    b_k = z[..., :k].sum(-1)
    z_k, z_k1 = z[..., k - 1], z[..., k]
    tiny = torch.finfo(dist.dtype).tiny
    upper = 1.0 / torch.sqrt((k * z_k * z_k - b_k * z_k).clamp_min(tiny))
    lower = 1.0 / torch.sqrt((k * z_k1 * z_k1 - b_k * z_k1).clamp_min(tiny))
    upper = torch.minimum(upper, 1e3 * lower)  # all k nearest tied: bound is infinite
    return torch.sqrt(lower * upper).mean(-1)


def kalofolias(
    traj: torch.Tensor, avg_degree: float = 5.0, *, iterations: int = 2000
) -> torch.Tensor:
    """Kalofolias with the closed-form θ of :func:`kalofolias_theta`: solve (1, 1, θZ).

    Z is the mean (over the window) squared distance between raw trajectories.
    """
    x, squeeze = _batched(traj)
    dist = mean_sq_dists(x)
    theta = kalofolias_theta(dist, avg_degree)
    adj = solve_graph(dist * theta.view(-1, 1, 1), 1.0, 1.0, iterations=iterations)
    return _out(adj, squeeze)


def distance_threshold(traj: torch.Tensor, radius: float = 1.2) -> torch.Tensor:
    """1 where the window-mean Euclidean distance between two robots is ≤ radius (metres)."""
    if not radius > 0:
        raise ValueError(f"radius must be > 0, got {radius}")
    x, squeeze = _batched(traj)
    dist = torch.linalg.vector_norm(x.unsqueeze(2) - x.unsqueeze(1), dim=-1).mean(-1)
    return _out((dist <= radius).to(x.dtype), squeeze)


def partial_correlation(traj: torch.Tensor, ridge: float = 1e-3) -> torch.Tensor:
    """|partial correlation| between nodes, from the inverse of the ridge-regularised sample
    covariance ``C + ridge·mean(diag C)·I`` (short windows make C singular).

    Samples are the d·s (time step, dimension) pairs, each node's series centred per dimension.
    """
    if not ridge > 0:
        raise ValueError(f"ridge must be > 0, got {ridge}")
    x, squeeze = _batched(traj)
    x = x - x.mean(dim=2, keepdim=True)
    flat = x.flatten(start_dim=2)  # (B, n, d*s)
    cov = flat @ flat.transpose(1, 2) / flat.shape[-1]
    eye = torch.eye(cov.shape[-1], dtype=cov.dtype, device=cov.device)
    scale = torch.diagonal(cov, dim1=1, dim2=2).mean(-1).clamp_min(1e-12).view(-1, 1, 1)
    prec = torch.linalg.inv(cov + ridge * scale * eye)
    diag = torch.diagonal(prec, dim1=1, dim2=2).clamp_min(torch.finfo(x.dtype).tiny)
    pcorr = -prec / torch.sqrt(diag.unsqueeze(2) * diag.unsqueeze(1))
    return _out(pcorr.abs(), squeeze)


def var1_least_squares(traj: torch.Tensor, ridge: float = 1e-3) -> torch.Tensor:
    """Linear Granger: ridge least squares of ``x(t+1) − x(t) = A x(t)`` (A shared by the state
    dimensions); the graph is ``(|A| + |Aᵀ|)/2``."""
    if not ridge >= 0:
        raise ValueError(f"ridge must be >= 0, got {ridge}")
    x, squeeze = _batched(traj)
    if x.shape[2] < 2:
        raise ValueError(f"traj needs at least 2 time steps, got d = {x.shape[2]}")
    x = x - x.mean(dim=1, keepdim=True)
    past = x[:, :, :-1].flatten(start_dim=2)  # (B, n, (d-1)s)
    inc = (x[:, :, 1:] - x[:, :, :-1]).flatten(start_dim=2)
    n = x.shape[1]
    gram = past @ past.transpose(1, 2)
    reg = ridge * (torch.diagonal(gram, dim1=1, dim2=2).mean(-1) + 1e-12).view(-1, 1, 1)
    eye = torch.eye(n, dtype=x.dtype, device=x.device)
    a_mat = torch.linalg.solve(gram + reg * eye, past @ inc.transpose(1, 2)).transpose(1, 2)
    return _out(a_mat.abs(), squeeze)


def neg_mean_distance(traj: torch.Tensor) -> torch.Tensor:
    """Rank pairs by their window-mean distance: ``exp(−mean_t ‖x_i − x_j‖)`` (in (0, 1]).

    Parameter-free; it is the proximity baseline of the flocking protocol (where the true
    weights fall with distance) and what a model that only reads positions is compared with.
    """
    x, squeeze = _batched(traj)
    dist = torch.linalg.vector_norm(x.unsqueeze(2) - x.unsqueeze(1), dim=-1).mean(-1)
    return _out(torch.exp(-dist), squeeze)


def acceleration_regression(
    traj: torch.Tensor,
    ridge: float = 1e-6,
    *,
    signed: bool = True,
    first_order: bool = False,
) -> torch.Tensor:
    """Influence of j on i from a least squares of accelerations (second differences).

    Each robot's acceleration is regressed on every robot's position and its own velocity
    (first differences; :func:`identifier.motion.acceleration_regression`); the influence score
    is the symmetrised coefficient ``c_ij + c_ji`` (``signed``: attraction counts as an edge,
    the consensus and spring laws) or ``|c_ij| + |c_ji|`` (any sign), normalised by the mean of
    the ⌈n/2⌉ strongest pairs. ``first_order`` regresses velocities on positions instead (the
    first-order consensus law). Unit-free and frame-spacing-free: scaling the positions or
    keeping every k-th frame rescales all coefficients alike.

    Args:
        traj: (n, d, s) or (B, n, d, s) positions, d >= 3.
        ridge: Tikhonov weight on the normalised normal equations.
        signed: keep the coefficients' sign (else absolute values).
        first_order: velocities instead of accelerations as the regression target.

    Returns:
        (n, n) or (B, n, n) non-negative scores, symmetric, zero diagonal.
    """
    if not ridge >= 0:
        raise ValueError(f"ridge must be >= 0, got {ridge}")
    x, squeeze = _batched(traj)
    fit = motion.velocity_regression if first_order else motion.acceleration_regression
    coef = fit(x, ridge=ridge).coef
    pair = coef + coef.transpose(1, 2) if signed else coef.abs() + coef.abs().transpose(1, 2)
    return _coupling_scores(pair, squeeze)


def spectral_precision(traj: torch.Tensor, threshold: float | None = None) -> torch.Tensor:
    """The parameter-free spectral-precision block alone (:mod:`identifier.precision`).

    Scores: the precision of the robot-centred covariance with the σ-modes of extra connected
    components removed, normalised per window (edges of a binary graph near 1). With
    ``threshold`` the scores are cut into a 0/1 graph (``score > threshold``).

    Args:
        traj: (n, d, s) or (B, n, d, s) trajectories (positions, formation errors, signals).
        threshold: optional cut of the normalised scores (e.g. 0.5).

    Returns:
        (n, n) or (B, n, n) non-negative, symmetric, zero-diagonal scores (or 0/1 graph).
    """
    if threshold is not None and not math.isfinite(threshold):
        raise ValueError(f"threshold must be a finite float, got {threshold!r}")
    x, squeeze = _batched(traj)
    scores = normalized_scores(_precision_scores(x)).to(x.dtype).clamp_min(0.0)
    if threshold is not None:
        scores = (scores > threshold).to(x.dtype)
    return _out(scores, squeeze)


def partial_correlation_centred(traj: torch.Tensor) -> torch.Tensor:
    """|partial correlation| of the robot-centred signals, from the pseudo-inverse covariance.

    With x ~ N(0, L⁺ + σI) the constant mode has variance σ only, so the plain inverse of the
    covariance carries a 1/(nσ) constant in every entry (:func:`partial_correlation` then ranks
    pairs nearly at random); centring across robots and a pseudo-inverse give exactly
    ``L(I + σL)⁻¹``, the strongest linear-Gaussian statistic for this sampler. Parameter-free.
    """
    x, squeeze = _batched(traj)
    x = x - x.mean(dim=1, keepdim=True)
    x = x - x.mean(dim=2, keepdim=True)
    flat = x.flatten(start_dim=2)
    cov = flat @ flat.transpose(1, 2) / flat.shape[-1]
    prec = torch.linalg.pinv(cov, hermitian=True, rtol=1e-6)
    diag = torch.diagonal(prec, dim1=1, dim2=2).clamp_min(torch.finfo(prec.dtype).tiny)
    pcorr = (-prec / torch.sqrt(diag.unsqueeze(2) * diag.unsqueeze(1))).abs()
    return _out(pcorr, squeeze)
