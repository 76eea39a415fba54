"""kNN-restricted Algorithm 1 (Kalofolias & Perraudin 2019): learn only candidate edges.

Each robot's k′ nearest neighbours (symmetrised: an edge when either end picks the other) are the
only edges learned; all others are fixed at zero. Algorithm 1 runs unchanged on that edge set
with S restricted to it and ``L = max_{(i,j)∈E}(c_i + c_j)/(2β) ≥ ‖S_E‖²/(2β)`` (c the candidate
degrees; the complete graph gives Algorithm 1's ``(n−1)/β``). Storage is a (B, n, K) table of
``−2y_ij`` and neighbour ids (K the largest candidate degree), so memory is O(n·k′).

With a target degree k instead of (α, β), θ is set in closed form from the sorted candidate
distances (:func:`theta_for_degree`) and ``α = β = 1/θ`` (scale invariance: (α, β, Y) solves
like (1, 1, θY) with θ = 1/√(αβ) and weights scaled by √(α/β) = 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from identifier import knn_native, solver_native
from identifier import solver_kernels as K
from identifier.edges import check_finite
from identifier.knn_table import candidates, table, table_slots
from identifier.solver_input import Method, resolve_method
from identifier.solver_state import SolverState, drive, finish_state, mean_field_init, start

__all__ = ["SparseGraph", "solve_graph_knn", "theta_for_degree", "to_dense"]


@dataclass(frozen=True)
class SparseGraph:
    """Result of :func:`solve_graph_knn`.

    Attributes:
        edge_index: (2, E) int64 node ids ``b·n + i`` (batch item b), first row < second row.
        weight: (E,) learned weights (≥ 0; zeros are kept: the candidate set is the support).
        num_nodes: n.
        batch_size: B.
        alpha: (B,) α used. beta: (B,) β used.
        state: the solver's final :class:`SolverState` (detached), for warm starts.
        batched: whether the input had a batch axis (for :func:`to_dense`).
    """

    edge_index: torch.Tensor
    weight: torch.Tensor
    num_nodes: int
    batch_size: int
    alpha: torch.Tensor
    beta: torch.Tensor
    state: SolverState
    batched: bool


def to_dense(graph: SparseGraph) -> torch.Tensor:
    """(B, n, n) (or (n, n) for unbatched input) symmetric adjacency of a :class:`SparseGraph`."""
    n, bsz = graph.num_nodes, graph.batch_size
    flat = graph.weight.new_zeros(bsz * n * n)
    i, j = graph.edge_index
    b = i // n
    flat = flat.index_put((b * n * n + (i % n) * n + j % n,), graph.weight)
    flat = flat.index_put((b * n * n + (j % n) * n + i % n,), graph.weight)
    adj = flat.view(bsz, n, n)
    return adj if graph.batched else adj[0]


@torch.no_grad()
def theta_for_degree(ys: torch.Tensor, k: int) -> torch.Tensor:
    """Sparsity scale θ for an average degree ≈ k (α = β = 1 on θY; own mean-field derivation).

    With ``λ_j ≈ λ_i`` node i keeps exactly its k nearest edges iff
    ``1/√(y_{k+1}(k·y_{k+1} − S_k)) ≤ θ < 1/√(y_k(k·y_k − S_k))`` (``S_k`` the sum of its k
    smallest distances); θ is the geometric mean over nodes of each interval's geometric centre.

    Args:
        ys: (B, n, m) each node's nearest squared distances, ascending, m ≥ k + 1.
        k: target degree, ≥ 1.

    Returns:
        (B,) θ > 0.
    """
    if not 1 <= k < ys.shape[-1]:
        raise ValueError(f"degree must satisfy 1 <= degree < {ys.shape[-1]}, got {k}")
    tiny = torch.finfo(ys.dtype).tiny
    s_k = ys[..., :k].sum(-1)
    y_k, y_k1 = ys[..., k - 1], ys[..., k]
    log_lo = -0.5 * torch.log((y_k1 * (k * y_k1 - s_k)).clamp_min(tiny))
    hi_arg = y_k * (k * y_k - s_k)
    log_hi = torch.where(hi_arg > tiny, -0.5 * torch.log(hi_arg.clamp_min(tiny)), log_lo)
    ok = torch.isfinite(log_lo) & torch.isfinite(log_hi)
    mid = torch.where(ok, 0.5 * (log_lo + log_hi), 0.0)
    return torch.exp(mid.sum(-1) / ok.sum(-1).clamp_min(1))


def _weights(
    alpha: float | torch.Tensor | None, beta: float | torch.Tensor | None, bsz: int,
    like: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor] | None:  # fmt: skip
    """(B,) validated α, β, or None when both are None (then ``degree`` sets them)."""
    if alpha is None and beta is None:
        return None
    if alpha is None or beta is None:
        raise ValueError("pass both alpha and beta, or neither (then degree sets them)")
    a = torch.as_tensor(alpha, dtype=like.dtype, device=like.device).expand(bsz)
    b_ = torch.as_tensor(beta, dtype=like.dtype, device=like.device).expand(bsz)
    for t, name in ((a, "alpha"), (b_, "beta")):
        check_finite(t, name)
        if bool((t <= 0).any()):
            raise ValueError(f"{name} must be > 0, got {t.detach().min().item()}")
    return a, b_


def _batched_input(
    points: torch.Tensor | None, dist: torch.Tensor | None, k_prime: int, iterations: int,
    tol: float,
) -> tuple[torch.Tensor, bool]:  # fmt: skip
    """The checked input as (B, n, c) points or (B, n, n) distances, and whether it had B."""
    if (points is None) == (dist is None):
        raise ValueError("pass exactly one of points or dist")
    src = points if points is not None else dist
    assert src is not None
    if src.dtype not in (torch.float32, torch.float64):
        raise ValueError(f"points/dist must be float32 or float64, got {src.dtype}")
    batched = src.dim() == 3
    x = src if batched else src.unsqueeze(0)
    check_finite(x, "points" if points is not None else "dist")
    n = x.shape[1]
    if not 1 <= k_prime < n:
        raise ValueError(f"k_prime must satisfy 1 <= k_prime < n = {n}, got {k_prime}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    if not tol >= 0:
        raise ValueError(f"tol must be >= 0, got {tol}")
    return x, batched


def solve_graph_knn(
    points: torch.Tensor | None = None,
    *,
    dist: torch.Tensor | None = None,
    k_prime: int,
    alpha: float | torch.Tensor | None = None,
    beta: float | torch.Tensor | None = None,
    degree: int | None = None,
    iterations: int = 2000,
    tol: float = 1e-5,
    state: SolverState | None = None,
    grad_iterations: int | None = None,
    method: Method = "auto",
) -> SparseGraph:
    """Algorithm 1 restricted to each node's k′ nearest candidates (O(n·k′) memory).

    Args:
        points: (n, c) or (B, n, c) features; ``Y_ij = ‖x_i − x_j‖²`` is only evaluated on
            candidates (the n² matrix is never built). Exactly one of ``points`` / ``dist``.
        dist: (n, n) or (B, n, n) squared distances (differentiable; used by the model).
        k_prime: candidates per node (k′ = 2k reproduces the full solver within ≈0.3 %).
        alpha, beta: scalars or (B,) weights as in :func:`~identifier.solve_graph`; if both are
            None, ``α = β = 1/θ`` from :func:`theta_for_degree` for ``degree``.
        degree: target average degree k (default ``k_prime // 2``) when α, β are None.
        iterations, tol, state, grad_iterations: as in :func:`~identifier.solve_graph`.
        method: as in :func:`~identifier.solve_graph`. With ``"cpp"`` (the default ``"auto"``
            on CPU where the native library is available) and ``points`` of dimension ≤ 3
            without autograd, everything runs natively: grid kNN search, candidate CSR, θ and
            dual start, iterations, edge list (nodes renumbered cell by cell for locality).
            Otherwise the candidate table is built with torch and ``"cpp"`` runs the no-grad
            iterations natively; the recorded (``grad_iterations``) iterations run in torch.

    Returns:
        A :class:`SparseGraph` (use :func:`to_dense` for an (n, n) matrix).
    """
    x, batched = _batched_input(points, dist, k_prime, iterations, tol)
    ab = _weights(alpha, beta, x.shape[0], x)
    backend = resolve_method(method, x.device)
    needs_grad = torch.is_grad_enabled() and (
        x.requires_grad or (ab is not None and (ab[0].requires_grad or ab[1].requires_grad))
    )
    if points is not None and backend == "cpp" and not needs_grad and x.shape[-1] <= 3:
        k = k_prime // 2 if degree is None else degree
        out = knn_native.solve_points(x, k_prime, ab, k, iterations, tol, state)
        return SparseGraph(*out, batched=batched)  # type: ignore[misc]
    return _solve_table(
        x, points is not None, k_prime, ab, degree, iterations, tol, state, grad_iterations,
        backend, needs_grad, batched,
    )  # fmt: skip


def _solve_table(
    x: torch.Tensor, is_points: bool, k_prime: int, ab: tuple[torch.Tensor, torch.Tensor] | None,
    degree: int | None, iterations: int, tol: float, state: SolverState | None,
    grad_iterations: int | None, backend: str, needs_grad: bool, batched: bool,
) -> SparseGraph:  # fmt: skip
    """The torch-built candidate table path of :func:`solve_graph_knn`."""
    bsz, n = x.shape[0], x.shape[1]
    lo, hi, y2 = candidates(x, is_points, k_prime)
    neg, nbr, cmax = table(lo, hi, y2.detach(), bsz, n)
    ys = torch.sort(-0.5 * neg, dim=-1).values
    ys = torch.cat([ys, ys.new_full((bsz, n, 1), float("inf"))], -1)
    if ab is None:
        theta = theta_for_degree(ys, k_prime // 2 if degree is None else degree)
        a = b_ = 1.0 / theta
    else:
        a, b_ = ab
    lip = cmax / (2.0 * b_.unsqueeze(-1))
    inv2b = (0.5 / b_).unsqueeze(-1)
    tol2 = torch.full((bsz, 1), tol * tol, dtype=x.dtype, device=x.device)
    st = start(state, (bsz, n), lambda: mean_field_init(ys, a.detach(), b_.detach()), x)
    neg_g = neg
    if needs_grad:  # differentiable table: same layout, values gathered with autograd
        neg_g = torch.full_like(neg, -float("inf")).view(bsz * n, -1)
        neg_g = neg_g.index_put(table_slots(lo, hi, bsz, n), -torch.cat([y2, y2]))
        neg_g = neg_g.view_as(neg)
    inv2b_c = inv2b.detach()
    nograd_loop = None
    if backend == "cpp":
        width = neg.shape[-1]
        rowptr = torch.arange(bsz * n + 1, dtype=torch.int64) * width
        col = nbr.reshape(-1).to(torch.int32)
        flat_neg = neg.reshape(-1).contiguous()

        def nograd_loop(s: K.Loop, k: int) -> K.Loop:
            return solver_native.table_run(
                rowptr, col, flat_neg, inv2b_c, a.detach().unsqueeze(-1), lip.detach(), tol2, k, s
            )

    st, iters = drive(
        st,
        needs_grad=needs_grad,
        iterations=iterations,
        grad_iterations=grad_iterations,
        degree_nograd=lambda om: K.table_degree(neg, nbr, om, inv2b_c),
        degree_grad=lambda om: K.table_degree(neg_g, nbr, om, inv2b),
        block=("table", (neg, nbr, inv2b_c)) if backend == "compile" else None,
        alpha=a.unsqueeze(-1),
        lip=lip,
        tol2=tol2,
        nograd_loop=nograd_loop,
    )
    om = st.omega_used.reshape(-1)
    w = torch.relu(om[lo] + om[hi] - y2) * inv2b.reshape(-1)[lo // n]
    if not bool(torch.isfinite(w.detach()).all()):
        raise FloatingPointError("solve_graph_knn produced non-finite weights")
    return SparseGraph(
        torch.stack([lo, hi]), w, n, bsz, a.detach(), b_.detach(), finish_state(st, iters), batched
    )
