"""Solver state, the data-driven dual start, and the iteration driver shared by both solvers."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import torch

from identifier import solver_kernels as K
from identifier.edges import check_finite

__all__ = ["SolverState", "drive", "finish_state", "mean_field_init", "run_loop", "start"]


@dataclass(frozen=True)
class SolverState:
    """Dual iterate of Algorithm 1 for a batch, enough to resume or warm-start it.

    Attributes:
        lam: (B, n) current dual variables λ_k.
        lam_prev: (B, n) previous dual variables λ_{k−1} (FISTA momentum).
        tau: (B,) momentum scalar τ_{k+1}.
        iterations: (B,) int64 iterations run for each item by the call that returned this state.
        converged: (B,) bool, whether each item met the relative KKT test
            (:func:`identifier.solver_kernels.kkt_small`).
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


@torch.no_grad()
def mean_field_init(ys: torch.Tensor, alpha: torch.Tensor, beta: torch.Tensor) -> torch.Tensor:
    """Deterministic dual start from each node's sorted neighbour distances (mean-field KKT).

    At the optimum ``λ_i = α / d_i`` and ``d_i = Σ_j max(0, λ_i + λ_j − 2y_ij)/(2β)``. Assuming
    ``λ_j ≈ λ_i`` gives, per node, ``λ_i Σ_j max(0, λ_i − y_ij) = αβ``, whose left side increases
    in λ_i; it is solved in closed form on the sorted distances (a quadratic per interval, first
    valid interval). Exact for a uniform problem.

    Args:
        ys: (B, n, m+1) each node's m nearest squared distances, ascending, then one more entry
            (+inf when there is none).
        alpha: (B,) log-barrier weights.
        beta: (B,) ridge weights.

    Returns:
        (B, n) initial dual variables, positive and finite.
    """
    m = ys.shape[-1] - 1
    ks = torch.arange(1, m + 1, dtype=ys.dtype, device=ys.device)
    cums = ys[..., :m].clamp_max(torch.finfo(ys.dtype).max / (4 * m)).cumsum(-1)
    ab = (alpha * beta).view(-1, 1, 1)
    roots = (cums + torch.sqrt(cums * cums + 4.0 * ks * ab)) / (2.0 * ks)
    valid = roots <= ys[..., 1:]
    valid[..., -1] = True
    first = valid.to(torch.int8).argmax(-1, keepdim=True)
    return roots.gather(-1, first).squeeze(-1)


def start_loop(lam: torch.Tensor, lam_prev: torch.Tensor, tau: torch.Tensor) -> K.Loop:
    """Loop variables from (B, n) λ_k, λ_{k−1} and (B,) τ_{k+1} (ω from inverting the τ-rule).

    Every returned tensor is new and contiguous (the native loop updates them in place).
    """
    tau1 = tau.unsqueeze(-1).clone()
    tau_k = torch.sqrt((tau1 * (tau1 - 1.0)).clamp_min(0.0))
    omega = (lam + ((tau_k - 1.0) / tau1) * (lam - lam_prev)).contiguous()
    bsz = lam.shape[0]
    flag = torch.ones(bsz, 1, dtype=torch.bool, device=lam.device)
    iters = torch.zeros(bsz, 1, dtype=torch.int64, device=lam.device)
    own = torch.contiguous_format
    return K.Loop(omega, omega.clone(), lam.clone(memory_format=own),
                  lam_prev.clone(memory_format=own), tau1, flag, iters, ~flag)  # fmt: skip


_COMPILE_FAILED: set[str] = set()


@torch.no_grad()
def run_loop(
    st: K.Loop,
    degree: Callable[[torch.Tensor], torch.Tensor],
    block: tuple[str, tuple[torch.Tensor, ...]] | None,
    alpha: torch.Tensor,
    lip: torch.Tensor,
    tol2: torch.Tensor,
    iterations: int,
) -> K.Loop:
    """Run up to ``iterations`` no-grad iterations with per-item freezing.

    Args:
        st: loop variables.
        degree: eager (B, n) ω -> (B, n) degrees (the fallback path).
        block: ``(kind, leading args)`` to use the compiled block of :mod:`solver_kernels`, or
            None for the eager loop. A compile failure warns once and falls back to eager.
        alpha, lip, tol2: (B, 1).
        iterations: iteration cap.
    """
    if block is not None and block[0] not in _COMPILE_FAILED:
        kind, lead = block
        try:
            fn = K.get_block(kind)
            done = 0
            while done < iterations and bool(st.active.any()):
                left = torch.tensor(iterations - done, device=alpha.device)
                st = K.Loop(*fn(*lead, alpha, lip, tol2, left, *st))
                done += K.BLOCK
            return st
        except Exception as exc:  # any compiler failure: fall back to eager
            _COMPILE_FAILED.add(kind)
            warnings.warn(
                f"torch.compile of the solver failed ({exc!r}); using eager mode", stacklevel=3
            )
    all_active = bool(st.active.all())
    for _ in range(iterations):
        if not all_active:
            if not bool(st.active.any()):
                break
            st = K.update(st, degree(st.omega), alpha, lip, tol2, None, True)
            continue
        # Fast path while no item has stopped: the masked update without its 6 torch.where.
        deg = degree(st.omega)
        lam_new, tau_new, omega_new, u = K.dual_step(st.omega, st.lam, st.tau, deg, alpha, lip)
        if bool(K.kkt_small(deg, u, tol2).any()):  # someone converges: the general (same) update
            st = K.update(st, deg, alpha, lip, tol2, None, True)
            all_active = False
            continue
        st = K.Loop(omega_new, st.omega, lam_new, st.lam, tau_new, st.active, st.iters + 1,
                    st.converged)  # fmt: skip
    return st


def start(
    state: SolverState | None, shape: tuple[int, int], init: Callable[[], torch.Tensor],
    like: torch.Tensor,
) -> K.Loop:  # fmt: skip
    """Loop variables from a warm start (validated) or from ``init()`` (a (B, n) dual start)."""
    if state is None:
        lam0 = init()
        return start_loop(lam0, lam0, torch.ones_like(lam0[:, 0]))
    if state.lam.shape != shape:
        raise ValueError(f"state.lam must have shape {shape}, got {tuple(state.lam.shape)}")
    lam = state.lam.detach().to(like)
    lam_prev = state.lam_prev.detach().to(like)
    tau = state.tau.detach().to(like)
    if not bool(
        torch.isfinite(torch.cat([lam.flatten(), lam_prev.flatten(), tau.flatten()])).all()
    ):
        for name, t in (("state.lam", lam), ("state.lam_prev", lam_prev), ("state.tau", tau)):
            check_finite(t, name)
    return start_loop(lam, lam_prev, tau)


def drive(
    st: K.Loop,
    *,
    needs_grad: bool,
    iterations: int,
    grad_iterations: int | None,
    degree_nograd: Callable[[torch.Tensor], torch.Tensor],
    degree_grad: Callable[[torch.Tensor], torch.Tensor],
    block: tuple[str, tuple[torch.Tensor, ...]] | None,
    alpha: torch.Tensor,
    lip: torch.Tensor,
    tol2: torch.Tensor,
    nograd_loop: Callable[[K.Loop, int], K.Loop] | None = None,
) -> tuple[K.Loop, torch.Tensor]:
    """No-grad iterations, then the recorded ones (module docstring); returns (loop, iters).

    ``nograd_loop(st, k)``, when given, runs the no-grad iterations instead of :func:`run_loop`
    (the native kernels).
    """

    def free(s: K.Loop, k: int) -> K.Loop:
        if nograd_loop is not None:
            return nograd_loop(s, k)
        return run_loop(s, degree_nograd, block, alpha.detach(), lip.detach(), tol2, k)

    if not needs_grad:
        st = free(st, iterations)
        return st, st.iters
    g = iterations if grad_iterations is None else max(1, min(grad_iterations, iterations))
    if g < iterations:
        st = free(st, iterations - g)
    pre = st.iters
    ones = torch.ones_like(st.active)
    st = st._replace(iters=torch.zeros_like(pre), active=ones)
    freeze = grad_iterations is None
    for _ in range(g):
        st = K.update(st, degree_grad(st.omega), alpha, lip, tol2, None, freeze)
        if freeze and not bool(st.active.any()):
            break
    return st, pre + st.iters


def finish_state(st: K.Loop, iters: torch.Tensor) -> SolverState:
    """Detached :class:`SolverState` from the loop variables."""
    return SolverState(
        st.lam.detach(),
        st.lam_prev.detach(),
        st.tau.detach().squeeze(-1),
        iters.squeeze(-1),
        st.converged.squeeze(-1),
    )
