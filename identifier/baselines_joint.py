"""Joint-regression baselines: every robot's equation solved together with c_ij = c_ji.

Re-exported by :mod:`identifier.baselines`; same conventions (trajectories (n, d, s) or
(B, n, d, s) -> symmetric, non-negative, zero-diagonal (n, n) / (B, n, n) scores).
"""

from __future__ import annotations

import torch

from identifier import motion_attractive, motion_equal_gain, motion_reciprocal
from identifier.baselines_common import _batched, _coupling_scores
from identifier.edges import offdiag_mask


def reciprocal_regression(
    traj: torch.Tensor,
    ridge: float = 1e-10,
    *,
    signed: bool = True,
    first_order: bool = False,
) -> torch.Tensor:
    """Influence of j on i with every robot's equation solved jointly and ``c_ij = c_ji``.

    The reciprocal counterpart of :func:`acceleration_regression`
    (:func:`identifier.motion_reciprocal.reciprocal_regression`): one coefficient per pair,
    shared by robot i's and robot j's equations, so short or slow windows that leave each
    robot's own equation underdetermined can still pin the graph down. Scores: the coefficient
    (``signed``: attraction counts as an edge) or its absolute value, normalised by the mean
    of the ⌈n/2⌉ strongest pairs.

    Args:
        traj: (n, d, s) or (B, n, d, s) positions, d >= 3 (float64 advised).
        ridge: Tikhonov weight on the normalised joint normal equations.
        signed: keep the coefficients' sign (else absolute values).
        first_order: the next step instead of the acceleration as the target.

    Returns:
        (n, n) or (B, n, n) non-negative scores, symmetric, zero diagonal.
    """
    x, squeeze = _batched(traj)  # the regression refuses a negative ridge itself
    coef = motion_reciprocal.reciprocal_regression(x, ridge=ridge, first_order=first_order).coef
    return _coupling_scores(coef if signed else coef.abs(), squeeze)


def attractive_regression(
    traj: torch.Tensor, ridge: float = 1e-10, *, first_order: bool = False
) -> torch.Tensor:
    """Influence of j on i from the joint solve with ``c_ij = c_ji >= 0`` (attraction only).

    :func:`identifier.motion_attractive.attractive_regression`: the reciprocal regression
    under the sign every attractive law obeys (formation springs, consensus, spring networks).
    Scores: the coefficient, normalised by the mean of the ⌈n/2⌉ strongest pairs (non-edges
    mostly exactly 0).

    Args:
        traj: (n, d, s) or (B, n, d, s) positions, d >= 3 (float64 advised).
        ridge: Tikhonov weight on the normalised joint normal equations.
        first_order: the next step instead of the acceleration as the target.

    Returns:
        (n, n) or (B, n, n) non-negative scores, symmetric, zero diagonal.
    """
    x, squeeze = _batched(traj)
    coef = motion_attractive.attractive_regression(x, ridge=ridge, first_order=first_order).coef
    return _coupling_scores(coef, squeeze)


def equal_gain_posterior(
    traj: torch.Tensor, ridge: float = 1e-10, *, first_order: bool = False
) -> torch.Tensor:
    """Edges of the joint reciprocal fit under one gain shared by every edge.

    :func:`identifier.motion_equal_gain.equal_gain_posterior`: the mean-field posterior of each
    pair being an edge when every edge has the window's gain k (formation stiffness, consensus
    step, spring constant) and the rest none. Scores: the log-odds shifted to start at 0 and
    normalised by the mean of the ⌈n/2⌉ strongest pairs (the log-odds rank pairs that the
    probabilities would tie at 0 or 1).

    Args:
        traj: (n, d, s) or (B, n, d, s) positions, d >= 3 (float64 advised).
        ridge: Tikhonov weight of the joint fit it starts from.
        first_order: the next step instead of the acceleration as the target.

    Returns:
        (n, n) or (B, n, n) non-negative scores, symmetric, zero diagonal.
    """
    x, squeeze = _batched(traj)
    logit = motion_equal_gain.equal_gain_posterior(x, ridge=ridge, first_order=first_order).logit
    off = offdiag_mask(logit.shape[-1], dtype=logit.dtype, device=logit.device)
    low = torch.where(off > 0, logit, torch.inf).amin((1, 2), keepdim=True)  # lowest pair
    return _coupling_scores(logit - low, squeeze)
