"""Kernels of Algorithm 1: the shared dual update, fused no-grad blocks and lean autograd functions.

Every iteration needs the degree vector ``d_i = Σ_j max(0, ω_i + ω_j − 2y_ij)/(2β)``, the only
O(n²) (dense) or O(n·K) (candidate table) work; the dual update is O(n). Two storage layouts:

* dense: ``neg = −2Y`` of shape (B, n, n) with ``−inf`` on the diagonal;
* table: ``neg`` (B, n, K) holding ``−2y_ij`` for the K candidate neighbours ``nbr`` (B, n, K) of
  each node (padding entries point at the node itself with ``−inf``).

A *block* runs :data:`BLOCK` iterations with per-item freezing done by masks, so it has no Python
control flow and ``torch.compile`` fuses each iteration into one pass over ``neg`` (the
bandwidth bound). :func:`get_block` compiles lazily (only when asked) and caches per backend.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch

BLOCK = 8
"""Iterations per compiled block (amortises the per-call overhead of the compiled function)."""

COMPILE_BACKEND = "inductor"
"""Backend handed to ``torch.compile`` (tests may set ``"eager"`` to skip code generation)."""


class Loop(NamedTuple):
    """Loop variables of Algorithm 1 for a batch: (B, n) vectors and (B, 1) per-item scalars."""

    omega: torch.Tensor  # ω for the next step
    omega_used: torch.Tensor  # ω of the last executed step (the output is w(ω_used))
    lam: torch.Tensor
    lam_prev: torch.Tensor
    tau: torch.Tensor  # (B, 1)
    active: torch.Tensor  # (B, 1) bool
    iters: torch.Tensor  # (B, 1) int64
    converged: torch.Tensor  # (B, 1) bool


def dual_step(
    omega: torch.Tensor, lam: torch.Tensor, tau: torch.Tensor, deg: torch.Tensor,
    alpha: torch.Tensor, lip: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:  # fmt: skip
    """Algorithm 1 lines 3–6 from the degree vector; returns (λ_new, τ_new, ω_new, u).

    ``u = (v + √(v² + 4αL))/2`` is evaluated as ``2αL/(√(v² + 4αL) − v)`` where ``v ≤ 0`` (no
    cancellation); it equals ``α/λ_new``, the degrees the dual point asks for (the KKT target).
    """
    v = deg - lip * omega
    r = torch.sqrt(v * v + 4.0 * alpha * lip)
    u = torch.where(v > 0, 0.5 * (v + r), (2.0 * alpha * lip) / (r - v))
    lam_new = omega - (deg - u) / lip
    tau_new = 0.5 * (1.0 + torch.sqrt(1.0 + 4.0 * tau * tau))
    omega_new = lam_new + ((tau - 1.0) / tau_new) * (lam_new - lam)
    return lam_new, tau_new, omega_new, u


def kkt_small(deg: torch.Tensor, u: torch.Tensor, tol2: torch.Tensor) -> torch.Tensor:
    """(B, 1) whether the relative KKT residual ``√(mean_i (d_i/u_i − 1)²)`` is below tol.

    At the optimum every node's degree equals ``α/λ_i`` (here ``u_i``), so the residual is
    scale-free (it does not change when Y, α and β are rescaled together) and a node left isolated
    contributes 1 to the mean of squares: with ``tol < 1/√n`` "converged" implies no isolated node.
    """
    q = deg / u - 1.0
    return (q * q).mean(-1, keepdim=True) < tol2


def update(
    st: Loop, deg: torch.Tensor, alpha: torch.Tensor, lip: torch.Tensor, tol2: torch.Tensor,
    enabled: torch.Tensor | None, freeze: bool,
) -> Loop:  # fmt: skip
    """One masked iteration. Items stop (freeze) when :func:`kkt_small` holds, if ``freeze``.

    Args:
        st: current loop variables.
        deg: (B, n) degrees at ``st.omega``.
        alpha, lip, tol2: (B, 1) α, L = (n−1)/β (or the restricted bound) and tol².
        enabled: optional 0-d/(B, 1) bool; False makes the step a no-op (tail of a block).
        freeze: stop converged items (no-grad and full unrolling) or keep all running.
    """
    lam_new, tau_new, omega_new, u = dual_step(st.omega, st.lam, st.tau, deg, alpha, lip)
    small = kkt_small(deg, u, tol2)
    upd = st.active if freeze else torch.ones_like(st.active)
    if enabled is not None:
        upd = upd & enabled
    done = small & upd
    active = st.active & ~done if freeze else st.active
    return Loop(
        omega=torch.where(upd & active, omega_new, st.omega),
        omega_used=torch.where(upd, st.omega, st.omega_used),
        lam=torch.where(upd, lam_new, st.lam),
        lam_prev=torch.where(upd, st.lam, st.lam_prev),
        tau=torch.where(upd, tau_new, st.tau),
        active=active,
        iters=st.iters + upd.to(st.iters.dtype),
        converged=st.converged | done,
    )


def dense_degree(neg: torch.Tensor, omega: torch.Tensor, inv2b: torch.Tensor) -> torch.Tensor:
    """(B, n, n) −2Y (−inf diagonal), (B, n) ω, (B, 1) 1/(2β) -> (B, n) degrees."""
    return torch.relu((omega.unsqueeze(-1) + omega.unsqueeze(-2)) + neg).sum(-1) * inv2b


def table_degree(
    neg: torch.Tensor, nbr: torch.Tensor, omega: torch.Tensor, inv2b: torch.Tensor
) -> torch.Tensor:
    """(B, n, K) −2y, (B, n, K) neighbour ids, (B, n) ω, (B, 1) 1/(2β) -> (B, n) degrees."""
    bsz, n, k = nbr.shape
    om_j = torch.gather(omega, 1, nbr.reshape(bsz, n * k)).view(bsz, n, k)
    return torch.relu((omega.unsqueeze(-1) + om_j) + neg).sum(-1) * inv2b


def dense_block(neg, inv2b, alpha, lip, tol2, left, *state):
    """:data:`BLOCK` masked iterations on the dense layout; ``left`` = iterations still allowed."""
    st = Loop(*state)
    for j in range(BLOCK):
        st = update(st, dense_degree(neg, st.omega, inv2b), alpha, lip, tol2, left > j, True)
    return tuple(st)


def table_block(neg, nbr, inv2b, alpha, lip, tol2, left, *state):
    """:data:`BLOCK` masked iterations on the candidate-table layout."""
    st = Loop(*state)
    for j in range(BLOCK):
        deg = table_degree(neg, nbr, st.omega, inv2b)
        st = update(st, deg, alpha, lip, tol2, left > j, True)
    return tuple(st)


_CACHE: dict[tuple[str, str], Callable[..., tuple[torch.Tensor, ...]]] = {}


def get_block(kind: str) -> Callable[..., tuple[torch.Tensor, ...]]:
    """The ``torch.compile``'d block for ``kind`` in {"dense", "table"} (compiled on first use).

    Shapes are dynamic, so one compilation serves every n (and B > 1); float32 and float64 are
    compiled separately. The first call of each costs seconds (cached on disk by torch after).
    """
    key = (kind, COMPILE_BACKEND)
    if key not in _CACHE:
        fn = dense_block if kind == "dense" else table_block
        _CACHE[key] = torch.compile(fn, dynamic=True, fullgraph=True, backend=COMPILE_BACKEND)
    return _CACHE[key]


class DenseDegree(torch.autograd.Function):
    """Degrees ``d = rowsum(max(0, ω_i+ω_j−2y_ij))/(2β)`` saving only a bool mask (1 B per pair).

    Inputs: ω (B, n), 2Y (B, n, n) (exactly symmetric), 1/(2β) (B, 1). The diagonal is excluded.
    """

    @staticmethod
    def forward(ctx, omega, dist2, inv2b):
        pre = (omega.unsqueeze(-1) + omega.unsqueeze(-2)) - dist2
        pre.clamp_(min=0.0).diagonal(dim1=1, dim2=2).zero_()
        rows = pre.sum(-1)
        mask = pre > 0
        ctx.save_for_backward(mask, rows, inv2b)
        return rows * inv2b

    @staticmethod
    def backward(ctx, grad):
        mask, rows, inv2b = ctx.saved_tensors
        gi = grad * inv2b  # (B, n)
        g_omega = g_dist = g_inv = None
        if ctx.needs_input_grad[0]:
            mf = mask.to(gi.dtype)
            col = torch.bmm(mf.transpose(1, 2), gi.unsqueeze(-1)).squeeze(-1)
            g_omega = gi * mf.sum(-1) + col
        if ctx.needs_input_grad[1]:
            g_dist = torch.where(mask, -gi.unsqueeze(-1), 0.0)
        if ctx.needs_input_grad[2]:
            g_inv = (grad * rows).sum(-1, keepdim=True)
        return g_omega, g_dist, g_inv


class DensePrimal(torch.autograd.Function):
    """``W = max(0, ω_i+ω_j−2y_ij)/(2β)`` with a zero diagonal, saving only W (for the read-out)."""

    @staticmethod
    def forward(ctx, omega, dist2, inv2b):
        pre = (omega.unsqueeze(-1) + omega.unsqueeze(-2)) - dist2
        pre.clamp_(min=0.0).diagonal(dim1=1, dim2=2).zero_()
        w = pre.mul_(inv2b.unsqueeze(-1))
        ctx.save_for_backward(w, inv2b)
        return w

    @staticmethod
    def backward(ctx, grad):
        w, inv2b = ctx.saved_tensors
        mask = w > 0
        gm = torch.where(mask, grad, 0.0) * inv2b.unsqueeze(-1)
        g_omega = g_dist = g_inv = None
        if ctx.needs_input_grad[0]:
            g_omega = gm.sum(-1) + gm.sum(-2)
        if ctx.needs_input_grad[1]:
            g_dist = -gm
        if ctx.needs_input_grad[2]:
            g_inv = (grad * w).sum((-1, -2)).unsqueeze(-1) / inv2b
        return g_omega, g_dist, g_inv
