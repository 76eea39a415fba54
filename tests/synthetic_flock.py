"""Flocking-like synthetic windows for identifier tests (torch only, explicit generator).

Robots are spawned in a square or a Gaussian blob of random size, drift with a random
velocity for ``d`` steps of ``dt``; the target is the window mean of the Olfati-Saber bump
weights ``ρ_h(‖q_j − q_i‖_σ / ‖r‖_σ)`` (ε = 0.1, h = 0.2, r = 1.2 m), values in [0, 1].
"""

from __future__ import annotations

import math

import torch


def sigma_norm(z: torch.Tensor, eps: float = 0.1) -> torch.Tensor:
    """σ-norm of Euclidean norms ``z`` (any shape)."""
    return (torch.sqrt(1.0 + eps * z * z) - 1.0) / eps


def bump(z: torch.Tensor, h: float = 0.2) -> torch.Tensor:
    """Bump function ρ_h: 1 on [0, h), cosine roll-off to 0 at 1, 0 beyond."""
    roll = 0.5 * (1.0 + torch.cos(math.pi * (z - h) / (1.0 - h)))
    return torch.where(z < h, torch.ones_like(z), torch.where(z <= 1.0, roll, torch.zeros_like(z)))


def bump_adjacency(pos: torch.Tensor, radius: float = 1.2) -> torch.Tensor:
    """(..., n, 2) positions in metres -> (..., n, n) bump-weighted proximity graph."""
    dist = torch.linalg.vector_norm(pos.unsqueeze(-2) - pos.unsqueeze(-3), dim=-1)
    adj = bump(sigma_norm(dist) / sigma_norm(torch.tensor(radius, dtype=pos.dtype)))
    return adj * (1.0 - torch.eye(pos.shape[-2], dtype=pos.dtype))


def flock_windows(
    batch: int, n: int, generator: torch.Generator, d: int = 10, dt: float = 0.04
) -> tuple[torch.Tensor, torch.Tensor]:
    """Sample windows: states (B, n, d, 2) in metres and mean bump targets (B, n, n)."""
    side = 1.5 + 5.0 * torch.rand(batch, 1, 1, generator=generator)
    square = (torch.rand(batch, n, 2, generator=generator) - 0.5) * side
    blob = torch.randn(batch, n, 2, generator=generator) * side / 4.0
    use_blob = torch.rand(batch, 1, 1, generator=generator) < 0.5
    start = torch.where(use_blob, blob, square)
    vel = 0.5 * torch.randn(batch, 1, 1, 2, generator=generator)  # common flock velocity
    vel = vel + 0.3 * torch.randn(batch, n, 1, 2, generator=generator)  # individual jitter
    steps = torch.arange(d, dtype=start.dtype).view(1, 1, d, 1) * dt
    states = start.unsqueeze(2) + vel * steps  # (B, n, d, 2)
    adj = bump_adjacency(states.transpose(1, 2)).mean(1)  # mean over the window
    return states, adj
