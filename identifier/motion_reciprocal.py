"""Reciprocal regressions: every robot's motion equation solved jointly, with ``c_ij = c_ji``.

The per-robot regressions of :mod:`identifier.motion` estimate robot i's row of influences from
robot i's motion alone, so each row has n unknowns. When interactions are reciprocal — an
undirected interaction graph, equal and opposite spring forces, a consensus law on a symmetric
Laplacian — the influence of j on i equals that of i on j, and robot j's equation carries
information about the same coefficient. Solving all n equations together with that constraint
halves the unknowns (n(n − 1)/2 pair coefficients plus one own coefficient per robot). It
matters most where a window is short or slow: over 49 frames of noise-free springs the
positions of 20 bodies span too few directions for any one robot's equation, but all 20
together pin the symmetric coefficient matrix down.

Model of robot i's equation (shared by the s axes, one intercept per robot and axis):
``target_i(t) = Σ_j c_ij x_j(t) + b_i vel_i(t) + o_i + noise`` with ``c_ij = c_ji`` (j ≠ i),
``c_ii`` free; ``target`` is the acceleration (second difference) or, first order, the next
frame's step ``x(t+1) − x(t)`` (no velocity column). Least squares over all equations at once,
pooled residual variance for the t-statistics. Fixed statistic: no parameters, no gradient.
"""

from __future__ import annotations

import functools

import torch

from identifier.motion import Regression, finite_differences, solve_normal_equations

__all__ = ["reciprocal_regression"]


@functools.lru_cache(maxsize=16)
def _pair_index(n: int, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    """(n, n) index of the unique coefficient of pair (i, j) (symmetric, diagonal included) and
    the flat (n·n·n,) positions ``p(i, j)·q + p(i, k)`` of the joint Gram matrix's entries."""
    iu = torch.triu_indices(n, n, device=device)
    q = iu.shape[1]
    idx = torch.empty(n, n, dtype=torch.long, device=device)
    idx[iu[0], iu[1]] = torch.arange(q, device=device)
    idx[iu[1], iu[0]] = torch.arange(q, device=device)
    flat = (idx.unsqueeze(2) * q + idx.unsqueeze(1)).reshape(-1)  # [i, j, k]
    return idx, flat


def _centre_axes(a: torch.Tensor) -> torch.Tensor:
    """(B, n, T, s) -> (B, n, s·T) samples centred per robot and axis (the axis intercepts)."""
    a = a - a.mean(dim=2, keepdim=True)
    return a.transpose(2, 3).flatten(start_dim=2)


def _row_systems(
    x: torch.Tensor, first_order: bool
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, int]:
    """Each robot's normal equations in the positions, its own columns partialled out.

    Returns:
        gram (B, n, n, n) ``[b, i]`` = robot i's Gram matrix of the position columns, rhs
        (B, n, n) ``[b, i, j]`` = <position j, target i>, target_sq (B, n) and the number of
        columns partialled out of each equation (intercepts and own velocity).
    """
    if first_order:
        if x.shape[2] < 3:
            raise ValueError(f"a motion window needs d >= 3 frames, got d = {x.shape[2]}")
        pos, target, own = x[:, :, :-1], x[:, :, 1:] - x[:, :, :-1], None
    else:
        pos, own, target = finite_differences(x)
    s = pos.shape[-1]
    p, y = _centre_axes(pos), _centre_axes(target)
    gram = (p @ p.transpose(1, 2)).unsqueeze(1).expand(-1, p.shape[1], -1, -1)
    rhs = y @ p.transpose(1, 2)
    target_sq = y.pow(2).sum(-1)
    if own is None:
        return gram, rhs, target_sq, s
    v = _centre_axes(own)  # robot i's own velocity, one column of robot i's equation only
    vv = v.pow(2).sum(-1).clamp_min(torch.finfo(x.dtype).tiny)  # (B, n)
    pv = v @ p.transpose(1, 2)  # (B, i, j) = <v_i, p_j>
    vy = (v * y).sum(-1)
    gram = gram - pv.unsqueeze(3) * pv.unsqueeze(2) / vv[..., None, None]
    rhs = rhs - pv * (vy / vv).unsqueeze(-1)
    target_sq = target_sq - vy * vy / vv
    return gram, rhs, target_sq, s + 1


def reciprocal_regression(
    x: torch.Tensor, *, ridge: float = 1e-10, first_order: bool = False
) -> Regression:
    """All robots' motion equations solved jointly with reciprocal influences ``c_ij = c_ji``.

    Args:
        x: (B, n, d, s) positions (any units, any frame spacing), d >= 3; float64 advised.
        ridge: relative Tikhonov weight on the normalised joint Gram matrix (numerical only by
            default: the estimate is unbiased and a larger ridge only blurs slow windows).
        first_order: regress the next step ``x(t+1) − x(t)`` on the positions instead of the
            acceleration (the first-order consensus law; no velocity column).

    Returns:
        A :class:`identifier.motion.Regression` whose ``coef`` and ``tstat`` are symmetric
        (B, n, n) (diagonal: each robot's own-position coefficient), in (target units) per
        (position unit); t-statistics unit-free and frame-spacing-free.
    """
    gram, rhs, target_sq, own_cols = _row_systems(x, first_order)
    bsz, n = rhs.shape[:2]
    idx, flat = _pair_index(n, x.device)
    q = n * (n + 1) // 2
    joint = gram.new_zeros(bsz, q * q).index_add_(1, flat, gram.reshape(bsz, -1))
    joint_rhs = rhs.new_zeros(bsz, q).index_add_(1, idx.reshape(-1), rhs.reshape(bsz, -1))
    samples = n * (x.shape[2] - (1 if first_order else 2)) * x.shape[3]
    dof_samples = samples - n * own_cols  # the partialled-out columns cost degrees of freedom
    sol, tstat, _ = solve_normal_equations(
        joint.view(bsz, q, q), joint_rhs, target_sq.sum(-1), dof_samples, ridge
    )
    coef = sol[:, idx]  # (B, n, n)
    fit = (coef * rhs).sum(-1)
    quad = (coef.unsqueeze(2) @ gram @ coef.unsqueeze(3)).view(bsz, n)
    rss = (target_sq - 2.0 * fit + quad).clamp_min(0.0)
    steps = samples // n
    r2 = (1.0 - rss / target_sq.clamp_min(torch.finfo(x.dtype).tiny)).clamp(0.0, 1.0)
    return Regression(coef, tstat[:, idx], (rss / steps).sqrt(), r2)
