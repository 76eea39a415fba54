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
``target_i(t) = Σ_j c_ij x_j(t) + b_i vel_i(t) + o_i + noise`` with ``C = Cᵀ``; ``target`` is
the acceleration (second difference) or, first order, the next frame's step
``x(t+1) − x(t)`` (no velocity column). Least squares over all equations at once, one pooled
residual variance for the t-statistics. Fixed statistic: no parameters, no gradient.

How it is solved, exactly and in O(n⁴) rather than the O(n⁶) of a dense solve over the
n(n + 1)/2 unknowns. With the intercepts removed by centring and the own velocity partialled
out, robot i's Gram matrix of the positions is ``K − ũ_i ũ_iᵀ`` (K = the positions' Gram
matrix, shared; ũ_i = their inner products with robot i's velocity over its norm). Without the
rank-one terms the normal equations are the Lyapunov equation ``CK + KC = H + Hᵀ`` (H_ij =
<target_i, x_j>), solved in K's eigenbasis; the n rank-one terms enter through the Woodbury
identity (an n × n capacitance matrix), and so do the diagonal of the inverse (the
coefficients' variances).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from identifier.motion import Regression, finite_differences

__all__ = ["Systems", "reciprocal_fit", "reciprocal_regression"]


class Systems(NamedTuple):
    """The centred normal equations of the joint fit (see ``_systems``).

    Attributes:
        gram: (B, n, n) K, the positions' Gram matrix (no ridge).
        rhs: (B, n, n) H, ``H_ij = <target_i, x_j>`` with the own velocity partialled out.
        u_tilde: (B, n, n) ũ (row i: <v_i, x_j> / |v_i|), or None for first-order fits.
        sigma2: (B,) the pooled residual variance of the unconstrained fit, in target units².
    """

    gram: torch.Tensor
    rhs: torch.Tensor
    u_tilde: torch.Tensor | None
    sigma2: torch.Tensor


def _centre_axes(a: torch.Tensor) -> torch.Tensor:
    """(B, n, T, s) -> (B, n, s·T) samples centred per robot and axis (the axis intercepts)."""
    a = a - a.mean(dim=2, keepdim=True)
    return a.transpose(2, 3).flatten(start_dim=2)


class _Lyapunov:
    """Solves ``CK + KC = Z`` for symmetric C, given (B, n, n) symmetric positive definite K."""

    def __init__(self, gram: torch.Tensor) -> None:
        self.lam, self.u = torch.linalg.eigh(gram)
        self.w = 1.0 / (self.lam.unsqueeze(-1) + self.lam.unsqueeze(-2))  # (B, n, n) 1/(λ_a + λ_b)

    def shifted(self, rho: torch.Tensor, windows: torch.Tensor | None = None) -> _Lyapunov:
        """The solver of ``C(K + ρI) + (K + ρI)C = Z``, ``rho`` (b,) >= 0, for the ``windows``
        (b,) indices of the batch (None: all), from the same eigenvectors (no new
        decomposition)."""
        u, lam = (self.u, self.lam) if windows is None else (self.u[windows], self.lam[windows])
        out = _Lyapunov.__new__(_Lyapunov)
        out.u, out.lam = u, lam + rho.view(-1, 1)
        out.w = 1.0 / (out.lam.unsqueeze(-1) + out.lam.unsqueeze(-2))
        return out

    def solve(self, z: torch.Tensor) -> torch.Tensor:
        """(B, ..., n, n) right-hand sides -> solutions, same shape."""
        u = self.u.view(self.u.shape[0], *([1] * (z.dim() - 3)), *self.u.shape[1:])
        w = self.w.view(u.shape)
        return u @ ((u.transpose(-1, -2) @ z @ u) * w) @ u.transpose(-1, -2)

    def inverse_diagonal(self) -> torch.Tensor:
        """(B, n, n) the diagonal of the inverse operator in the unique-coefficient coordinates:
        ``Σ_ab W_ab (U_ia² U_jb² + U_ia U_ja U_ib U_jb)`` for pair (i, j)."""
        u, w = self.u, self.w
        sq = u * u
        first = sq @ w @ sq.transpose(1, 2)
        prod = u.unsqueeze(2) * u.unsqueeze(1)  # (B, i, j, a) = U_ia U_ja
        second = ((prod @ w.unsqueeze(1)) * prod).sum(-1)
        return first + second


def _systems(
    x: torch.Tensor, first_order: bool
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor | None, int]:
    """Centred normal-equation pieces: K (B, n, n), H (B, n, n) with H_ij = <target_i, x_j>
    (own velocity partialled out), the targets' squares after that (B, n, >= 0) and before it
    (B, n), ũ (B, n, n) or None, and the columns each equation loses to the intercepts and the
    own velocity."""
    if first_order:
        if x.shape[2] < 3:
            raise ValueError(f"a motion window needs d >= 3 frames, got d = {x.shape[2]}")
        pos, target, own = x[:, :, :-1], x[:, :, 1:] - x[:, :, :-1], None
    else:
        pos, own, target = finite_differences(x)
    s = pos.shape[-1]
    p, y = _centre_axes(pos), _centre_axes(target)
    gram = p @ p.transpose(1, 2)
    rhs = y @ p.transpose(1, 2)
    target_sq = y.pow(2).sum(-1)
    if own is None:
        return gram, rhs, target_sq, target_sq, None, s
    v = _centre_axes(own)
    vv = v.pow(2).sum(-1).clamp_min(torch.finfo(x.dtype).tiny)  # (B, n)
    vy = (v * y).sum(-1)
    u_tilde = (v @ p.transpose(1, 2)) / vv.sqrt().unsqueeze(-1)  # row i: <v_i, x_j> / |v_i|
    rhs = rhs - u_tilde * (vy / vv.sqrt()).unsqueeze(-1)
    partialled = (target_sq - vy * vy / vv).clamp_min(0.0)  # >= 0 up to rounding
    return gram, rhs, partialled, target_sq, u_tilde, s + 1


class _RankOne:
    """The n rank-one terms ``−w_i w_iᵀ`` (robot i's own velocity) added to a Lyapunov
    operator by the Woodbury identity; the n corrections and the n × n capacitance matrix are
    computed once, O(n⁴), and each solve then costs O(n³)."""

    def __init__(self, lyap: _Lyapunov, u_tilde: torch.Tensor) -> None:
        n = u_tilde.shape[1]
        eye = torch.eye(n, dtype=u_tilde.dtype, device=u_tilde.device)
        self.u_tilde = u_tilde
        # a_i = M_K⁻¹ w_i, as the symmetric matrix of robot i's rank-one right-hand side
        e_u = eye.unsqueeze(0).unsqueeze(-1) * u_tilde.unsqueeze(2)  # (B, i, n, n) = e_i ũ_iᵀ
        self.a = lyap.solve(e_u + e_u.transpose(-1, -2))  # (B, i, n, n)
        cap = torch.einsum("bkj,bikj->bki", u_tilde, self.a)  # (B, k, i) = w_kᵀ a_i
        # I − cap is positive definite for any ridge > 0; eigenvalues floored against rounding
        # where a velocity lies in the positions' span (degenerate, e.g. 3-frame windows)
        lam, vec = torch.linalg.eigh(eye - 0.5 * (cap + cap.transpose(1, 2)))
        self.inv_cap = (vec / lam.clamp_min(1e-12).unsqueeze(1)) @ vec.transpose(1, 2)

    def correct(self, coef: torch.Tensor) -> torch.Tensor:
        """The Lyapunov solution ``coef`` (B, n, n) -> the solution with the rank-one terms."""
        g = (self.u_tilde * coef).sum(-1, keepdim=True)  # (B, k, 1) = w_kᵀ θ₀
        return coef + ((self.inv_cap @ g).unsqueeze(-1) * self.a).sum(1)

    def correct_variance(self, var: torch.Tensor) -> torch.Tensor:
        """The Lyapunov operator's inverse diagonal ``var`` (B, n, n) -> with the terms."""
        bsz, n = var.shape[:2]
        flat = self.a.reshape(bsz, n, n * n)
        return var + ((self.inv_cap @ flat) * flat).sum(1).view(bsz, n, n)


def reciprocal_regression(
    x: torch.Tensor, *, ridge: float = 1e-10, first_order: bool = False
) -> Regression:
    """All robots' motion equations solved jointly with reciprocal influences ``c_ij = c_ji``.

    Args:
        x: (B, n, d, s) positions (any units, any frame spacing), d >= 3; float64 advised.
        ridge: Tikhonov weight relative to the mean diagonal of the positions' Gram matrix
            (numerical only by default: the estimate is unbiased, and a larger ridge only
            blurs slow windows).
        first_order: regress the next step ``x(t+1) − x(t)`` on the positions instead of the
            acceleration (the first-order consensus law; no velocity column).

    Returns:
        A :class:`identifier.motion.Regression` whose ``coef`` and ``tstat`` are symmetric
        (B, n, n) (diagonal: each robot's own-position coefficient), in (target units) per
        (position unit); t-statistics unit-free and frame-spacing-free; ``r2`` of the centred
        targets.
    """
    return reciprocal_fit(x, ridge=ridge, first_order=first_order)[0]


def reciprocal_fit(
    x: torch.Tensor, *, ridge: float = 1e-10, first_order: bool = False
) -> tuple[Regression, torch.Tensor, Systems]:
    """:func:`reciprocal_regression`, its coefficients' standard errors (B, n, n) and the
    centred normal equations it solved (:class:`Systems`), for fits under constraints or
    priors on the same equations."""
    if x.dim() != 4 or x.shape[1] < 2:
        raise ValueError(f"x must be a (B, n, d, s) tensor with n >= 2, got {tuple(x.shape)}")
    if not ridge >= 0:
        raise ValueError(f"ridge must be >= 0, got {ridge}")
    gram, rhs, target_sq, raw_sq, u_tilde, own_cols = _systems(x, first_order)
    n = rhs.shape[1]
    eye = torch.eye(n, dtype=x.dtype, device=x.device)
    scale = torch.diagonal(gram, dim1=1, dim2=2).mean(-1)
    scale = torch.where(scale > 1e-200, scale, torch.ones_like(scale))  # nothing moves: all 0
    lyap = _Lyapunov(gram + max(ridge, 1e-14) * scale.view(-1, 1, 1) * eye)
    coef = lyap.solve(rhs + rhs.transpose(1, 2))
    var = lyap.inverse_diagonal()
    if u_tilde is not None:
        rank_one = _RankOne(lyap, u_tilde)
        coef, var = rank_one.correct(coef), rank_one.correct_variance(var)
    coef = 0.5 * (coef + coef.transpose(1, 2))  # symmetric to the last bit, not to rounding
    var = 0.5 * (var + var.transpose(1, 2))
    fit = (coef * rhs).sum(-1)
    quad = ((coef @ gram) * coef).sum(-1)
    if u_tilde is not None:
        quad = quad - (coef * u_tilde).sum(-1).pow(2)
    rss = (target_sq - 2.0 * fit + quad).clamp_min(0.0)
    frames = x.shape[2] - (1 if first_order else 2)
    dof = max(n * (frames * x.shape[3] - own_cols) - n * (n + 1) // 2, 1)
    tiny = torch.finfo(x.dtype).tiny
    # floored at 1e-12 of the targets' mean square: a noise-free window (rounding residuals
    # only) keeps finite, ordered t-statistics instead of coef / 0. The square is taken before
    # the own velocity is partialled out: a window whose every acceleration is its own
    # velocity's multiple (one decaying mode) leaves nothing after it, and 0 is no scale
    floor = 1e-12 * raw_sq.sum(-1) / (n * frames * x.shape[3]) + tiny
    sigma2 = torch.maximum(rss.sum(-1) / dof, floor)
    se = (sigma2.view(-1, 1, 1) * var.clamp_min(0.0)).clamp_min(tiny).sqrt()
    r2 = (1.0 - rss / target_sq.clamp_min(tiny)).clamp(0.0, 1.0)
    fitted = Regression(coef, coef / se, (rss / (frames * x.shape[3])).sqrt(), r2)
    return fitted, se, Systems(gram, rhs, u_tilde, sigma2)
