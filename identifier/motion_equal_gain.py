"""The equal-gain posterior: the joint reciprocal fit with every edge sharing one gain.

Many controllers weight every link alike: a formation controller's stiffness k_p, a consensus
step ε, a spring network's k. In the joint model of :mod:`identifier.motion_reciprocal`
(``target_i(t) = Σ_j c_ij x_j(t) + b_i vel_i(t) + o_i``, ``C = Cᵀ``) that is ``c_ij = k z_ij``
for j ≠ i with z_ij ∈ {0, 1}: each pair is either an edge of the window's gain k or nothing.
Under that prior, with an edge rate p, the posterior probability of each edge is the
Bayes-optimal ranking; the unconstrained and attractive fits, which let every coefficient take
any value, spend their evidence estimating n(n − 1)/2 gains instead of one.

Computed by mean-field variational EM on the exact Gaussian likelihood of the fit (its
quadratic form in the unique coefficients, never formed: each sweep applies it in O(n³)):
q_ij ≈ P(z_ij = 1 | window), the own coefficients c_ii at their conditional optimum, and the
window's k and p re-estimated every sweep. Started from the attractive fit: k at the upper
centre of its coefficients' two-means split, q = σ(t − 2) × clamp(c / k, 0, 1).
Fixed statistic: no parameters, no gradient.

Measured (FormationEnv n = 50, 3 windows per p, /tmp scratch then ``swarmgraph evaluate``):
AUROC 0.80 / 0.75 / 0.69 at p = 0.1 / 0.2 / 0.4 with 250 steps against the attractive fit's
0.71 / 0.67 / 0.65; with 2000 steps at p = 0.4, 0.941 against a Gibbs sampler of the exact
posterior (known k and p) at 0.941.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from identifier.edges import offdiag_mask
from identifier.motion_attractive import attractive_fit
from identifier.motion_reciprocal import Systems

__all__ = ["EqualGain", "equal_gain_fit", "equal_gain_posterior"]


@dataclass(frozen=True)
class EqualGain:
    """The equal-gain posterior of one batch of windows.

    Attributes:
        logit: (B, n, n) symmetric log-odds of each pair being an edge (0 on the diagonal).
        prob: (B, n, n) the mean-field edge probabilities σ(logit) (0 on the diagonal).
        gain: (B,) the window's shared gain k, in (target units) per (position unit).
        rate: (B,) the window's edge rate p (fraction of pairs).
    """

    logit: torch.Tensor
    prob: torch.Tensor
    gain: torch.Tensor
    rate: torch.Tensor


def _hessian(c: torch.Tensor, sys: Systems) -> torch.Tensor:
    """The fit's quadratic form (over σ², in unique coordinates) applied to symmetric (B, n, n)
    coefficients: ``R + Rᵀ`` off the diagonal and ``R_ii`` on it, where row i of R is robot i's
    Gram matrix ``K − ũ_i ũ_iᵀ`` applied to row i of ``c``."""
    r = c @ sys.gram
    if sys.u_tilde is not None:
        r = r - (c * sys.u_tilde).sum(-1, keepdim=True) * sys.u_tilde
    diag = torch.diagonal(r, dim1=1, dim2=2)
    return r + r.transpose(1, 2) - torch.diag_embed(diag)


def _pair_curvature(sys: Systems) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, n, n) the quadratic form's diagonal for each pair (i, j), i ≠ j (0 on the diagonal),
    and (B, n) its diagonal for each own coefficient c_ii."""
    k_diag = torch.diagonal(sys.gram, dim1=1, dim2=2)
    pair = k_diag.unsqueeze(1) + k_diag.unsqueeze(2)
    own = k_diag
    if sys.u_tilde is not None:
        sq = sys.u_tilde.pow(2)
        pair = pair - sq - sq.transpose(1, 2)
        own = own - torch.diagonal(sq, dim1=1, dim2=2)
    eye = torch.eye(pair.shape[1], dtype=pair.dtype, device=pair.device)
    # floored at 1e-9 of the largest position variance: a robot whose position its own
    # velocity explains (a straight run) leaves ~0 curvature, which rounding can make negative
    floor = (1e-9 * k_diag.amax(-1, keepdim=True)).clamp_min(torch.finfo(pair.dtype).tiny)
    return torch.maximum(pair, floor.unsqueeze(-1)) * (1 - eye), torch.maximum(own, floor)


def equal_gain_posterior(
    x: torch.Tensor, *, ridge: float = 1e-10, first_order: bool = False, sweeps: int = 50
) -> EqualGain:
    """The equal-gain edge posterior of (B, n, d, s) position windows (any units and frame
    spacing, d >= 3; float64 advised): the joint reciprocal fit and its attractive solve
    (:func:`identifier.motion_attractive.attractive_fit`, ``ridge`` and ``first_order`` as
    there), then :func:`equal_gain_fit`."""
    attractive, free, systems = attractive_fit(x, ridge=ridge, first_order=first_order)
    return equal_gain_fit(free.coef, systems, attractive.coef, attractive.tstat, sweeps=sweeps)


def equal_gain_fit(
    free_coef: torch.Tensor,
    sys: Systems,
    start_coef: torch.Tensor,
    start_t: torch.Tensor,
    *,
    sweeps: int = 50,
    damping: float = 0.5,
) -> EqualGain:
    """Mean-field edge posterior of the joint fit under one shared gain.

    Args:
        free_coef: (B, n, n) the unconstrained reciprocal coefficients (their diagonal starts
            the own coefficients).
        sys: the fit's normal equations and pooled residual variance
            (:func:`identifier.motion_reciprocal.reciprocal_fit`).
        start_coef: (B, n, n) coefficients to start from (the attractive fit's, >= 0 off the
            diagonal): the gain starts at the larger of their two 1-D means (edges ≈ k,
            non-edges ≈ 0).
        start_t: (B, n, n) their t-statistics: q starts at σ(t − 2) × clamp(c / k, 0, 1).
        sweeps: damped parallel mean-field sweeps (measured on formation windows: AUROC within
            0.002 of 800 sweeps from 25 on).
        damping: weight of each sweep's new probabilities, in (0, 1].

    Returns:
        An :class:`EqualGain`.

    Raises:
        ValueError: a bad sweep count or damping.
        FloatingPointError: non-finite log-odds.
    """
    _check_settings(sweeps, damping)
    n = free_coef.shape[1]
    off = offdiag_mask(n, dtype=free_coef.dtype, device=free_coef.device)
    pairs = n * (n - 1)
    s2 = sys.sigma2.view(-1, 1, 1)
    h = (sys.rhs + sys.rhs.transpose(1, 2)) * off + torch.diag_embed(
        torch.diagonal(sys.rhs, dim1=1, dim2=2)
    )  # the linear term in unique coordinates (both equations of a pair, one of an own term)
    m_pair, m_own = _pair_curvature(sys)
    own = torch.diagonal(free_coef, dim1=1, dim2=2).clone()
    q, gain, bounds = _start(free_coef, start_coef * off, start_t)
    # the form's images of the edges and of the own terms, kept apart: two applications a sweep
    hq, hd = _hessian(q, sys), _hessian(torch.diag_embed(own), sys)
    logit = torch.zeros_like(q)
    for _ in range(sweeps):
        rate = (q.sum((1, 2)) / pairs).clamp(1.0 / pairs, 1.0 - 1.0 / pairs).view(-1, 1, 1)
        # the own coefficients at their optimum given the edges (each sits in one equation)
        own = own - torch.diagonal(gain * hq + hd - h, dim1=1, dim2=2) / m_own
        hd = _hessian(torch.diag_embed(own), sys)
        # log-odds of z_ij = 1 against 0, the other pairs at their means
        without = gain * hq + hd - h - m_pair * gain * q
        logit = torch.log(rate / (1 - rate)) - gain * (without + 0.5 * gain * m_pair) / s2
        logit = 0.5 * (logit + logit.transpose(1, 2)) * off  # symmetric, not only to rounding
        q = (1 - damping) * q + damping * torch.sigmoid(logit) * off
        hq = _hessian(q, sys)
        gain = _gain(q, hq, hd, h, m_pair, bounds)
    if not bool(torch.isfinite(logit).all()):
        raise FloatingPointError("equal_gain_fit produced non-finite log-odds")
    return EqualGain(logit, torch.sigmoid(logit) * off, gain.view(-1), q.sum((1, 2)) / pairs)


def _check_settings(sweeps: object, damping: object) -> None:
    if isinstance(sweeps, bool) or not (isinstance(sweeps, int) and sweeps >= 1):
        raise ValueError(f"sweeps must be an int >= 1, got {sweeps!r}")
    if not (isinstance(damping, int | float) and 0 < damping <= 1):
        raise ValueError(f"damping must be in (0, 1], got {damping!r}")


def _start(
    free_coef: torch.Tensor, coef: torch.Tensor, tstat: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
    """The first edge probabilities (B, n, n), gain (B, 1, 1) and the gain's bounds from the
    attractive fit's off-diagonal coefficients and t-statistics."""
    # the gain stays within [1e-3, 2] x the largest unconstrained pair coefficient: where the
    # window leaves the likelihood flat along q (fewer equations than coefficients, noise-free)
    # its maximiser runs off to 0 or to overflow
    off = offdiag_mask(coef.shape[1], dtype=coef.dtype, device=coef.device)
    tiny = torch.finfo(coef.dtype).tiny
    top = (free_coef.abs() * off).amax((1, 2), keepdim=True)
    bounds = (1e-3 * top, 2.0 * top)
    gain = torch.minimum(torch.maximum(_two_means(coef), bounds[0]), bounds[1]).clamp_min(tiny)
    # evidence (t) and size relative to the gain: on a noise-free window every positive
    # coefficient has a huge t, and σ(t − 2) alone started (and kept) the fit near the full graph
    q = torch.sigmoid(tstat - 2.0) * (coef / gain).clamp(0.0, 1.0) * off
    return q, gain, bounds


def _two_means(coef: torch.Tensor, rounds: int = 20) -> torch.Tensor:
    """(B, 1, 1) the upper centre of a two-means split of the non-negative pair coefficients
    (B, n, n) into ~0 and ~k: from the largest, the mean of those above half the centre."""
    k = coef.amax((1, 2), keepdim=True)
    for _ in range(rounds):
        edge = (coef > 0.5 * k).to(coef.dtype)
        k = (coef * edge).sum((1, 2), keepdim=True) / edge.sum((1, 2), keepdim=True).clamp_min(1)
    return k


def _gain(
    q: torch.Tensor,
    hq: torch.Tensor,
    hd: torch.Tensor,
    h: torch.Tensor,
    m_pair: torch.Tensor,
    bounds: tuple[torch.Tensor, torch.Tensor],
) -> torch.Tensor:
    """(B, 1, 1) the gain k maximising the expected likelihood given the edge probabilities
    q and the own coefficients (the form's images ``hq`` of q and ``hd`` of the own
    coefficients), within ``bounds`` ((B, 1, 1) each)."""
    tiny = torch.finfo(q.dtype).tiny
    num = ((h - hd) * q).sum((1, 2))
    den = (hq * q).sum((1, 2)) + (m_pair * q * (1 - q)).sum((1, 2))
    gain = num / den.clamp_min(tiny)
    low, high = bounds
    return torch.minimum(torch.maximum(gain.view(-1, 1, 1), low), high).clamp_min(tiny)
