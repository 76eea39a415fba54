"""Algorithm 1 of the paper: accelerated dual proximal gradient for the log-degree graph model.

Convention (SPEC §4): Algorithm 1 exactly as printed, ``w = max(0, (Sᵀω − 2y)/(2β))`` and
``L = (n−1)/β``. It minimises the vector objective

    2 wᵀy + β ‖w‖² − α 1ᵀ log(S w),   w ≥ 0,

over the half-vectorisation ``w = vech(W)``; in matrix form that is
``‖W∘Y‖₁ + (β/2)‖W‖_F² − α 1ᵀ log(W1)`` (the convention of gspbox and the authors' MATLAB code).

``S`` is never built: ``(Sᵀλ)_ij = λ_i + λ_j`` is a broadcast and ``S w = W 1`` a row sum.

Back-ends (``method``): ``"cpp"`` runs the loop in the native kernels of
:mod:`identifier.solver_native` (built at install time; one pass over the upper triangle of
``2Y`` per iteration, and the recorded iterations' forward and backward passes as one autograd
function); ``"eager"`` runs torch operations on pre-allocated buffers (≈4 passes over an n²
buffer per iteration); ``"compile"`` runs ``torch.compile``'d blocks of
:data:`~identifier.solver_kernels.BLOCK` iterations (the recorded iterations stay eager).
``"auto"`` (the default) is ``"cpp"`` on CPU tensors when the native library is available and
``"eager"`` otherwise (CUDA tensors, or no compiler: then with one warning). All give the same
iterates up to the summation order of the row sums.

Stopping test (every back-end): an item stops when its relative KKT residual
``√(mean_i (d_i/u_i − 1)²)`` is below ``tol``, where ``d`` are the degrees of the graph the
iteration reads out and ``u_i = α/λ_i`` the degrees the dual point asks for (equal at the
optimum). It is scale-free, unlike a relative change of λ (whose step ``1/L`` does not follow the
units of Y), and a node left isolated contributes 1 to the mean of squares.

Gradient flow (``grad_iterations``): with ``None`` every iteration is recorded by autograd (exact
unrolled gradient; a custom autograd function saves only a bool mask, ≈1 byte per pair per
iteration). With ``k`` the solver first runs up to
``iterations − k`` iterations under ``torch.no_grad`` (with per-item early stopping) and then
exactly ``k`` recorded iterations for every item, so gradients reach ``dist``, ``alpha`` and
``beta`` through the last ``k`` steps only (truncated backprop; the starting dual point is treated
as a constant). Returned :class:`SolverState` tensors are always detached, so warm-starting the
next window never backpropagates into the previous one.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable
from typing import Literal, overload

import torch

from identifier import solver_kernels as K
from identifier import solver_native
from identifier.edges import as_batched, offdiag_mask
from identifier.solver_input import METHODS, Method, resolve_method, validate
from identifier.solver_state import (
    SolverState,
    drive,
    finish_state,
    mean_field_init,
    start,
)

__all__ = ["METHODS", "Method", "SolverState", "dual_init", "objective", "solve_graph"]


@torch.no_grad()
def dual_init(dist: torch.Tensor, alpha: torch.Tensor, beta: torch.Tensor) -> torch.Tensor:
    """Deterministic, data-driven dual start (see :func:`~identifier.solver_state.mean_field_init`).

    Uses each node's 128 nearest neighbours (one partial sort of each row).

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
    return mean_field_init(ys, alpha, beta)


def _eager_dense(neg: torch.Tensor, inv2b: torch.Tensor) -> Callable[[torch.Tensor], torch.Tensor]:
    """No-grad degree function on pre-allocated buffers (4 passes over an n² buffer)."""
    buf = torch.empty_like(neg)
    deg = torch.empty(neg.shape[:-1], dtype=neg.dtype, device=neg.device)

    def degree(omega: torch.Tensor) -> torch.Tensor:
        torch.add(neg, omega.unsqueeze(2), out=buf)
        buf.add_(omega.unsqueeze(1)).clamp_(min=0.0)
        torch.sum(buf, dim=-1, out=deg)
        return deg * inv2b

    return degree


def _solve_torch(
    st: K.Loop, neg: torch.Tensor, dist3: torch.Tensor, a1: torch.Tensor, inv2b: torch.Tensor,
    lip: torch.Tensor, tol2: torch.Tensor, iterations: int, grad_iterations: int | None,
    needs_grad: bool, compiled: bool,
) -> tuple[K.Loop, torch.Tensor, torch.Tensor]:  # fmt: skip
    """The eager / ``torch.compile`` back-ends of :func:`solve_graph`: (loop, iterations, adj)."""
    inv2b_c = inv2b.detach()
    dist2 = dist3 + dist3.transpose(1, 2)  # = 2Y, with autograd
    st, iters = drive(
        st,
        needs_grad=needs_grad,
        iterations=iterations,
        grad_iterations=grad_iterations,
        degree_nograd=_eager_dense(neg, inv2b_c),
        degree_grad=lambda om: K.DenseDegree.apply(om, dist2, inv2b),
        block=("dense", (neg, inv2b_c)) if compiled else None,
        alpha=a1,
        lip=lip,
        tol2=tol2,
    )
    if needs_grad:
        return st, iters, K.DensePrimal.apply(st.omega_used, dist2, inv2b)
    with torch.no_grad():
        return st, iters, K.DensePrimal.apply(st.omega_used, dist2, inv2b_c)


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
    method: Method = ...,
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
    method: Method = ...,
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
    method: Method = "auto",
    return_state: bool = False,
) -> torch.Tensor | tuple[torch.Tensor, SolverState]:
    """Solve the log-degree graph-learning problem with Algorithm 1, batched and differentiable.

    The one entry to the dense solver; ``method`` picks the back-end. Its public twin
    :func:`identifier.solve_graph_knn` solves the same problem restricted to each node's k′
    nearest candidates (O(n·k′) memory, a sparse result), with the same ``method`` argument.

    Args:
        dist: (B, n, n) or (n, n) squared distances ``Y`` (symmetric, non-negative; the diagonal
            is ignored), float32 or float64.
        alpha: scalar or (B,) log-barrier weight α > 0.
        beta: scalar or (B,) ridge weight β > 0 (convention of the module docstring).
        iterations: iteration cap K.
        tol: per-item stop when the relative KKT residual (module docstring) is below ``tol``;
            stopped items freeze. ``converged`` in the state says which items met it.
        state: warm start from a previous :class:`SolverState` (same B and n). It is continued
            exactly (momentum included); call ``state.restart()`` first for a changed problem.
            ``None`` starts from :func:`dual_init`.
        grad_iterations: how many final iterations carry gradient (``None`` = all); see the module
            docstring. Ignored when autograd is off or no input requires grad.
        method: ``"auto"`` (default), ``"cpp"``, ``"eager"`` or ``"compile"`` (module
            docstring). ``"cpp"`` raises ``RuntimeError`` where the native library is unavailable
            and ``ValueError`` for CUDA tensors. ``"compile"`` compiles on its first call per
            dtype (seconds) and falls back to eager with a warning if compilation fails; up to
            ``BLOCK − 1`` surplus iterations are computed and discarded, never applied.
        return_state: also return the :class:`SolverState`.

    Returns:
        (B, n, n) (or (n, n)) adjacency ``w_k = max(0, (Sᵀω_k − 2y)/(2β))`` of the last iteration,
        symmetric, non-negative, zero diagonal; and the state if ``return_state``.
    """
    device = dist.device if isinstance(dist, torch.Tensor) else torch.device("cpu")
    backend = resolve_method(method, device)
    dist3, a, b, squeeze, neg = validate(dist, alpha, beta, backend == "cpp")
    _check_run(iterations, tol)
    adj, st = _solve(dist3, a, b, neg, state, iterations, tol, grad_iterations, backend)
    if not bool(torch.isfinite(adj.detach()).all()):
        raise FloatingPointError("solve_graph produced a non-finite adjacency")
    adj = adj.squeeze(0) if squeeze else adj
    return (adj, st) if return_state else adj


def _check_run(iterations: object, tol: object) -> None:
    if not isinstance(iterations, numbers.Integral) or isinstance(iterations, bool):
        raise ValueError(f"iterations must be an int >= 1, got {iterations!r}")
    if iterations < 1:
        raise ValueError(f"iterations must be an int >= 1, got {iterations!r}")
    if not tol >= 0:  # type: ignore[operator]
        raise ValueError(f"tol must be >= 0, got {tol}")


def _solve(
    dist3: torch.Tensor, a: torch.Tensor, b: torch.Tensor, neg: torch.Tensor | None,
    state: SolverState | None, iterations: int, tol: float, grad_iterations: int | None,
    backend: str,
) -> tuple[torch.Tensor, SolverState]:  # fmt: skip
    """Run the checked problem on ``backend``: the (B, n, n) adjacency and the final state."""
    bsz, n = dist3.shape[0], dist3.shape[-1]
    lip = ((n - 1) / b).unsqueeze(-1)  # (B, 1)
    a1, inv2b = a.unsqueeze(-1), (0.5 / b).unsqueeze(-1)
    tol2 = torch.full((bsz, 1), tol * tol, dtype=dist3.dtype, device=dist3.device)
    st = start(state, (bsz, n), lambda: dual_init(dist3.detach(), a.detach(), b.detach()), dist3)
    needs_grad = torch.is_grad_enabled() and any(
        isinstance(t, torch.Tensor) and t.requires_grad for t in (dist3, a, b)
    )
    if neg is None:
        with torch.no_grad():
            neg = -(dist3 + dist3.transpose(1, 2))  # −2Y, exactly symmetric
            neg.diagonal(dim1=1, dim2=2).fill_(-float("inf"))
    if backend == "cpp":
        st, iters, adj = solver_native.solve_dense(
            st, neg, dist3, a1, inv2b, lip, tol2, iterations=iterations,
            grad_iterations=grad_iterations, needs_grad=needs_grad,
        )  # fmt: skip
    else:
        st, iters, adj = _solve_torch(
            st, neg, dist3, a1, inv2b, lip, tol2, iterations, grad_iterations, needs_grad,
            backend == "compile",
        )  # fmt: skip
    return adj, finish_state(st, iters)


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
