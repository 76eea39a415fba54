"""Torch bookkeeping for graphs: pairwise distances, half-vectorisation, validation helpers."""

from __future__ import annotations

import torch

from identifier import native


class _NativePairwise(torch.autograd.Function):
    """:func:`pairwise_sq_dists` on CPU in one native pass (no (B, n, n, D) temporaries)."""

    @staticmethod
    def forward(ctx, flat):
        bsz, n, d = flat.shape
        y = flat.new_empty(bsz, n, n)
        native.call("pairwise", flat.dtype, flat, bsz, n, d, y)
        ctx.save_for_backward(flat)
        return y

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad):
        (flat,) = ctx.saved_tensors
        bsz, n, d = flat.shape
        gx = torch.empty_like(flat)
        native.call("pairwise_back", flat.dtype, flat, grad.contiguous(), bsz, n, d, gx)
        return gx


def pairwise_sq_dists(feats: torch.Tensor) -> torch.Tensor:
    """Squared Euclidean distances between node trajectories.

    Args:
        feats: (B, n, T, c) feature trajectories (T time steps, c channels).

    Returns:
        (B, n, n) with ``Y_ij = sum_{t,c} (x_itc - x_jtc)^2``, exactly symmetric, zero diagonal,
        non-negative. Computed from differences (not the Gram trick) so it is exact at any scale
        and has a well-defined gradient on the diagonal. On CPU (float32/64) it runs in the
        native kernels (``identifier/csrc/pairwise.cpp``, same differences, its own summation
        order over ``t, c``; first-order gradients only); elsewhere in torch.
    """
    flat = feats.flatten(start_dim=2)  # (B, n, T*c)
    if (
        flat.device.type == "cpu"
        and flat.dtype in (torch.float32, torch.float64)
        and native.available()
    ):
        return _NativePairwise.apply(flat.contiguous())
    diff = flat.unsqueeze(2) - flat.unsqueeze(1)  # (B, n, n, T*c)
    return diff.pow(2).sum(-1)


def triu_indices(n: int, device: torch.device | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Row/column indices of the strict upper triangle, row-major ``(0,1),(0,2),...``."""
    idx = torch.triu_indices(n, n, offset=1, device=device)
    return idx[0], idx[1]


_UPPER_FLAT: dict[tuple[int, torch.device], torch.Tensor] = {}


def _upper_flat(n: int, device: torch.device) -> torch.Tensor:
    """Flat positions ``i·n + j`` of the pairs i < j, row-major (cached per n and device)."""
    key = (n, device)
    if key not in _UPPER_FLAT:
        i, j = triu_indices(n, device)
        _UPPER_FLAT[key] = i * n + j
    return _UPPER_FLAT[key]


def edge_vector(adj: torch.Tensor) -> torch.Tensor:
    """Half-vectorisation ``w = vech(W)`` of a (..., n, n) matrix -> (..., n(n-1)/2).

    One ``index_select`` of the flattened matrix at cached positions: the same values, in the
    same order, as ``adj[..., i, j]`` with :func:`triu_indices`.
    """
    n = adj.shape[-1]
    if adj.dim() < 2 or adj.shape[-2] != n:
        raise ValueError(f"adj must be square in its last two axes, got {tuple(adj.shape)}")
    flat = adj.reshape(*adj.shape[:-2], n * n)
    return flat.index_select(-1, _upper_flat(n, adj.device))


def to_adjacency(w: torch.Tensor, n: int) -> torch.Tensor:
    """Inverse of :func:`edge_vector`: (..., n(n-1)/2) -> symmetric, zero-diagonal (..., n, n)."""
    i, j = triu_indices(n, w.device)
    adj = w.new_zeros((*w.shape[:-1], n, n))
    adj[..., i, j] = w
    adj[..., j, i] = w
    return adj


def offdiag_mask(n: int, *, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """(n, n) matrix with ones off the diagonal and zeros on it."""
    return 1.0 - torch.eye(n, dtype=dtype, device=device)


def as_batched(adj: torch.Tensor, name: str) -> tuple[torch.Tensor, bool]:
    """Accept (n, n) or (B, n, n); return (B, n, n) and whether a batch axis was added."""
    if adj.dim() == 2:
        return adj.unsqueeze(0), True
    if adj.dim() != 3:
        raise ValueError(f"{name} must have shape (n, n) or (B, n, n), got {tuple(adj.shape)}")
    return adj, False


def check_square(adj: torch.Tensor, name: str) -> None:
    """Raise ValueError unless the last two axes are equal."""
    if adj.shape[-1] != adj.shape[-2]:
        raise ValueError(f"{name} must be square in its last two axes, got {tuple(adj.shape)}")


def check_finite(x: torch.Tensor, name: str) -> None:
    """Raise ValueError if ``x`` holds NaN or inf."""
    if not bool(torch.isfinite(x).all()):
        bad = x[~torch.isfinite(x)].flatten()[0].item()
        raise ValueError(f"{name} must be finite, got a tensor containing {bad}")
