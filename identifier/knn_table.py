"""Candidate tables of the kNN-restricted solver, built with torch (identifier.solver_knn).

The symmetrised k′-NN edge list, the (B, n, K) table of ``−2y`` and neighbour ids (padding
points at the node itself with ``−inf``), and the slots for a differentiable copy of the table.
"""

from __future__ import annotations

import torch

from identifier.knn import knn_from_dist, knn_points

__all__ = ["candidates", "edges", "table", "table_slots"]


def edges(idx: torch.Tensor, n: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, n, k′) neighbour ids -> unique symmetrised edges (lo, hi) in global ids b·n + i."""
    bsz, _, kp = idx.shape
    base = (torch.arange(bsz, device=idx.device) * n).view(-1, 1, 1)
    src = (torch.arange(n, device=idx.device).view(1, -1, 1) + base).expand(bsz, n, kp)
    dst = idx + base
    lo, hi = torch.minimum(src, dst).flatten(), torch.maximum(src, dst).flatten()
    key = torch.unique(lo * (bsz * n) + hi)
    return key // (bsz * n), key % (bsz * n)


def table(
    lo: torch.Tensor, hi: torch.Tensor, y2: torch.Tensor, bsz: int, n: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Candidate table: (B, n, K) −2y (−inf padding), local neighbour ids, (B, 1) max c_i + c_j."""
    src, dst, val = torch.cat([lo, hi]), torch.cat([hi, lo]), torch.cat([y2, y2])
    perm = torch.argsort(src, stable=True)
    src, dst, val = src[perm], dst[perm], val[perm]
    count = torch.bincount(src, minlength=bsz * n)
    width = int(count.max())
    rank = torch.arange(src.numel(), device=src.device) - (torch.cumsum(count, 0) - count)[src]
    own = torch.arange(bsz * n, device=src.device)
    nbr = (own % n).unsqueeze(1).repeat(1, width)
    nbr[src, rank] = dst % n
    neg = val.new_full((bsz * n, width), -float("inf")).index_put((src, rank), -val)
    pair = (count[lo] + count[hi]).to(y2.dtype)
    cmax = torch.zeros(bsz, dtype=y2.dtype, device=y2.device).scatter_reduce(
        0, lo // n, pair, "amax"
    )
    return neg.view(bsz, n, width), nbr.view(bsz, n, width), cmax.clamp_min(1.0).unsqueeze(-1)


def candidates(
    x: torch.Tensor, is_points: bool, k_prime: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Symmetrised candidate edges (lo, hi) (global ids) and their ``2y`` (with autograd)."""
    bsz, n = x.shape[0], x.shape[1]
    if is_points:
        idx = torch.stack([knn_points(x[b].detach(), k_prime)[0] for b in range(bsz)])
    else:
        idx = knn_from_dist(x, k_prime)[0]
    lo, hi = edges(idx, n)
    if is_points:
        flat = x.reshape(bsz * n, -1)
        return lo, hi, 2.0 * ((flat[lo] - flat[hi]) ** 2).sum(-1)
    flat = x.reshape(-1)
    li, hj = lo % n, hi % n
    b = lo // n
    return lo, hi, flat[b * n * n + li * n + hj] + flat[b * n * n + hj * n + li]


def table_slots(
    lo: torch.Tensor, hi: torch.Tensor, bsz: int, n: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """(row, column) of each directed edge ``cat([lo→hi, hi→lo])`` in :func:`table`'s table."""
    src = torch.cat([lo, hi])
    perm = torch.argsort(src, stable=True)
    count = torch.bincount(src, minlength=bsz * n)
    rank_sorted = (
        torch.arange(src.numel(), device=src.device) - (torch.cumsum(count, 0) - count)[src[perm]]
    )
    rank = torch.empty_like(rank_sorted)
    rank[perm] = rank_sorted
    return src, rank
