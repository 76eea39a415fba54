"""Algorithm 1 of the paper: accelerated dual proximal gradient for the log-degree graph model.

Convention (SPEC §4): Algorithm 1 exactly as printed, ``w = max(0, (Sᵀω − 2y)/(2β))`` and
``L = (n−1)/β``. It minimises the vector objective

    2 wᵀy + β ‖w‖² − α 1ᵀ log(S w),   w ≥ 0,

over the half-vectorisation ``w = vech(W)``; in matrix form that is
``‖W∘Y‖₁ + (β/2)‖W‖_F² − α 1ᵀ log(W1)`` (the convention of gspbox and the authors' MATLAB code).

``S`` is never built: ``(Sᵀλ)_ij = λ_i + λ_j`` is a broadcast and ``S w = W 1`` a row sum.

Gradient flow (``grad_iterations``): with ``None`` every iteration is recorded by autograd (exact
unrolled gradient, memory ≈ one n² tensor per iteration). With ``k`` the solver first runs up to
``iterations − k`` iterations under ``torch.no_grad`` (with per-item early stopping) and then
exactly ``k`` recorded iterations for every item, so gradients reach ``dist``, ``alpha`` and
``beta`` through the last ``k`` steps only (truncated backprop; the starting dual point is treated
as a constant). Returned :class:`SolverState` tensors are always detached, so warm-starting the
next window never backpropagates into the previous one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, overload

import torch

from identifier.edges import as_batched, check_finite, check_square, offdiag_mask

__all__ = ["SolverState", "dual_init", "objective", "solve_graph"]


@dataclass(frozen=True)
class SolverState:
    """Dual iterate of Algorithm 1 for a batch, enough to resume or warm-start it.

    Attributes:
        lam: (B, n) current dual variables λ_k.
        lam_prev: (B, n) previous dual variables λ_{k−1} (FISTA momentum).
        tau: (B,) momentum scalar τ_{k+1}.
        iterations: (B,) int64 iterations run for each item by the call that returned this state.
        converged: (B,) bool, whether each item met the relative-change test.
    """

    lam: torch.Tensor
    lam_prev: torch.Tensor
    tau: torch.Tensor
    iterations: torch.Tensor
    converged: torch.Tensor

    def restart(self) -> SolverState:
        """Same dual point with the momentum reset (λ_{−1} = λ, τ = 1): use for a new problem."""
        return SolverState(
            self.lam, self.lam.clone(), torch.ones_like(self.tau), self.iterations, self.converged
        )


def _check_param(
    x: float | torch.Tensor, name: str, batch: int, like: torch.Tensor
) -> torch.Tensor:
    t = torch.as_tensor(x, dtype=like.dtype, device=like.device)
    if t.dim() == 0:
        t = t.expand(batch)
    if t.shape != (batch,):
        raise ValueError(f"{name} must be a scalar or have shape ({batch},), got {tuple(t.shape)}")
    check_finite(t, name)
    if bool((t <= 0).any()):
        raise ValueError(f"{name} must be > 0, got {t.detach().min().item()}")
    return t


def _validate(
    dist: torch.Tensor, alpha: float | torch.Tensor, beta: float | torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, bool]:
    if not isinstance(dist, torch.Tensor):
        raise ValueError(f"dist must be a torch.Tensor, got {type(dist).__name__}")
    if dist.dtype not in (torch.float32, torch.float64):
        raise ValueError(f"dist must be float32 or float64, got {dist.dtype}")
    dist3, squeeze = as_batched(dist, "dist")
    check_square(dist3, "dist")
    n = dist3.shape[-1]
    if n < 2:
        raise ValueError(f"dist must describe at least 2 nodes, got n = {n}")
    check_finite(dist3, "dist")
    low = dist3.detach().min().item()
    if low < 0:
        raise ValueError(f"dist must be non-negative (squared distances), got minimum {low}")
    d = dist3.detach()
    asym = (d - d.transpose(1, 2)).abs().amax().item()
    scale = d.abs().amax().item()
    if asym > 16 * torch.finfo(dist3.dtype).eps * max(scale, 1e-30):
        raise ValueError(f"dist must be symmetric, got max |dist - distᵀ| = {asym}")
    a = _check_param(alpha, "alpha", dist3.shape[0], dist3)
    b = _check_param(beta, "beta", dist3.shape[0], dist3)
    return dist3, a, b, squeeze


@torch.no_grad()
def dual_init(dist: torch.Tensor, alpha: torch.Tensor, beta: torch.Tensor) -> torch.Tensor:
    """Deterministic, data-driven dual start (mean-field solution of the KKT conditions).

    At the optimum ``λ_i = α / d_i`` and ``d_i = Σ_j max(0, λ_i + λ_j − 2y_ij)/(2β)``. Assuming
    ``λ_j ≈ λ_i`` gives, per node, ``λ_i Σ_j max(0, λ_i − y_ij) = αβ``, whose left side increases
    in λ_i; it is solved in closed form on the sorted distances of row i (a quadratic per
    interval, first valid interval). Exact for a uniform problem; one sort of each row (only the
    nearest 128 neighbours are considered).

    Args:
        dist: (B, n, n) squared distances.
        alpha: (B,) log-barrier weights.
        beta: (B,) ridge weights.

    Returns:
        (B, n) initial dual variables, positive.
    """
    n = dist.shape[-1]
    k_max = min(n - 1, 128)
    big = torch.full((n,), float("inf"), dtype=dist.dtype, device=dist.device)
    y = dist + torch.diag_embed(big).unsqueeze(0)
    ys = torch.topk(y, k_max + 1 if k_max < n - 1 else k_max, dim=-1, largest=False).values
    if ys.shape[-1] == k_max:  # pad with +inf as the (k_max+1)-th neighbour
        ys = torch.cat([ys, ys.new_full((*ys.shape[:-1], 1), float("inf"))], dim=-1)
    ks = torch.arange(1, k_max + 1, dtype=dist.dtype, device=dist.device)
    cums = ys[..., :k_max].cumsum(-1)  # (B, n, k_max)
    ab = (alpha * beta).view(-1, 1, 1)
    roots = (cums + torch.sqrt(cums * cums + 4.0 * ks * ab)) / (2.0 * ks)
    valid = roots <= ys[..., 1:]
    valid[..., -1] = True
    first = valid.to(torch.int8).argmax(-1, keepdim=True)
    return roots.gather(-1, first).squeeze(-1)


def _primal(omega: torch.Tensor, dist2: torch.Tensor, beta: torch.Tensor, mask: torch.Tensor):
    """W = max(0, (ω_i + ω_j − 2y_ij)/(2β)) with a zero diagonal. Shapes (B,n),(B,n,n),(B,)."""
    pre = omega.unsqueeze(2) + omega.unsqueeze(1) - dist2
    return torch.relu(pre) * mask / (2.0 * beta.view(-1, 1, 1))


def _dual_update(omega, lam, tau, deg, alpha, beta, lip):
    """One dual step from the degree vector; returns (λ_new, τ_new, ω_new). Shapes (B,n)/(B,)."""
    v = deg - lip * omega
    u = 0.5 * (v + torch.sqrt(v * v + 4.0 * alpha * lip))
    lam_new = omega - (deg - u) / lip
    tau_new = 0.5 * (1.0 + torch.sqrt(1.0 + 4.0 * tau * tau))  # (B,)
    omega_new = lam_new + ((tau - 1.0) / tau_new).unsqueeze(-1) * (lam_new - lam)
    return lam_new, tau_new, omega_new


def _rel_change(lam_new: torch.Tensor, lam: torch.Tensor) -> torch.Tensor:
    den = torch.linalg.vector_norm(lam, dim=-1).clamp_min(torch.finfo(lam.dtype).tiny)
    return torch.linalg.vector_norm(lam_new - lam, dim=-1) / den


class _Iterate:
    """Mutable loop variables of Algorithm 1 for a batch (all (B, n) or (B,))."""

    def __init__(self, lam, lam_prev, tau):
        tau_k = torch.sqrt((tau * (tau - 1.0)).clamp_min(0.0))  # invert τ_{k+1} = (1+√(1+4τ_k²))/2
        coef = ((tau_k - 1.0) / tau).unsqueeze(-1)
        self.lam, self.lam_prev, self.tau = lam, lam_prev, tau
        self.omega = lam + coef * (lam - lam_prev)
        self.active = torch.ones(lam.shape[0], dtype=torch.bool, device=lam.device)
        self.iters = torch.zeros(lam.shape[0], dtype=torch.int64, device=lam.device)

    def step(self, deg, alpha, beta, lip, tol: float, last: bool, freeze: bool) -> None:
        lam_new, tau_new, omega_new = _dual_update(
            self.omega, self.lam, self.tau, deg, alpha, beta, lip
        )
        done = (_rel_change(lam_new, self.lam) < tol) & self.active
        upd = self.active.unsqueeze(-1) if freeze else torch.ones_like(self.active).unsqueeze(-1)
        self.iters = self.iters + upd.squeeze(-1).to(torch.int64)
        self.lam_prev = torch.where(upd, self.lam, self.lam_prev)
        self.lam = torch.where(upd, lam_new, self.lam)
        self.tau = torch.where(upd.squeeze(-1), tau_new, self.tau)
        if freeze:
            self.active = self.active & ~done
        if not last:  # keep ω_k (the point of the output w_k) for items that stop now
            keep = self.active.unsqueeze(-1) if freeze else upd
            self.omega = torch.where(keep, omega_new, self.omega)
        self.converged_now = done


@torch.no_grad()
def _run_fast(it: _Iterate, dist2, alpha, beta, lip, iterations: int, tol: float) -> torch.Tensor:
    """No-grad loop with preallocated buffers: ≈4 passes over an n² buffer per iteration."""
    bsz = it.lam.shape[0]
    neg = -dist2
    neg.diagonal(dim1=1, dim2=2).fill_(-float("inf"))
    buf = torch.empty_like(dist2)
    deg = torch.empty_like(it.lam)
    two_beta = 2.0 * beta  # (B, 1)
    converged = torch.zeros(bsz, dtype=torch.bool, device=dist2.device)
    for k in range(iterations):
        torch.add(neg, it.omega.unsqueeze(2), out=buf)
        buf.add_(it.omega.unsqueeze(1)).clamp_(min=0.0)
        torch.sum(buf, dim=-1, out=deg)
        deg.div_(two_beta)
        it.step(deg, alpha, beta, lip, tol, last=k == iterations - 1, freeze=True)
        converged |= it.converged_now
        if not bool(it.active.any()):
            break
    return converged


@overload
def solve_graph(
    dist: torch.Tensor,
    alpha: float | torch.Tensor,
    beta: float | torch.Tensor,
    *,
    iterations: int = ...,
    tol: float = ...,
    state: SolverState | None = ...,
    grad_iterations: int | None = ...,
    return_state: Literal[False] = ...,
) -> torch.Tensor: ...


@overload
def solve_graph(
    dist: torch.Tensor,
    alpha: float | torch.Tensor,
    beta: float | torch.Tensor,
    *,
    iterations: int = ...,
    tol: float = ...,
    state: SolverState | None = ...,
    grad_iterations: int | None = ...,
    return_state: Literal[True],
) -> tuple[torch.Tensor, SolverState]: ...


def solve_graph(
    dist: torch.Tensor,
    alpha: float | torch.Tensor,
    beta: float | torch.Tensor,
    *,
    iterations: int = 2000,
    tol: float = 1e-5,
    state: SolverState | None = None,
    grad_iterations: int | None = None,
    return_state: bool = False,
) -> torch.Tensor | tuple[torch.Tensor, SolverState]:
    """Solve the log-degree graph-learning problem with Algorithm 1, batched and differentiable.

    Args:
        dist: (B, n, n) or (n, n) squared distances ``Y`` (symmetric, non-negative; the diagonal
            is ignored), float32 or float64.
        alpha: scalar or (B,) log-barrier weight α > 0.
        beta: scalar or (B,) ridge weight β > 0 (convention of the module docstring).
        iterations: iteration cap K.
        tol: per-item stop when ``‖λ_k − λ_{k−1}‖/‖λ_{k−1}‖ < tol``; stopped items freeze.
        state: warm start from a previous :class:`SolverState` (same B and n). It is continued
            exactly (momentum included); call ``state.restart()`` first for a changed problem.
            ``None`` starts from :func:`dual_init`.
        grad_iterations: how many final iterations carry gradient (``None`` = all); see the module
            docstring. Ignored when autograd is off or no input requires grad.
        return_state: also return the :class:`SolverState`.

    Returns:
        (B, n, n) (or (n, n)) adjacency ``w_k = max(0, (Sᵀω_k − 2y)/(2β))`` of the last iteration,
        symmetric, non-negative, zero diagonal; and the state if ``return_state``.
    """
    dist3, a, b, squeeze = _validate(dist, alpha, beta)
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    if not tol >= 0:
        raise ValueError(f"tol must be >= 0, got {tol}")
    bsz, n = dist3.shape[0], dist3.shape[-1]
    dist2 = dist3 + dist3.transpose(1, 2)  # = 2Y, exactly symmetric
    lip = ((n - 1) / b).unsqueeze(-1)  # (B, 1)
    a1, b1 = a.unsqueeze(-1), b.unsqueeze(-1)
    if state is None:
        lam0 = dual_init(dist3.detach(), a.detach(), b.detach())
        it = _Iterate(lam0, lam0.clone(), torch.ones_like(a.detach()))
    else:
        if state.lam.shape != (bsz, n):
            raise ValueError(
                f"state.lam must have shape ({bsz}, {n}), got {tuple(state.lam.shape)}"
            )
        it = _Iterate(
            state.lam.detach().to(dist3), state.lam_prev.detach().to(dist3), state.tau.to(dist3)
        )
    needs_grad = torch.is_grad_enabled() and any(
        isinstance(t, torch.Tensor) and t.requires_grad for t in (dist3, a, b)
    )
    mask = offdiag_mask(n, dtype=dist3.dtype, device=dist3.device)
    if not needs_grad:
        converged = _run_fast(it, dist2.detach(), a1, b1, lip, iterations, tol)
        iters = it.iters
    else:
        g = iterations if grad_iterations is None else max(1, min(grad_iterations, iterations))
        converged = torch.zeros(bsz, dtype=torch.bool, device=dist3.device)
        if g < iterations:
            converged = _run_fast(
                it, dist2.detach(), a1.detach(), b1.detach(), lip.detach(), iterations - g, tol
            )
        pre_iters = it.iters
        it.iters = torch.zeros_like(pre_iters)
        it.active = torch.ones_like(it.active)
        freeze = grad_iterations is None
        for k in range(g):
            deg = _primal(it.omega, dist2, b, mask).sum(-1)
            it.step(deg, a1, b1, lip, tol, last=k == g - 1, freeze=freeze)
            converged = converged | it.converged_now
            if freeze and not bool(it.active.any()):
                break
        iters = pre_iters + it.iters
    adj = _primal(it.omega, dist2, b, mask)
    if not bool(torch.isfinite(adj.detach()).all()):
        raise FloatingPointError("solve_graph produced a non-finite adjacency")
    adj = adj.squeeze(0) if squeeze else adj
    if not return_state:
        return adj
    out_state = SolverState(
        it.lam.detach(), it.lam_prev.detach(), it.tau.detach(), iters, converged
    )
    return adj, out_state


def objective(
    adj: torch.Tensor, dist: torch.Tensor, alpha: float | torch.Tensor, beta: float | torch.Tensor
) -> torch.Tensor:
    """Vector objective ``2wᵀy + β‖w‖² − α 1ᵀlog(Sw)`` of Algorithm 1, finite-guarded.

    Args:
        adj: (B, n, n) or (n, n) symmetric adjacency (only i < j is read, via symmetry).
        dist: same shape, squared distances ``Y``.
        alpha: scalar or (B,).
        beta: scalar or (B,).

    Returns:
        (B,) (or scalar) objective. A node of zero degree contributes ``−α log(tiny)`` with
        ``tiny`` the smallest normal number of the dtype (a large finite penalty, never inf).
    """
    adj3, squeeze = as_batched(adj, "adj")
    dist3, _ = as_batched(dist, "dist")
    n = adj3.shape[-1]
    mask = offdiag_mask(n, dtype=adj3.dtype, device=adj3.device)
    a = torch.as_tensor(alpha, dtype=adj3.dtype, device=adj3.device).reshape(-1)
    b = torch.as_tensor(beta, dtype=adj3.dtype, device=adj3.device).reshape(-1)
    w = adj3 * mask
    lin = (w * dist3).sum((-1, -2))  # = 2 wᵀy
    quad = 0.5 * (w * w).sum((-1, -2))  # = ‖w‖²
    deg = w.sum(-1).clamp_min(torch.finfo(adj3.dtype).tiny)
    val = lin + b * quad - a * torch.log(deg).sum(-1)
    return val.squeeze(0) if squeeze else val
