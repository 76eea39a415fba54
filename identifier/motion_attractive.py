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

Solved by ADMM whose linear step is the exact joint solve (K shifted by the penalty, O(n³) per
iteration after an O(n⁴) set-up per penalty), warm-started from the unconstrained solution
clipped: its rate does not depend on the window's conditioning, which on a drifting flock
(cond ≈ 1e10) kept the projected gradient it replaces at its 5000-step cap. Scores:
the constrained coefficient over the unconstrained one's standard error (unit-free). Fixed
statistic: no parameters, no gradient.
"""

from __future__ import annotations

import torch

from identifier.motion import Regression
from identifier.motion_reciprocal import Systems, _Lyapunov, _RankOne, reciprocal_fit

__all__ = ["attractive_fit", "attractive_regression"]


def _project(coef: torch.Tensor) -> torch.Tensor:
    """Nearest feasible coefficients: off-diagonal entries clipped at 0, the diagonal free."""
    off = ~torch.eye(coef.shape[-1], dtype=torch.bool, device=coef.device)
    return torch.where(off, coef.clamp_min(0.0), coef)


class _ShiftedSystem:
    """Solves ``(A + 2ρ) C = Z`` for symmetric C: A the joint normal-equation operator (the
    Lyapunov operator of K with robot i's rank-one term ``−ũ_i ũ_iᵀ`` on row i), i.e. the
    Lyapunov equation of ``K + ρI`` with the same rank-one terms (Woodbury), for the
    ``windows`` (b,) of the batch, each with its own ρ (b,)."""

    def __init__(
        self,
        base: _Lyapunov,
        u_tilde: torch.Tensor | None,
        rho: torch.Tensor,
        windows: torch.Tensor,
    ) -> None:
        self.lyap = base.shifted(rho, windows)
        self.rank_one = None if u_tilde is None else _RankOne(self.lyap, u_tilde[windows])

    def _parts(self) -> list[tuple[object, str]]:
        return [(obj, key) for obj in (self.lyap, self.rank_one) if obj is not None
                for key in vars(obj)]  # fmt: skip

    def keep(self, rows: torch.Tensor) -> None:
        """Keep only the windows where ``rows`` (b,) bool is set."""
        for obj, key in self._parts():
            setattr(obj, key, getattr(obj, key)[rows])

    def update(self, rows: torch.Tensor, other: _ShiftedSystem) -> None:
        """Replace the windows where ``rows`` (b,) bool is set by ``other``'s (a new ρ)."""
        for (obj, key), (new, _) in zip(self._parts(), other._parts(), strict=True):
            getattr(obj, key)[rows] = getattr(new, key)

    def solve(self, z: torch.Tensor) -> torch.Tensor:
        c = self.lyap.solve(z)
        if self.rank_one is not None:
            c = self.rank_one.correct(c)
        return 0.5 * (c + c.transpose(1, 2))


def _admm(
    *,
    start: torch.Tensor,
    gram: torch.Tensor,
    rhs: torch.Tensor,
    u_tilde: torch.Tensor | None,
    se: torch.Tensor,
    iterations: int,
    tol: float,
) -> torch.Tensor:
    """ADMM on ``min ½⟨C, A C⟩ − ⟨H, C⟩`` over symmetric C with ``C = Z``, Z feasible (the
    Frobenius penalty ``ρ/2 ‖C − Z + U‖²``), from ``start`` (B, n, n), projected.

    The linear step is the exact joint solve with K shifted by ρ (:class:`_ShiftedSystem`), so
    the rate does not depend on how ill-conditioned the window is — projected gradient needs
    ~√cond steps, and a drifting flock's positions give cond ≈ 1e10. ρ starts at
    √(λ_min λ_max) of K and is balanced per window every 10 steps (×4 or ÷4 when the distance
    from feasibility and the last step differ by more than 5×). A window stops once both are
    below ``tol`` standard errors ``se`` (B, n, n) for every coefficient (or 1e-9 of the
    largest, where the standard errors vanish: noise-free windows), or after ``iterations``
    steps; the others go on without it, so no window's result depends on its batch. Returns
    the (B, n, n) feasible iterates Z."""
    base = _Lyapunov(gram)
    lam = base.lam
    rho = (lam[:, 0].clamp_min(1e-12 * lam[:, -1]) * lam[:, -1]).sqrt()
    live = torch.arange(gram.shape[0], device=gram.device)  # the windows still iterating
    system = _ShiftedSystem(base, u_tilde, rho, live)
    both = rhs + rhs.transpose(1, 2)
    out = _project(start)
    z, dual = out, torch.zeros_like(out)
    for it in range(iterations):
        c = system.solve(both + 2.0 * rho.view(-1, 1, 1) * (z - dual))
        last, z = z, _project(c + dual)
        dual = dual + c - z
        if it % 10 != 9:
            continue
        unit = torch.maximum(tol * se, 1e-9 * z.abs().amax((1, 2), keepdim=True))
        gap = ((c - z) / unit).abs().amax((1, 2))
        step = ((z - last) / unit).abs().amax((1, 2))
        done = (gap <= 1.0) & (step <= 1.0)
        if bool(done.any()):
            out = out.index_copy(0, live[done], z[done])
            rows = ~done
            if not bool(rows.any()):
                return out
            live, z, dual, both, se = live[rows], z[rows], dual[rows], both[rows], se[rows]
            rho, gap, step = rho[rows], gap[rows], step[rows]
            system.keep(rows)
        factor = torch.where(gap > 5.0 * step, 4.0, torch.where(step > 5.0 * gap, 0.25, 1.0))
        rows = factor != 1.0
        if bool(rows.any()):
            factor = factor.to(rho.dtype)
            rho = rho * factor
            dual = dual / factor.view(-1, 1, 1)  # the scaled dual follows ρ
            system.update(rows, _ShiftedSystem(base, u_tilde, rho[rows], live[rows]))
    return out.index_copy(0, live, z)


def attractive_regression(
    x: torch.Tensor,
    *,
    ridge: float = 1e-10,
    first_order: bool = False,
    iterations: int = 2000,
    tol: float = 1e-4,
) -> Regression:
    """All robots' motion equations solved jointly with ``c_ij = c_ji >= 0`` off the diagonal.

    Args:
        x: (B, n, d, s) positions (any units, any frame spacing), d >= 3; float64 advised.
        ridge: Tikhonov weight relative to the mean diagonal of the positions' Gram matrix.
        first_order: the next step ``x(t+1) − x(t)`` as the target (consensus laws).
        iterations: most ADMM steps (measured: 50-200 on formation windows, 200-700 on
            flocking windows; the cap ends only degenerate ones).
        tol: stop once every coefficient's last step and its distance from feasibility are
            below ``tol`` of its standard error (or 1e-9 of the largest coefficient where the
            standard errors vanish), checked every 10 steps; each window stops on its own.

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
    iterations: int = 2000,
    tol: float = 1e-4,
) -> tuple[Regression, Regression, Systems]:
    """:func:`attractive_regression`, the unconstrained reciprocal regression it starts
    from (:func:`identifier.motion_reciprocal.reciprocal_regression`, the same bits) and their
    normal equations (:class:`identifier.motion_reciprocal.Systems`), from one solve."""
    if not (isinstance(iterations, int) and iterations >= 1):
        raise ValueError(f"iterations must be an int >= 1, got {iterations!r}")
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol}")
    free, se, systems = reciprocal_fit(x, ridge=ridge, first_order=first_order)
    gram, rhs, u_tilde, _ = systems
    n = gram.shape[1]
    eye = torch.eye(n, dtype=x.dtype, device=x.device)
    scale = torch.diagonal(gram, dim1=1, dim2=2).mean(-1).view(-1, 1, 1)
    scale = torch.where(scale > 1e-200, scale, torch.ones_like(scale))
    gram = gram / scale + max(ridge, 1e-14) * eye  # same solution, O(1) eigenvalues
    rhs = rhs / scale
    u_tilde = None if u_tilde is None else u_tilde / scale.sqrt()
    coef = _admm(start=free.coef, gram=gram, rhs=rhs, u_tilde=u_tilde, se=se,
                 iterations=iterations, tol=tol)  # fmt: skip
    coef = 0.5 * (coef + coef.transpose(1, 2))
    if not bool(torch.isfinite(coef).all()):
        raise FloatingPointError("attractive_regression produced non-finite coefficients")
    return Regression(coef, coef / se, free.residual_rms, free.r2), free, systems
