"""The paper's training loss (eq. 8) with the adjoint graph."""

from __future__ import annotations

import torch

from identifier.edges import as_batched, edge_vector, offdiag_mask


def adjoint(adj: torch.Tensor) -> torch.Tensor:
    """Adjoint graph W* of the paper (Sec. III-C), exactly as defined there.

    ``[W*]_ij = 0`` where ``W_ij ≠ 0``; on a non-edge ``[W*]_ij = [W1]_i / n_i*`` with ``n_i*``
    the number of non-edges of row i (diagonal excluded), so ``W*1 = W1`` for every row that has
    a non-edge. The diagonal is 0. W* is not symmetric in general (row i's value).

    Args:
        adj: (B, n, n) or (n, n) non-negative adjacency.

    Returns:
        Same shape as ``adj``.
    """
    adj3, squeeze = as_batched(adj, "adj")
    n = adj3.shape[-1]
    off = offdiag_mask(n, dtype=adj3.dtype, device=adj3.device)
    non_edge = (adj3 == 0).to(adj3.dtype) * off
    n_star = non_edge.sum(-1, keepdim=True).clamp_min(1.0)
    deg = (adj3 * off).sum(-1, keepdim=True)
    out = non_edge * deg / n_star
    return out.squeeze(0) if squeeze else out


def paper_loss(adj_hat: torch.Tensor, adj: torch.Tensor) -> torch.Tensor:
    """Eq. 8: ``|w − ŵ|·1 + |w* − ŵ*|·1`` per batch item.

    Sums run over the half-vectorisation (pairs i < j, n(n−1)/2 terms); for the adjoint term the
    upper triangle of the (non-symmetric) W* is used, i.e. ``[W*]_ij`` with i < j takes row i's
    value. Not normalised by n (divide by n(n−1)/2 for a per-pair loss).

    Args:
        adj_hat: (B, n, n) predicted adjacency.
        adj: (B, n, n) ground truth.

    Returns:
        (B,) loss.
    """
    if adj_hat.shape != adj.shape:
        raise ValueError(f"adj_hat {tuple(adj_hat.shape)} and adj {tuple(adj.shape)} differ")
    first = (edge_vector(adj_hat) - edge_vector(adj)).abs().sum(-1)
    second = (edge_vector(adjoint(adj_hat)) - edge_vector(adjoint(adj))).abs().sum(-1)
    return first + second
