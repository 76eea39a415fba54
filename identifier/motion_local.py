"""The learned local regression of the motion encoder: each robot's acceleration on messages.

Robot i's acceleration is regressed on one learned message per candidate neighbour (its k
nearest robots), ``g(r_ij)Δx_ij + h(r_ij)Δv_ij``; the t-statistic of each candidate's gain tells
whether that neighbour's motion enters i's acceleration (:mod:`identifier.motion_encoder`).
"""

from __future__ import annotations

import torch
from torch import nn

from identifier.encoder import mlp
from identifier.motion import solve_normal_equations

__all__ = [
    "MessageBasis",
    "contact_frames",
    "explained",
    "local_regression",
    "nearest",
    "scatter_pairs",
]


class MessageBasis(nn.Module):
    """Learned message functions ``g_k(r), h_k(r)`` of a pair's distance (k = 1…K).

    Inputs: log of the distance in window-RMS units and in nearest-neighbour units.
    """

    def __init__(self, basis: int, hidden: int) -> None:
        super().__init__()
        self.basis = basis
        self.net = mlp((2, hidden, hidden, 2 * basis), out_tanh=False)

    def forward(self, r: torch.Tensor, nn_scale: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, n, k, T) distances, (B,) scale -> g, h each (B, n, k, T, K)."""
        tiny = 1e-6
        u = torch.stack(
            (torch.log(r + tiny), torch.log(r / nn_scale.view(-1, 1, 1, 1) + tiny)), dim=-1
        )
        out = self.net(u)
        return out[..., : self.basis], out[..., self.basis :]


def _gather_robots(a: torch.Tensor, nbr: torch.Tensor) -> torch.Tensor:
    """(B, n, T, s) per-robot series, (B, n, k) ids -> (B, n, k, T, s) the neighbours' series."""
    bsz, n, t, s = a.shape
    k = nbr.shape[-1]
    flat = a.reshape(bsz, n, t * s)
    idx = nbr.reshape(bsz, n * k, 1).expand(bsz, n * k, t * s)
    return torch.gather(flat, 1, idx).view(bsz, n, k, t, s)


def local_regression(
    pos: torch.Tensor,
    vel: torch.Tensor,
    acc: torch.Tensor,
    nbr: torch.Tensor,
    basis: MessageBasis | None,
    nn_scale: torch.Tensor,
    ridge: float,
    keep: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """t-statistics of every message of every candidate in each robot's acceleration equation.

    Robot i: ``acc_i = Σ_{j∈N_i} Σ_m c_ijm msg_ijm + a_i x_i + b_i v_i + o_i`` (shared by the
    axes), ridge-solved, with one gain per candidate and message: the learned messages
    ``msg_m = g_m(r_ij) Δx_ij + h_m(r_ij) Δv_ij`` (the law's shape, shared by every pair), or the
    linear messages ``Δx, Δv`` when ``basis`` is None. Few unknowns per robot (k·m + 4), so
    short windows (tens of frames) still determine them.

    Args:
        pos, vel, acc: (B, n, T, s) finite differences.
        nbr: (B, n, k) candidate ids (not i itself).
        basis: the learned message functions, or None (linear messages).
        nn_scale: (B,) nearest-neighbour distance scale of each window.
        ridge: Tikhonov weight on the normalised Gram matrix.
        keep: optional (B, n, T) bool, the frames that enter robot i's equation (the others,
            e.g. :func:`contact_frames`, are dropped: their rows are zeroed and not counted).

    Returns:
        (B, n, k, m) t-statistics (m = K, or 2 for the linear messages), and (B, n) each
        equation's R² (uncentred).
    """
    bsz, n, t, s = pos.shape
    k = nbr.shape[-1]
    dx = _gather_robots(pos, nbr) - pos.unsqueeze(2)  # (B, n, k, T, s)
    dv = _gather_robots(vel, nbr) - vel.unsqueeze(2)
    if basis is None:
        msgs = [dx, dv]
    else:
        g, h = basis(dx.norm(dim=-1), nn_scale)
        msgs = [g[..., m, None] * dx + h[..., m, None] * dv for m in range(basis.basis)]
    m = len(msgs)
    cols = torch.stack(msgs, dim=3).reshape(bsz, n, k * m, t * s)
    eye = torch.eye(s, dtype=pos.dtype, device=pos.device)
    ones = eye[:, None, :].expand(s, t, s).reshape(1, 1, s, t * s).expand(bsz, n, s, t * s)
    own = torch.stack((pos, vel), dim=2).reshape(bsz, n, 2, t * s)
    x = torch.cat([cols, own, ones], dim=2)  # (B, n, q, T·s)
    y = acc.reshape(bsz, n, t * s)
    samples: int | torch.Tensor = t * s
    if keep is not None:
        rows = keep.to(x.dtype).repeat_interleave(s, dim=-1)  # (B, n, T·s), frame-major
        x, y = x * rows.unsqueeze(2), y * rows
        samples = rows.sum(-1)
    gram = x @ x.transpose(2, 3)
    rhs = (x @ y.unsqueeze(-1)).squeeze(-1)
    total = y.pow(2).sum(-1)
    _, tstat, rss = solve_normal_equations(gram, rhs, total, samples, ridge)
    return tstat[..., : k * m].reshape(bsz, n, k, m), explained(rss, total).clamp(0.0, 1.0)


def explained(rss: torch.Tensor, total: torch.Tensor) -> torch.Tensor:
    """R² = 1 − rss / total (any shape). A robot that never accelerates (total 0, or below the
    dtype's smallest normal number) has nothing to explain: 1, without the gradient 1/tiny of a
    clamped denominator, which overflowed float32 and gave inf × 0 = NaN (seed 2 of
    train-motion lost every weight to it)."""
    moving = total > torch.finfo(total.dtype).tiny  # subnormal totals too: 1/total overflows
    return torch.where(moving, 1.0 - rss / torch.where(moving, total, 1.0), 1.0)


def contact_frames(x: torch.Tensor, frames: torch.Tensor, margin: float) -> torch.Tensor:
    """Which robots touch another at the given interior frames of a window.

    Robots of radius R in contact sit at centre distance ≈ 2R, the smallest distance any pair
    reaches: robot i touches at frame t when its nearest other centre is closer than
    ``margin`` × the smallest pair distance over the frames looked at (unit-free). A window
    where nobody touches loses only the frames of its closest approach.

    Args:
        x: (B, n, d, s) positions.
        frames: (T,) interior frame ids (1 … d − 2): the centres of the second differences.
        margin: > 1.

    Returns:
        (B, n, T) bool, True where robot i touches at frame t − 1, t or t + 1.
    """
    n = x.shape[1]
    around = torch.stack((frames - 1, frames, frames + 1))  # (3, T)
    sub = x[:, :, around.reshape(-1)]  # (B, n, 3T, s)
    dist = (sub.unsqueeze(2) - sub.unsqueeze(1)).norm(dim=-1)  # (B, n, n, 3T)
    eye = torch.eye(n, dtype=torch.bool, device=x.device)
    dist = dist.masked_fill(eye[None, :, :, None], float("inf"))
    nearest_d = dist.amin(2)  # (B, n, 3T)
    floor = nearest_d.amin((1, 2), keepdim=True)
    touch = nearest_d < margin * floor
    return touch.view(*touch.shape[:2], 3, -1).any(2)


def nearest(dist: torch.Tensor, k: int) -> torch.Tensor:
    """(B, n, n) window-mean distances -> (B, n, k) ids of each robot's k nearest others."""
    n = dist.shape[-1]
    big = torch.finfo(dist.dtype).max
    masked = dist + torch.diag(torch.full((n,), big, dtype=dist.dtype, device=dist.device))
    return torch.topk(masked, k, dim=-1, largest=False).indices


def scatter_pairs(values: torch.Tensor, nbr: torch.Tensor, n: int) -> torch.Tensor:
    """(B, n, k, c) candidate values -> (B, n, n, c) dense, zero off the candidates."""
    bsz, _, k, c = values.shape
    out = values.new_zeros(bsz, n, n, c)
    return out.scatter(2, nbr.unsqueeze(-1).expand(bsz, n, k, c), values)
