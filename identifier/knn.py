"""Exact k-nearest-neighbour search in O(n·k) memory (torch only).

Low-dimensional points (c ≤ 3, the robots' positions) use a uniform grid searched level by level:
at cell size h every point within the *covered radius* (h plus the distance from the point to its
own cell's border) lies in the 3^c surrounding cells, so a query whose k-th candidate is inside
that radius is exact; the others retry with h doubled. Candidate pairs are processed in chunks of
at most ``max_pairs``, so memory is O(n·k + max_pairs), never O(n²). Higher dimensions use a
brute-force scan over blocks of rows (O(block·n) memory, O(n²) time).
"""

from __future__ import annotations

import itertools
import math

import torch

__all__ = ["knn_from_dist", "knn_points"]

_BALL = {1: 2.0, 2: math.pi, 3: 4.0 * math.pi / 3.0}


def knn_points(
    x: torch.Tensor, k: int, *, max_pairs: int = 1 << 22
) -> tuple[torch.Tensor, torch.Tensor]:
    """The k nearest other points of every point, exactly.

    Args:
        x: (n, c) points (any units), finite.
        k: neighbours per point, 1 ≤ k < n.
        max_pairs: candidate pairs held at once by the grid search (memory knob).

    Returns:
        ``(idx, d2)``: (n, k) int64 neighbour ids and (n, k) squared distances, ascending.
    """
    n, c = x.shape
    if not 1 <= k < n:
        raise ValueError(f"k must satisfy 1 <= k < n = {n}, got {k}")
    if c > 3 or n <= 2048:
        return _brute(x, k)
    return _grid(x, k, max_pairs)


def knn_from_dist(dist: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, n, n) squared distances -> (B, n, k) ids and distances of each row's k nearest others."""
    n = dist.shape[-1]
    if not 1 <= k < n:
        raise ValueError(f"k must satisfy 1 <= k < n = {n}, got {k}")
    d = dist.detach().clone()
    d.diagonal(dim1=1, dim2=2).fill_(float("inf"))
    v, i = torch.topk(d, k, dim=-1, largest=False)
    return i, v


def _brute(x: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    n, c = x.shape
    rows = max(1, (1 << 22) // (n * max(c, 1)))
    ids, ds = [], []
    for s in range(0, n, rows):
        xb = x[s : s + rows]
        d = ((xb.unsqueeze(1) - x.unsqueeze(0)) ** 2).sum(-1)  # (r, n), exact differences
        r = torch.arange(xb.shape[0], device=x.device)
        d[r, s + r] = float("inf")
        v, i = torch.topk(d, k, dim=-1, largest=False)
        ids.append(i)
        ds.append(v)
    return torch.cat(ids), torch.cat(ds)


def _grid(x: torch.Tensor, k: int, max_pairs: int) -> tuple[torch.Tensor, torch.Tensor]:
    n, c = x.shape
    dev = x.device
    lo = x.min(0).values
    span = x.max(0).values - lo
    width = float(span.max())
    if width == 0.0:
        return _brute(x, k)
    vol = float(span.clamp_min(width * 1e-6).prod())
    h = max(1.2 * (k * vol / (n * _BALL[c])) ** (1.0 / c), width / 2**20)
    offsets = torch.tensor(list(itertools.product((-1, 0, 1), repeat=c)), device=dev)
    best_i = torch.empty(n, k, dtype=torch.int64, device=dev)
    best_d = torch.empty(n, k, dtype=x.dtype, device=dev)
    todo = torch.arange(n, device=dev)
    while todo.numel() > 0:
        final = h >= width
        pos = (x - lo) / h
        cell = pos.floor().long()
        frac = pos - cell
        dims = cell.max(0).values + 1
        strides = torch.cumprod(torch.cat([dims.new_ones(1), dims[:-1]]), 0)
        skey, order = torch.sort((cell * strides).sum(-1))
        ncell = cell[todo].unsqueeze(1) + offsets  # (Q, O, c)
        valid = ((ncell >= 0) & (ncell < dims)).all(-1)
        nkey = (ncell * strides).sum(-1)
        start = torch.searchsorted(skey, nkey)
        cnt = (torch.searchsorted(skey, nkey, right=True) - start) * valid
        per_q = cnt.sum(1)
        rad = h * (1.0 + torch.minimum(frac, 1.0 - frac).amin(-1)[todo])
        left = []
        by_count = torch.argsort(per_q)
        counts = per_q[by_count]
        a, nq = 0, todo.numel()
        while a < nq:
            b = min(nq, a + max(1, max_pairs // max(1, int(counts[a]))))
            while b > a + 1 and int(counts[b - 1]) * (b - a) > max_pairs:
                b = a + max(1, (b - a) // 2)
            sel = by_count[a:b]
            q = todo[sel]
            ti, td = _padded_topk(x, q, start[sel], cnt[sel], order, k)
            ok = (td[:, -1] <= rad[sel] ** 2) | final
            best_i[q[ok]], best_d[q[ok]] = ti[ok], td[ok]
            left.append(q[~ok])
            a = b
        todo = torch.cat(left)
        h *= 2.0
    return best_i, best_d


def _padded_topk(
    x: torch.Tensor,
    q: torch.Tensor,
    start: torch.Tensor,
    cnt: torch.Tensor,
    order: torch.Tensor,
    k: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """k nearest among each query's candidate cells: (Q,) queries, (Q, O) cell starts/counts.

    Candidates are laid out query-major, padded to the chunk's largest count (+inf), then a
    row-wise top-k. Returns (Q, k) ids and squared distances (+inf where fewer than k exist).
    """
    dev = x.device
    nq, no = cnt.shape
    flat = cnt.flatten()
    seg = torch.repeat_interleave(torch.arange(nq * no, device=dev), flat)
    first = torch.cumsum(flat, 0) - flat
    cand = order[start.flatten()[seg] + torch.arange(seg.numel(), device=dev) - first[seg]]
    qid = seg // no
    per_q = cnt.sum(1)
    rank = torch.arange(seg.numel(), device=dev) - (torch.cumsum(per_q, 0) - per_q)[qid]
    width = max(k, int(per_q.max()) if nq else k)
    pad_d = torch.full((nq, width), float("inf"), dtype=x.dtype, device=dev)
    pad_i = torch.zeros(nq, width, dtype=torch.int64, device=dev)
    qi = q[qid]
    d = ((x[qi] - x[cand]) ** 2).sum(-1)
    d[cand == qi] = float("inf")
    pad_d[qid, rank] = d
    pad_i[qid, rank] = cand
    td, j = torch.topk(pad_d, k, dim=-1, largest=False)
    return pad_i.gather(1, j), td
