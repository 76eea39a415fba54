"""Attractive reciprocal regressions: the joint solve of :mod:`identifier.motion_reciprocal`
with every pair coefficient constrained to ``c_ij = c_ji >= 0``.

The laws this project meets couple robots by attraction: formation springs pull robot i towards
its neighbours' slots, a consensus law towards their states, a spring network towards each
other. In the model ``target_i(t) = Σ_j c_ij x_j(t) + b_i vel_i(t) + o_i`` that is c_ij ≥ 0 for
j ≠ i (the own coefficient c_ii, b_i and the intercepts stay free). A non-edge's unconstrained
estimate is zero plus noise, half the time negative; clipping the estimates one by one would
keep their noise, but fitting under the constraint lets the other coefficients absorb what a
clipped one no longer explains. On short windows that is worth far more than the constraint's
bias: physical formation n = 50, 500 steps, AUROC 0.68–0.72 → 0.74–0.86 (docs/results.md).

Solved by accelerated projected gradient (FISTA with adaptive restart) on the same normal
equations, O(n³) per iteration, warm-started from the unconstrained solution clipped. Scores:
the constrained coefficient over the unconstrained one's standard error (unit-free). Fixed
statistic: no parameters, no gradient.
"""

from __future__ import annotations

import torch

from identifier.motion import Regression
from identifier.motion_reciprocal import reciprocal_fit

__all__ = ["attractive_fit", "attractive_regression"]


def _gradient(
    coef: torch.Tensor, gram: torch.Tensor, rhs: torch.Tensor, u_tilde: torch.Tensor | None
) -> torch.Tensor:
    """Gradient of ``Σ_i ½ c_iᵀ (K − ũ_i ũ_iᵀ) c_i − h_iᵀ c_i`` over symmetric C: row i's
    gradient g_i, folded onto the unique coefficients (``g + gᵀ`` off the diagonal)."""
    g = coef @ gram - rhs
    if u_tilde is not None:
        g = g - (coef * u_tilde).sum(-1, keepdim=True) * u_tilde
    return g + g.transpose(1, 2) - torch.diag_embed(torch.diagonal(g, dim1=1, dim2=2))


def _fista(
    *,
    project_start: torch.Tensor,
    gram: torch.Tensor,
    rhs: torch.Tensor,
    u_tilde: torch.Tensor | None,
    iterations: int,
    tol: float,
) -> torch.Tensor:
    """Projected FISTA with adaptive restart from ``project_start`` (B, n, n), projected;
    normalised normal equations. Returns the (B, n, n) constrained coefficients."""
    eye = torch.eye(gram.shape[1], dtype=gram.dtype, device=gram.device)
    step = 0.5 / torch.linalg.eigvalsh(gram)[:, -1].view(-1, 1, 1)  # 1 / Lipschitz
    off = eye == 0

    def project(c: torch.Tensor) -> torch.Tensor:
        return torch.where(off, c.clamp_min(0.0), c)

    coef = project(project_start)
    ahead, momentum = coef, torch.ones_like(step)
    for it in range(iterations):
        new = project(ahead - step * _gradient(ahead, gram, rhs, u_tilde))
        nxt = 0.5 * (1.0 + torch.sqrt(1.0 + 4.0 * momentum * momentum))
        # adaptive restart: where the momentum points uphill, drop it (a plain step next)
        uphill = ((ahead - new) * (new - coef)).sum((1, 2), keepdim=True) > 0
        push = torch.where(uphill, torch.zeros_like(nxt), (momentum - 1.0) / nxt)
        nxt = torch.where(uphill, torch.ones_like(nxt), nxt)
        ahead = new + push * (new - coef)
        moved, coef, momentum = (new - coef).abs().amax((1, 2)), new, nxt
        if it % 25 == 24 and bool((moved <= tol * coef.abs().amax((1, 2))).all()):
            break
    return coef


def attractive_regression(
    x: torch.Tensor,
    *,
    ridge: float = 1e-10,
    first_order: bool = False,
    iterations: int = 5000,
    tol: float = 1e-9,
) -> Regression:
    """All robots' motion equations solved jointly with ``c_ij = c_ji >= 0`` off the diagonal.

    Args:
        x: (B, n, d, s) positions (any units, any frame spacing), d >= 3; float64 advised.
        ridge: Tikhonov weight relative to the mean diagonal of the positions' Gram matrix.
        first_order: the next step ``x(t+1) − x(t)`` as the target (consensus laws).
        iterations: most projected-gradient steps; slow, noise-free windows need thousands.
        tol: stop once no coefficient moves by more than ``tol`` × the largest (checked every
            25 steps, for the whole batch).

    Returns:
        A :class:`identifier.motion.Regression`: ``coef`` (B, n, n) symmetric, off-diagonal
        >= 0; ``tstat`` = ``coef`` over the unconstrained coefficient's standard error
        (unit-free, >= 0 off the diagonal); ``residual_rms`` and ``r2`` of the unconstrained fit.

    Raises:
        ValueError: a bad shape, ridge, iteration count or tolerance.
    """
    return attractive_fit(x, ridge=ridge, first_order=first_order, iterations=iterations,
                          tol=tol)[0]  # fmt: skip


def attractive_fit(
    x: torch.Tensor,
    *,
    ridge: float = 1e-10,
    first_order: bool = False,
    iterations: int = 5000,
    tol: float = 1e-9,
) -> tuple[Regression, Regression]:
    """:func:`attractive_regression` and the unconstrained reciprocal regression it starts
    from (:func:`identifier.motion_reciprocal.reciprocal_regression`, the same bits), both
    from one set of normal equations."""
    if not (isinstance(iterations, int) and iterations >= 1):
        raise ValueError(f"iterations must be an int >= 1, got {iterations!r}")
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol}")
    free, se, (gram, rhs, u_tilde) = reciprocal_fit(x, ridge=ridge, first_order=first_order)
    n = gram.shape[1]
    eye = torch.eye(n, dtype=x.dtype, device=x.device)
    scale = torch.diagonal(gram, dim1=1, dim2=2).mean(-1).view(-1, 1, 1)
    scale = torch.where(scale > 1e-200, scale, torch.ones_like(scale))
    gram = gram / scale + max(ridge, 1e-14) * eye  # same solution, O(1) step size
    rhs = rhs / scale
    u_tilde = None if u_tilde is None else u_tilde / scale.sqrt()
    coef = _fista(project_start=free.coef, gram=gram, rhs=rhs, u_tilde=u_tilde,
                  iterations=iterations, tol=tol)  # fmt: skip
    coef = 0.5 * (coef + coef.transpose(1, 2))
    if not bool(torch.isfinite(coef).all()):
        raise FloatingPointError("attractive_regression produced non-finite coefficients")
    return Regression(coef, coef / se, free.residual_rms, free.r2), free
