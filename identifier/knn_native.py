"""Native pieces of the kNN-restricted solver: exact grid kNN, the symmetrised candidate CSR,
the θ / mean-field dual start on it, and the canonical edge list (``identifier/csrc``).

All arrays are O(n·k′): kNN ids (n, k′), CSR ``rowptr`` (n+1) int64 and ``col`` (2E) int32
(local ids; each undirected edge in both rows), ``neg`` (2E) = −2y per entry.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from identifier import native, solver_native
from identifier import solver_kernels as K
from identifier.solver_state import SolverState, finish_state, start, start_loop

__all__ = [
    "Csr",
    "build_csr",
    "canonical_edges",
    "grid_order",
    "knn_grid",
    "meanfield",
    "solve_points",
    "theta",
]


class Csr(NamedTuple):
    """Candidate CSR of one item: rowptr (n+1) int64, col (2E) int32, neg (2E), E edges."""

    rowptr: torch.Tensor
    col: torch.Tensor
    neg: torch.Tensor
    edges: int


def knn_grid(x: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(n, c ≤ 3) points -> (n, k) int64 ids of the k nearest others and their squared
    distances, ascending (exact; equal to :func:`identifier.knn._brute` up to tie order)."""
    n, c = x.shape
    x = x.detach().contiguous()
    ids = torch.empty(n, k, dtype=torch.int64)
    d2 = torch.empty(n, k, dtype=x.dtype)
    native.call("knn_grid", x.dtype, x, n, c, k, ids, d2)
    return ids, d2


def grid_order(x: torch.Tensor) -> torch.Tensor:
    """(n,) int64 permutation listing the points cell by cell (neighbours get nearby ids)."""
    n, c = x.shape
    order = torch.empty(n, dtype=torch.int64)
    native.call("grid_order", x.dtype, x.detach().contiguous(), n, c, order)
    return order


def build_csr(x: torch.Tensor, ids: torch.Tensor) -> Csr:
    """Symmetrised candidate CSR of kNN ids (n, k) with ``neg = −2‖x_i − x_j‖²`` (x: (n, c))."""
    n, k = ids.shape
    rowptr = torch.empty(n + 1, dtype=torch.int64)
    col = torch.empty(2 * n * k, dtype=torch.int32)
    edges = native.call("knn_sym", None, ids.contiguous(), n, k, rowptr, col)
    col = col[: int(rowptr[-1])]
    neg = torch.empty(col.shape[0], dtype=x.dtype)
    native.call("knn_neg", x.dtype, x.detach().contiguous(), n, x.shape[1], rowptr, col, neg)
    return Csr(rowptr, col, neg, edges)


def cmax(csr: Csr) -> int:
    """Largest ``c_i + c_j`` over candidate edges (c the candidate degrees)."""
    n = csr.rowptr.shape[0] - 1
    return native.call("csr_cmax", None, csr.rowptr, csr.col, n)


def theta(csr: Csr, degree: int, d2: torch.Tensor | None = None) -> float:
    """:func:`identifier.solver_knn.theta_for_degree` on each row's sorted candidates.

    ``d2``: the rows' (n, k′) sorted kNN distances, used instead of sorting the rows when
    ``degree < k′`` (a row's k′ smallest candidates are the node's own k′ nearest).
    """
    n = csr.rowptr.shape[0] - 1
    out = torch.zeros(2, dtype=torch.float64)
    kp = 0 if d2 is None else d2.shape[1]
    native.call("table_theta", csr.neg.dtype, csr.rowptr, csr.neg, d2, kp, n, degree, out)
    return float(torch.exp(out[0] / out[1].clamp_min(1.0)))


def meanfield(csr: Csr, ab: float, d2: torch.Tensor | None = None) -> torch.Tensor:
    """(n,) :func:`identifier.solver_state.mean_field_init` on each row's sorted candidates
    (from ``d2``'s prefix where it decides the root, as in :func:`theta`)."""
    n = csr.rowptr.shape[0] - 1
    width = int((csr.rowptr[1:] - csr.rowptr[:-1]).max())
    lam = torch.empty(n, dtype=csr.neg.dtype)
    kp = 0 if d2 is None else d2.shape[1]
    native.call("table_meanfield", csr.neg.dtype, csr.rowptr, csr.neg, d2, kp, n, width,
                float(ab), lam)  # fmt: skip
    return lam


def canonical_edges(
    csr: Csr, omega: torch.Tensor, inv2b: float, perm: torch.Tensor | None, base: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(E,) lo, hi (original ids + ``base``, lo < hi, sorted) and weights at ω (row i = node
    ``perm[i]``)."""
    n = csr.rowptr.shape[0] - 1
    lo = torch.empty(csr.edges, dtype=torch.int64)
    hi = torch.empty(csr.edges, dtype=torch.int64)
    w = torch.empty(csr.edges, dtype=csr.neg.dtype)
    native.call("table_edges", csr.neg.dtype, csr.rowptr, csr.col, csr.neg, n,
                omega.contiguous(), float(inv2b), perm, base, lo, hi, w)  # fmt: skip
    return lo, hi, w


@torch.no_grad()
def solve_points(
    x: torch.Tensor, k_prime: int, ab: tuple[torch.Tensor, torch.Tensor] | None, degree: int,
    iterations: int, tol: float, state: SolverState | None,
) -> tuple:  # fmt: skip
    """:func:`identifier.solve_graph_knn` on (B, n, c ≤ 3) points, natively, without autograd.

    Each item's nodes are renumbered cell by cell (:func:`grid_order`) so the iterations gather
    from nearby memory; the edge list and the state come back in the caller's numbering.

    Returns:
        The fields of :class:`identifier.SparseGraph` up to ``state`` (edge_index, weight,
        num_nodes, batch_size, alpha, beta, state).
    """
    bsz, n, _ = x.shape
    perms, csrs, d2s = [], [], []
    for b in range(bsz):
        perm = grid_order(x[b])
        xp = x[b].detach()[perm].contiguous()
        ids, d2 = knn_grid(xp, k_prime)
        csrs.append(build_csr(xp, ids))
        perms.append(perm)
        d2s.append(d2)
        del ids
    if ab is None:
        width = max(int((c.rowptr[1:] - c.rowptr[:-1]).max()) for c in csrs)
        if not 1 <= degree < width + 1:
            raise ValueError(f"degree must satisfy 1 <= degree < {width + 1}, got {degree}")
        thetas = [theta(c, degree, d) for c, d in zip(csrs, d2s, strict=True)]
        th = torch.tensor(thetas, dtype=x.dtype)
        alpha = beta = 1.0 / th
    else:
        alpha, beta = ab[0].detach(), ab[1].detach()
    lip = torch.tensor([max(cmax(c), 1) for c in csrs], dtype=x.dtype) / (2.0 * beta)
    if state is None:
        ab_ = (alpha * beta).tolist()
        lam = torch.stack([meanfield(c, ab_[b], d2s[b]) for b, c in enumerate(csrs)])
        st = start_loop(lam, lam, torch.ones(bsz, dtype=x.dtype))
    else:
        st = start(state, (bsz, n), lambda: x, x)
        st = K.Loop(*(_permute(t, perms) if t.shape == (bsz, n) else t for t in st))
    rowptr, col, neg = _concat(csrs, n)
    inv2b = (0.5 / beta).unsqueeze(-1)
    tol2 = torch.full((bsz, 1), tol * tol, dtype=x.dtype)
    st = solver_native.table_run(rowptr, col, neg, inv2b, alpha.unsqueeze(-1),
                                 lip.unsqueeze(-1), tol2, iterations, st)  # fmt: skip
    parts = [
        canonical_edges(c, st.omega_used[b], float(inv2b[b]), perms[b], b * n)
        for b, c in enumerate(csrs)
    ]
    lo, hi, w = (torch.cat(t) if bsz > 1 else t[0] for t in zip(*parts, strict=True))
    if not bool(torch.isfinite(w).all()):
        raise FloatingPointError("solve_graph_knn produced non-finite weights")
    st = K.Loop(*(_unpermute(t, perms) if t.shape == (bsz, n) else t for t in st))
    return torch.stack([lo, hi]), w, n, bsz, alpha, beta, finish_state(st, st.iters)


def _permute(t: torch.Tensor, perms: list[torch.Tensor]) -> torch.Tensor:
    return torch.stack([t[b][p] for b, p in enumerate(perms)])


def _unpermute(t: torch.Tensor, perms: list[torch.Tensor]) -> torch.Tensor:
    out = torch.empty_like(t)
    for b, p in enumerate(perms):
        out[b][p] = t[b]
    return out


def _concat(csrs: list[Csr], n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One batch CSR: rowptr (B·n+1) global, col and neg concatenated."""
    if len(csrs) == 1:
        return csrs[0].rowptr, csrs[0].col, csrs[0].neg
    offs = [0]
    for c in csrs:
        offs.append(offs[-1] + c.col.shape[0])
    tails = [c.rowptr[1:] + o for c, o in zip(csrs, offs, strict=False)]
    rowptr = torch.cat([csrs[0].rowptr[:1], *tails])
    return rowptr, torch.cat([c.col for c in csrs]), torch.cat([c.neg for c in csrs])
