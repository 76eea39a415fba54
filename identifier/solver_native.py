"""Algorithm 1 in the native kernels (``identifier/csrc``): no-grad loops, and the unrolled
iterations with their backward pass as one autograd function.

Dense layout (see :mod:`identifier.solver_kernels`): ``neg = −2Y`` (B, n, n) with ``−inf`` on the
diagonal. The native loop is :func:`identifier.solver_kernels.update` operation for operation;
only the summation order of the degree row sums differs (it sweeps the upper triangle, each pair
once, four rows at a time). The differentiable path records, per unrolled iteration, the ω it
used and the raw degree sums at it (2·n numbers, not n² bytes), and its backward pass recomputes
each iteration's pair mask from ``neg``; gradients are those of the eager unrolled loop.
"""

from __future__ import annotations

import torch

from identifier import native
from identifier import solver_kernels as K

__all__ = ["NativeUnrolled", "dense_readout", "dense_run", "solve_dense", "table_run"]


def _loop_copy(st: K.Loop) -> K.Loop:
    return K.Loop(*(t.detach().contiguous().clone() for t in st))


def _scalars(dtype: torch.dtype, *ts: torch.Tensor) -> list[torch.Tensor]:
    return [t.detach().to(dtype).contiguous() for t in ts]


@torch.no_grad()
def dense_run(
    neg: torch.Tensor, inv2b: torch.Tensor, alpha: torch.Tensor, lip: torch.Tensor,
    tol2: torch.Tensor, iterations: int, st: K.Loop, *, freeze: bool = True, tape: bool = False,
    inplace: bool = False,
) -> tuple[K.Loop, torch.Tensor | None, torch.Tensor | None]:  # fmt: skip
    """Up to ``iterations`` iterations (``freeze``: converged items stop; else all run them all).

    Args:
        neg: (B, n, n) ``−2Y``, contiguous.
        inv2b, alpha, lip, tol2: (B, 1) 1/(2β), α, L, tol².
        iterations: iteration cap.
        st: loop variables (not modified, unless ``inplace``: then they must be contiguous and
            owned by the caller, and are updated and returned).
        freeze: stop items at convergence (no-grad loop, full unrolling) or run every item for
            exactly ``iterations`` (the recorded tail of ``grad_iterations``).
        tape: also return the (B, iterations, n) ω and raw degree sums of every executed step.

    Returns:
        (new loop variables, tape ω or None, tape raw degrees or None).
    """
    bsz, n = st.omega.shape
    out = st if inplace else _loop_copy(st)
    c, a, lp, t2 = _scalars(neg.dtype, inv2b, alpha, lip, tol2)
    t_om = t_raw = None
    if tape:
        t_om = torch.zeros(bsz, iterations, n, dtype=neg.dtype)
        t_raw = torch.zeros(bsz, iterations, n, dtype=neg.dtype)
    native.call("dense_run", neg.dtype, neg, bsz, n, c, a, lp, t2, iterations, int(freeze),
                *out, t_om, t_raw)  # fmt: skip
    return out, t_om, t_raw


@torch.no_grad()
def dense_readout(neg: torch.Tensor, omega: torch.Tensor, inv2b: torch.Tensor) -> torch.Tensor:
    """(B, n, n) ``W = max(0, ω_i + ω_j − 2y_ij)/(2β)``, zero diagonal (one pass over ``neg``)."""
    bsz, n = omega.shape
    w = torch.empty_like(neg)
    (c,) = _scalars(neg.dtype, inv2b)
    native.call("dense_readout", neg.dtype, neg, bsz, n, omega.contiguous(), c, w)
    return w


class NativeUnrolled(torch.autograd.Function):
    """Recorded iterations + read-out in native code; backward through them in native code.

    Inputs: ``dist`` (B, n, n) Y (only for its gradient, which is symmetric with a zero
    diagonal), ``alpha``, ``inv2b``, ``lip`` (B, 1) with autograd; then the constant ``neg``,
    ``tol2``, the step count, ``freeze`` and the starting :class:`~identifier.solver_kernels.Loop`
    (a constant: gradients do not flow into the dual start). Outputs: the adjacency, then the
    eight final loop tensors (not differentiable).
    """

    @staticmethod
    def forward(ctx, dist, alpha, inv2b, lip, neg, tol2, steps, freeze, st):
        tau0 = st.tau.clone()
        out, t_om, t_raw = dense_run(neg, inv2b, alpha, lip, tol2, steps, st, freeze=freeze,
                                     tape=True, inplace=True)  # fmt: skip
        adj = dense_readout(neg, out.omega_used, inv2b)
        ctx.save_for_backward(neg, alpha, inv2b, lip, tau0, out.iters, t_om, t_raw)
        ctx.mark_non_differentiable(*out)
        return (adj, *out)

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, g_adj, *_):
        neg, alpha, inv2b, lip, tau0, iters, t_om, t_raw = ctx.saved_tensors
        bsz, steps, n = t_om.shape
        dtype = neg.dtype
        gs = (g_adj + g_adj.transpose(1, 2)).to(dtype).contiguous()
        g_y = torch.empty_like(neg)
        grads = torch.zeros(bsz, 3, dtype=dtype)
        c, a, lp, tau = _scalars(dtype, inv2b, alpha, lip, tau0)
        counts = iters.reshape(-1).contiguous()
        native.call("dense_backward", dtype, neg, bsz, n, c, a, lp, tau, counts, t_om, t_raw,
                    steps, gs, g_y, grads)  # fmt: skip
        need = ctx.needs_input_grad
        shape = alpha.shape
        return (
            g_y if need[0] else None,
            grads[:, 1].view(shape).to(alpha.dtype) if need[1] else None,
            grads[:, 0].view(shape).to(inv2b.dtype) if need[2] else None,
            grads[:, 2].view(shape).to(lip.dtype) if need[3] else None,
            None, None, None, None, None,
        )  # fmt: skip


def solve_dense(
    st: K.Loop, neg: torch.Tensor, dist: torch.Tensor, alpha: torch.Tensor, inv2b: torch.Tensor,
    lip: torch.Tensor, tol2: torch.Tensor, *, iterations: int, grad_iterations: int | None,
    needs_grad: bool,
) -> tuple[K.Loop, torch.Tensor, torch.Tensor]:  # fmt: skip
    """The dense solve of :func:`identifier.solve_graph` natively: (loop, iterations, adjacency).

    Same schedule as :func:`identifier.solver_state.drive`: without gradient one frozen loop;
    with it, a no-grad prefix of ``iterations − g`` frozen iterations and then ``g`` recorded ones
    (all of them, each item stopping at convergence, when ``grad_iterations`` is None).
    ``st`` is updated in place (it must be owned: :func:`identifier.solver_state.start` makes it).
    """
    if not needs_grad:
        st, _, _ = dense_run(neg, inv2b, alpha, lip, tol2, iterations, st, inplace=True)
        return st, st.iters, dense_readout(neg, st.omega_used, inv2b)
    g = iterations if grad_iterations is None else max(1, min(grad_iterations, iterations))
    if g < iterations:
        st, _, _ = dense_run(neg, inv2b, alpha, lip, tol2, iterations - g, st, inplace=True)
    pre = st.iters.clone()
    st.iters.zero_()
    st.active.fill_(True)
    adj, *rest = NativeUnrolled.apply(dist, alpha, inv2b, lip, neg, tol2, g,
                                      grad_iterations is None, st)  # fmt: skip
    out = K.Loop(*rest)
    return out, pre + out.iters, adj


@torch.no_grad()
def table_run(
    rowptr: torch.Tensor, col: torch.Tensor, neg: torch.Tensor, inv2b: torch.Tensor,
    alpha: torch.Tensor, lip: torch.Tensor, tol2: torch.Tensor, iterations: int, st: K.Loop,
) -> K.Loop:  # fmt: skip
    """No-grad frozen iterations on the candidate CSR (``rowptr`` (B·n+1) int64, ``col`` int32
    local ids, ``neg`` = −2y per entry, −inf for padding)."""
    bsz, n = st.omega.shape
    out = _loop_copy(st)
    c, a, lp, t2 = _scalars(neg.dtype, inv2b, alpha, lip, tol2)
    native.call("table_run", neg.dtype, rowptr, col, neg, bsz, n, c, a, lp, t2, iterations, *out)
    return out
