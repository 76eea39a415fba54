"""Helpers shared by the baselines: batching, symmetric zero-diagonal output, score scaling."""

from __future__ import annotations

import torch

from identifier.edges import check_finite, offdiag_mask
from identifier.precision import normalized_scores


def _batched(traj: torch.Tensor) -> tuple[torch.Tensor, bool]:
    if not isinstance(traj, torch.Tensor) or traj.dim() not in (3, 4):
        shape = tuple(traj.shape) if isinstance(traj, torch.Tensor) else type(traj)
        raise ValueError(f"traj must be an (n, d, s) or (B, n, d, s) tensor, got {shape}")
    check_finite(traj, "traj")
    x = traj if traj.dim() == 4 else traj.unsqueeze(0)
    if not x.is_floating_point():
        x = x.double()
    return x, traj.dim() == 3


def _out(adj: torch.Tensor, squeeze: bool) -> torch.Tensor:
    adj = 0.5 * (adj + adj.transpose(-1, -2))
    adj = adj * offdiag_mask(adj.shape[-1], dtype=adj.dtype, device=adj.device)
    return adj.squeeze(0) if squeeze else adj


def _top_normalised(scores: torch.Tensor) -> torch.Tensor:
    """Non-negative part of symmetric scores divided by the mean of the ⌈n/2⌉ largest pairs
    (unit-free; edges of a binary graph with at least ⌈n/2⌉ edges sit near 1)."""
    return normalized_scores(scores.clamp_min(0.0))


def _coupling_scores(pair: torch.Tensor, squeeze: bool) -> torch.Tensor:
    """(B, n, n) symmetric pair couplings -> the regression baselines' scores: diagonal dropped,
    :func:`_top_normalised`, symmetric and zero-diagonal (:func:`_out`)."""
    pair = pair * offdiag_mask(pair.shape[-1], dtype=pair.dtype, device=pair.device)
    return _out(_top_normalised(pair), squeeze)
