"""Motion statistics of trajectory windows: finite differences and acceleration regressions.

The graph in a robot team is what its controllers use, and a controller's law is written into
the robots' *accelerations*. This module turns a window of positions into motion evidence:

* :func:`finite_differences`: positions, velocities (first differences) and accelerations
  (second differences) at the interior frames; exact integrals of the motion over a frame, so no
  velocity sensor and no knowledge of the frame spacing is needed;
* :func:`acceleration_regression`: per-robot least squares of accelerations on the positions of
  every robot (equivalently relative positions plus its own) and its own velocity — the linear
  influence of j on i, as a coefficient and a t-statistic;
* :func:`velocity_regression`: the first-order variant (velocities on positions).

Everything is unit-free where it matters: t-statistics do not change when positions are scaled
or frames re-spaced (both only rescale columns of the regression), which is what lets the
identifier accept positions in any units and at any frame spacing. All functions are batched,
pure torch and parameter-free (fixed statistics, no gradient needed through them).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = [
    "Regression",
    "acceleration_regression",
    "finite_differences",
    "solve_normal_equations",
    "standardize_positions",
    "velocity_regression",
]


def standardize_positions(x: torch.Tensor) -> torch.Tensor:
    """(B, n, d, s) windows centred on their mean position and divided by their RMS deviation.

    The result is unit-free (scaling ``x`` leaves it unchanged) and 0 for a window where nothing
    moves and every robot stands at one point.
    """
    dev = x - x.mean(dim=(1, 2), keepdim=True)
    rms = dev.pow(2).mean(dim=(1, 2, 3), keepdim=True).sqrt()
    return dev / rms.clamp_min(torch.finfo(x.dtype).tiny)


def finite_differences(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Positions, velocities and accelerations at the d − 2 interior frames of a window.

    ``acc(t) = x(t+1) − 2x(t) + x(t−1)`` and ``vel(t) = x(t) − x(t−1)`` (backward, so the
    regressors ``x(t)``, ``vel(t)`` hold no frame after t). In frame units: divide by the frame
    spacing Δ (by Δ²) for m/s (m/s²); the regressions below do not need Δ.

    Args:
        x: (B, n, d, s) positions, d >= 3.

    Returns:
        pos, vel, acc, each (B, n, d − 2, s).
    """
    if x.shape[2] < 3:
        raise ValueError(f"a motion window needs d >= 3 frames, got d = {x.shape[2]}")
    pos = x[:, :, 1:-1]
    vel = x[:, :, 1:-1] - x[:, :, :-2]
    acc = x[:, :, 2:] - 2.0 * x[:, :, 1:-1] + x[:, :, :-2]
    return pos, vel, acc


def _samples(a: torch.Tensor) -> torch.Tensor:
    """(B, n, T, s) -> (B, n, s·T): every (axis, frame) pair is one sample of a shared law."""
    return a.transpose(2, 3).flatten(start_dim=2)


def _axis_intercepts(bsz: int, s: int, t: int, like: torch.Tensor) -> torch.Tensor:
    """(B, s, s·T) one intercept column per axis (an isotropic law with a per-axis offset)."""
    eye = torch.eye(s, dtype=like.dtype, device=like.device)
    return eye.repeat_interleave(t, dim=1).expand(bsz, s, s * t)


@dataclass(frozen=True)
class Regression:
    """Per-robot least squares of a motion target on every robot's position.

    Attributes:
        coef: (B, n, n) ``coef[b, i, j]`` = coefficient of robot j's position in robot i's
            equation (the influence of j on i), in (target units)/(position units); the diagonal
            holds robot i's own-position coefficient.
        tstat: (B, n, n) the coefficients divided by their standard errors (unit-free).
        residual_rms: (B, n) RMS residual of each robot's equation, in target units.
        r2: (B, n) fraction of each robot's (uncentred) target sum of squares the fit explains.
    """

    coef: torch.Tensor
    tstat: torch.Tensor
    residual_rms: torch.Tensor
    r2: torch.Tensor


def _per_robot_ls(
    target: torch.Tensor,
    pos: torch.Tensor,
    *,
    per_robot: list[torch.Tensor],
    shared: list[torch.Tensor],
    ridge: float,
) -> Regression:
    """Regress each robot's target on all positions plus extra columns.

    Args:
        target: (B, n, S) samples of each robot's target.
        pos: (B, n, S) samples of every robot's position (columns of every equation).
        per_robot: (B, n, S) columns whose row i enters robot i's equation only.
        shared: (B, k, S) columns of every equation (e.g. per-axis intercepts).
        ridge: Tikhonov weight on the normalised Gram matrix (unit diagonal).

    Returns:
        The :class:`Regression` of the position columns.
    """
    bsz, n, samples = pos.shape
    cols = torch.cat([pos, *shared], dim=1)  # (B, n + k, S)
    k = cols.shape[1] - n
    m_shared = cols @ cols.transpose(1, 2)  # (B, n + k, n + k)
    r_shared = cols @ target.transpose(1, 2)  # (B, n + k, n): [:, c, i] = <col c, target_i>

    gram = m_shared.unsqueeze(1).expand(bsz, n, n + k, n + k)
    rhs = r_shared.transpose(1, 2)  # (B, n, n + k)
    if per_robot:
        extra = torch.stack(per_robot, dim=2)  # (B, n, e, S)
        cross = extra @ cols.unsqueeze(1).transpose(2, 3)  # (B, n, e, n + k)
        ee = extra @ extra.transpose(2, 3)  # (B, n, e, e)
        top = torch.cat([gram, cross.transpose(2, 3)], dim=3)
        bottom = torch.cat([cross, ee], dim=3)
        gram = torch.cat([top, bottom], dim=2)  # (B, n, q, q)
        rhs = torch.cat([rhs, (extra * target.unsqueeze(2)).sum(-1)], dim=2)
    total = target.pow(2).sum(-1)
    sol, tstat, rss = solve_normal_equations(gram, rhs, total, samples, ridge)
    r2 = (1.0 - rss / total.clamp_min(torch.finfo(total.dtype).tiny)).clamp(0.0, 1.0)
    return Regression(sol[..., :n], tstat[..., :n], (rss / samples).sqrt(), r2)


def solve_normal_equations(
    gram: torch.Tensor,
    rhs: torch.Tensor,
    target_sq: torch.Tensor,
    samples: int | torch.Tensor,
    ridge: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Ridge least squares from the normal equations, with t-statistics.

    The columns are normalised to unit norm first (so ``ridge`` is relative and the answer does
    not depend on the columns' units); a numerically singular system gets a stronger ridge
    (each system alone: 1e-8, 1e-6, … added until its Cholesky factor exists).

    Args:
        gram: (..., q, q) ``XᵀX`` of each system.
        rhs: (..., q) ``Xᵀy``.
        target_sq: (...) ``yᵀy``.
        samples: number of samples (rows of X), or (...) per system.
        ridge: Tikhonov weight on the normalised Gram matrix.

    Returns:
        coefficients (..., q) in the original column units, their t-statistics (..., q) and the
        residual sum of squares (...).
    """
    q = gram.shape[-1]
    tiny = torch.finfo(gram.dtype).tiny
    scale = torch.diagonal(gram, dim1=-2, dim2=-1).clamp_min(tiny).sqrt()
    g = gram / (scale.unsqueeze(-1) * scale.unsqueeze(-2))
    r = rhs / scale
    eye = torch.eye(q, dtype=g.dtype, device=g.device)
    g = g + max(ridge, 1e-10) * eye
    chol, info = torch.linalg.cholesky_ex(g)
    for extra in (1e-8, 1e-6, 1e-4, 1e-2):  # numerically singular systems: a stronger ridge
        bad = info > 0
        if not bool(bad.any()):
            break
        g = torch.where(bad[..., None, None], g + extra * eye, g)
        chol, info = torch.linalg.cholesky_ex(g)
    if bool((info > 0).any()):
        raise ValueError("gram: the normal equations stay singular with a ridge of 1e-2")
    sol = torch.cholesky_solve(r.unsqueeze(-1), chol).squeeze(-1)
    inv_diag = torch.diagonal(torch.cholesky_inverse(chol), dim1=-2, dim2=-1)
    fit = (sol * r).sum(-1)
    rss = target_sq - 2.0 * fit + (sol * (g @ sol.unsqueeze(-1)).squeeze(-1)).sum(-1)
    rss = rss.clamp_min(0.0)
    if isinstance(samples, torch.Tensor):
        sigma2 = rss / (samples.to(rss.dtype) - q).clamp_min(1.0)
    else:
        sigma2 = rss / max(samples - q, 1)
    se = (sigma2.unsqueeze(-1) * inv_diag).clamp_min(tiny).sqrt()
    return sol / scale, sol / se, rss


def acceleration_regression(x: torch.Tensor, *, ridge: float = 1e-6) -> Regression:
    """Least squares of each robot's acceleration on every position and its own velocity.

    Robot i's equation, shared by the s axes (an isotropic law):
    ``acc_i(t) = Σ_j c_ij x_j(t) + b_i vel_i(t) + o_i + noise`` (o: one offset per axis). Since
    ``Σ_j c_ij x_j = Σ_{j≠i} c_ij (x_j − x_i) + (Σ_j c_ij) x_i``, ``c_ij`` (j ≠ i) is the linear
    influence of j's relative position on i's acceleration — for the consensus law
    ``u = −k_p (L + ε I) e − k_d v`` exactly ``k_p w_ij``.

    Args:
        x: (B, n, d, s) positions (any units, any frame spacing), d >= 3.
        ridge: relative Tikhonov weight (the columns are normalised first).

    Returns:
        A :class:`Regression`; the t-statistics are unit-free and frame-spacing-free.
    """
    pos, vel, acc = finite_differences(x)
    bsz, _, t, s = pos.shape
    ones = _axis_intercepts(bsz, s, t, pos)
    return _per_robot_ls(
        _samples(acc), _samples(pos), per_robot=[_samples(vel)], shared=[ones], ridge=ridge
    )


def velocity_regression(x: torch.Tensor, *, ridge: float = 1e-6) -> Regression:
    """First-order variant: each robot's velocity (first difference) on every position.

    ``vel_i(t+1) = Σ_j c_ij x_j(t) + o_i + noise`` — the law of first-order consensus
    ``ẋ = −k (L + ε I) x``; ``c_ij`` (j ≠ i) is ``k w_ij`` there.

    Args:
        x: (B, n, d, s) positions, d >= 3.
        ridge: relative Tikhonov weight.
    """
    if x.shape[2] < 3:
        raise ValueError(f"a motion window needs d >= 3 frames, got d = {x.shape[2]}")
    pos = x[:, :, :-1]
    step = x[:, :, 1:] - x[:, :, :-1]
    bsz, _, t, s = pos.shape
    ones = _axis_intercepts(bsz, s, t, pos)
    return _per_robot_ls(_samples(step), _samples(pos), per_robot=[], shared=[ones], ridge=ridge)
