"""The motion-aware encoder: motion evidence per robot pair, a pair network, Algorithm 1's input.

Blocks (each pair feature is symmetrised as ``F_ij + F_ji`` and ``|F_ij − F_ji|``):

1. **fixed statistics** (no parameters, :mod:`identifier.motion`, :mod:`identifier.precision`):
   t-statistics of the global acceleration regression (second differences on every position and
   the own velocity) and of its first-order variant, per direction and pooled (t_ij + t_ji); the
   spectral-precision scores; window-mean and minimum distances in units of the window's
   nearest-neighbour distance;
2. **learned local regression**: robot i's acceleration regressed on one learned message per
   candidate, ``g(r_ij)Δx_ij + h(r_ij)Δv_ij``, for its k nearest robots, with message functions
   g, h of the distance learned end to end (the law's shape, e.g. flocking's bump-weighted
   gradient and velocity consensus); one gain per candidate, so its t-statistic tells whether
   that neighbour's motion actually enters i's acceleration;
3. **pair network**: an MLP on the pair features and window context (frames, robots, motion
   smoothness), with rounds of pair → robot → pair aggregation (a learned prior over graphs);
   its logit plus a fixed prior (the acceleration regression's pooled evidence, so an unfamiliar
   window falls back to the regression's ranking) is s_ij, which gives Algorithm 1's input
   ``Y_ij = exp(−s_ij)``; two heads give α, β.

The input is positions only, (B, n, d, s), in any units and at any frame spacing: the window is
standardised first (unit-free), distances enter only as ratios, and accelerations and velocities
only through t-statistics, which do not depend on the frame spacing. Permutation-equivariant,
any n ≥ 2, d ≥ 3.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from identifier.edges import offdiag_mask
from identifier.encoder import mlp
from identifier.motion import (
    acceleration_regression,
    finite_differences,
    solve_normal_equations,
    standardize_positions,
    velocity_regression,
)
from identifier.motion_config import MotionConfig
from identifier.precision import normalized_scores, spectral_precision

__all__ = ["MotionEncoder", "local_regression", "pair_feature_count"]

CONTEXT = 6
"""Window context features: log frames, log robots, lag-1 autocorrelation, its log gap to 1,
and how much of the accelerations the global and the local regressions explain (R²)."""


PRIOR_CHANNEL = CONTEXT + 4
"""Feature channel of the acceleration regression's pooled evidence slog(t_ij + t_ji)."""

DISTANCE_FRAMES = 256
"""Window-mean and minimum distances are taken over at most this many frames (evenly spaced)."""


def _even(total: int, count: int, device: torch.device) -> torch.Tensor:
    """``count`` evenly spaced indices in [0, total)."""
    return torch.linspace(0, total - 1, count, device=device).round().long()


def _slog(t: torch.Tensor) -> torch.Tensor:
    """Signed log ``sign(t)·log(1 + |t|)``: t-statistics grow like √d; this keeps them O(1)."""
    return torch.sign(t) * torch.log1p(t.abs())


def _symmetric(directed: torch.Tensor) -> torch.Tensor:
    """(B, n, n, c) directed pair features -> (B, n, n, 2c) ``[F + Fᵀ, |F − Fᵀ|]``."""
    tr = directed.transpose(1, 2)
    return torch.cat([directed + tr, (directed - tr).abs()], dim=-1)


def pair_feature_count(cfg: MotionConfig) -> int:
    """Width of the pair network's input for ``cfg``."""
    width = CONTEXT
    if cfg.use_global:
        width += 6  # acceleration and velocity regressions, each symmetrised, + pooled
    if cfg.use_local:
        messages = cfg.basis if cfg.basis > 0 else 2
        width += 2 * messages + 1  # t-statistics symmetrised + candidate count
    if cfg.use_precision:
        width += 1
    if cfg.use_distance:
        width += 3
    return width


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
    gram = x @ x.transpose(2, 3)
    rhs = (x @ y.unsqueeze(-1)).squeeze(-1)
    total = y.pow(2).sum(-1)
    _, tstat, rss = solve_normal_equations(gram, rhs, total, t * s, ridge)
    r2 = 1.0 - rss / total.clamp_min(torch.finfo(total.dtype).tiny)
    return tstat[..., : k * m].reshape(bsz, n, k, m), r2.clamp(0.0, 1.0)


def _nearest(dist: torch.Tensor, k: int) -> torch.Tensor:
    """(B, n, n) window-mean distances -> (B, n, k) ids of each robot's k nearest others."""
    n = dist.shape[-1]
    big = torch.finfo(dist.dtype).max
    masked = dist + torch.diag(torch.full((n,), big, dtype=dist.dtype, device=dist.device))
    return torch.topk(masked, k, dim=-1, largest=False).indices


def _scatter_pairs(values: torch.Tensor, nbr: torch.Tensor, n: int) -> torch.Tensor:
    """(B, n, k, c) candidate values -> (B, n, n, c) dense, zero off the candidates."""
    bsz, _, k, c = values.shape
    out = values.new_zeros(bsz, n, n, c)
    return out.scatter(2, nbr.unsqueeze(-1).expand(bsz, n, k, c), values)


def _context(x: torch.Tensor) -> torch.Tensor:
    """(B, n, d, s) standardised windows -> (B, 4) window descriptors, each O(1):
    log frames / 8, log robots / 4, the lag-1 autocorrelation ρ of the robots' deviations from
    their window means (0 for i.i.d. samples, → 1 for smooth motion) and log(1 − ρ) / 6."""
    _, n, d, _ = x.shape
    dev = x - x.mean(dim=2, keepdim=True)
    num = (dev[:, :, 1:] * dev[:, :, :-1]).sum(dim=(1, 2, 3))
    den = dev.pow(2).sum(dim=(1, 2, 3)).clamp_min(torch.finfo(x.dtype).tiny)
    rho = (num / den).clamp(-1.0, 1.0)
    log_gap = torch.log((1.0 - rho).clamp_min(1e-6)) / 6.0
    frames = torch.full_like(rho, math.log(d) / 8.0)  # O(1) inputs for the pair network
    robots = torch.full_like(rho, math.log(n) / 4.0)
    return torch.stack((frames, robots, rho, log_gap), dim=-1)


class PairNetwork(nn.Module):
    """Pair features -> symmetric logits, with rounds of pair → robot → pair aggregation.

    ``logit = w(c)·z + out(e)`` with ``z`` the features standardised by two buffers
    (per-channel mean and scale, set by :meth:`fit_linear_readout`), ``w(c)·z`` a linear
    read-out whose weights depend linearly on the window context c (the first
    :data:`CONTEXT` features: which statistics to trust depends on the kind of window) and
    ``e`` the pair embedding after the aggregation rounds; ``out`` starts at zero, so the
    network starts as its read-out and learns corrections.
    """

    feat_mean: torch.Tensor
    feat_scale: torch.Tensor

    def __init__(self, width: int, hidden: int, rounds: int) -> None:
        super().__init__()
        self.register_buffer("feat_mean", torch.zeros(width))
        self.register_buffer("feat_scale", torch.ones(width))
        self.embed = mlp((width, hidden, hidden), out_tanh=True)
        self.rounds = nn.ModuleList(
            mlp((3 * hidden, hidden, hidden), out_tanh=False, zero_last=True) for _ in range(rounds)
        )
        self.out = nn.Linear(hidden, 1)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)
        self.skip = nn.Linear(width * (1 + CONTEXT), 1, bias=False)  # the read-out w(c)·z
        nn.init.zeros_(self.skip.weight)

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        """(B, n, n, width) symmetric features -> (B, n, n) symmetric logits."""
        n = feats.shape[1]
        off = offdiag_mask(n, dtype=feats.dtype, device=feats.device)
        z = (feats - self.feat_mean) / self.feat_scale
        e = self.embed(z)
        for layer in self.rounds:
            h = (e * off[..., None]).sum(2) / (n - 1)  # (B, n, hidden): each robot's pairs
            hi, hj = h.unsqueeze(2), h.unsqueeze(1)
            e = e + layer(torch.cat([e, hi + hj, hi * hj], dim=-1))
        logit = (self.out(e) + self.skip(self.readout_inputs(z))).squeeze(-1)
        return 0.5 * (logit + logit.transpose(1, 2))

    @staticmethod
    def readout_inputs(z: torch.Tensor) -> torch.Tensor:
        """(..., width) standardised features -> (..., width·(1 + C)) ``[z, c_1 z, …, c_C z]``."""
        ctx = z[..., :CONTEXT]
        return torch.cat([z, (ctx.unsqueeze(-1) * z.unsqueeze(-2)).flatten(-2)], dim=-1)

    @torch.no_grad()
    def fit_linear_readout(
        self,
        feats: torch.Tensor,
        labels: torch.Tensor,
        *,
        offset: torch.Tensor | None = None,
        steps: int = 300,
        lr: float = 0.05,
    ) -> float:
        """Set the feature scale from data and fit the linear read-out by logistic regression.

        A deterministic warm start (full-batch Adam from zero weights), so the network begins
        as the best linear combination of its features and its nonlinear part learns the rest.

        Args:
            feats: (P, width) pair features (e.g. every pair i < j of some training windows).
            labels: (P,) soft labels in [0, 1].
            offset: (P,) fixed logits added to the read-out (the encoder's prior), or None.
            steps: full-batch optimisation steps.
            lr: their learning rate.

        Returns:
            The final mean binary cross-entropy.
        """
        mean = feats.mean(0)
        scale = feats.std(0).clamp_min(1e-3)
        self.feat_mean.copy_(mean)
        self.feat_scale.copy_(scale)
        z = self.readout_inputs((feats - mean) / scale)
        w = torch.zeros(z.shape[1], dtype=feats.dtype, requires_grad=True)
        b = torch.zeros((), dtype=feats.dtype, requires_grad=True)
        opt = torch.optim.Adam([w, b], lr=lr)
        loss = torch.zeros(())
        with torch.enable_grad():
            for _ in range(steps):
                opt.zero_grad()
                logit = z @ w + b if offset is None else z @ w + b + offset
                loss = F.binary_cross_entropy_with_logits(logit, labels)
                loss.backward()
                opt.step()
        self.skip.weight.copy_(w.detach().unsqueeze(0))
        self.out.bias.copy_(b.detach().reshape(1))
        return float(loss)


class MotionEncoder(nn.Module):
    """Positions (B, n, d, s) -> Algorithm 1's input Y, α, β and the pair logits.

    See the module docstring for the blocks.
    """

    def __init__(self, cfg: MotionConfig, head_layers: tuple[int, ...], head_scale: float) -> None:
        super().__init__()
        self.cfg = cfg
        self.basis = MessageBasis(cfg.basis, cfg.basis_hidden) if cfg.basis > 0 else None
        self.pairs = PairNetwork(pair_feature_count(cfg), cfg.hidden, cfg.node_rounds)
        self.head_alpha = mlp(head_layers, out_tanh=False, zero_last=True)
        self.head_beta = mlp(head_layers, out_tanh=False, zero_last=True)
        self.head_scale = head_scale

    def prior(self, feats: torch.Tensor) -> torch.Tensor:
        """(B, n, n, width) features -> (B, n, n) fixed logits: ``prior_weight`` × the acceleration
        regression's pooled evidence ``slog(t_ij + t_ji)`` (0 without the global regressions).

        Not learned: the pair network learns corrections on top of it, so where a window is
        unlike the training mix the identifier falls back to the regression's ranking."""
        if not self.cfg.use_global or self.cfg.prior_weight == 0:
            return feats.new_zeros(feats.shape[:-1])
        return self.cfg.prior_weight * feats[..., PRIOR_CHANNEL]

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """(B, n, d, s) positions -> (B, n, n, width) symmetric pair features (unit-free)."""
        cfg = self.cfg
        x = standardize_positions(x)
        bsz, n, d, _ = x.shape
        sub = x if d <= DISTANCE_FRAMES else x[:, :, _even(d, DISTANCE_FRAMES, x.device)]
        dist_t = (sub.unsqueeze(2) - sub.unsqueeze(1)).norm(dim=-1)  # (B, n, n, d')
        mean_d = dist_t.mean(-1)
        eye = torch.eye(n, dtype=x.dtype, device=x.device)
        big = mean_d.detach().amax() + 1.0
        nn_scale = (mean_d.detach() + big * eye).amin(-1).median(-1).values.clamp_min(1e-6)
        global_r2 = x.new_zeros(bsz)
        local_r2 = x.new_zeros(bsz)
        parts = []
        with torch.no_grad():
            if cfg.use_global:  # fixed statistics in float64: long windows, ill-conditioned
                x64 = x.double()
                fit = acceleration_regression(x64)
                vel_t = velocity_regression(x64).tstat
                stacked = torch.stack((fit.tstat, vel_t), dim=-1).to(x.dtype)
                parts.append(_symmetric(_slog(stacked)))
                # the pooled evidence of both equations, t_ij + t_ji, before any squashing
                pooled = stacked + stacked.transpose(1, 2)
                parts.append(_slog(pooled))
                global_r2 = fit.r2.mean(-1).to(x.dtype)
            if cfg.use_precision:
                q = normalized_scores(spectral_precision(x)).to(x.dtype)
                parts.append(torch.tanh(q).unsqueeze(-1))
            if cfg.use_distance:
                tiny = 1e-6
                scale = nn_scale.view(-1, 1, 1)
                rel = torch.stack(
                    (
                        torch.log(mean_d / scale + tiny),
                        torch.log(dist_t.amin(-1) / scale + tiny),
                        torch.log(mean_d + tiny),
                    ),
                    dim=-1,
                )
                parts.append(rel)
        if cfg.use_local:
            k = min(cfg.neighbours, n - 1)
            nbr = _nearest(mean_d.detach(), k)
            pos, vel, acc = finite_differences(x)
            t = pos.shape[2]
            if t > cfg.local_samples:
                idx = _even(t, cfg.local_samples, x.device)
                pos, vel, acc = pos[:, :, idx], vel[:, :, idx], acc[:, :, idx]
            tstat, r2 = local_regression(pos, vel, acc, nbr, self.basis, nn_scale, cfg.local_ridge)
            local_r2 = r2.mean(-1)
            dense = _scatter_pairs(_slog(tstat), nbr, n)
            cand = _scatter_pairs(torch.ones_like(tstat[..., :1]), nbr, n)
            parts += [_symmetric(dense), cand + cand.transpose(1, 2)]
        ctx = torch.cat([_context(x), global_r2[:, None], local_r2[:, None]], dim=-1)
        feats = torch.cat([ctx.view(bsz, 1, 1, CONTEXT).expand(bsz, n, n, CONTEXT), *parts], -1)
        return feats * offdiag_mask(n, dtype=x.dtype, device=x.device)[..., None]

    def forward(
        self, states: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Encode a batch of windows.

        Args:
            states: (B, n, d, s) positions (any units and frame spacing), d >= 3.

        Returns:
            Y (B, n, n) = exp(−logits) off the diagonal (0 on it), α (B,), β (B,) and the
            logits (B, n, n) (large for edges; diagonal 0).
        """
        n = states.shape[1]
        off = offdiag_mask(n, dtype=states.dtype, device=states.device)
        feats = self.features(states)
        logits = (self.pairs(feats) + self.prior(feats)) * off
        dist = torch.exp(-logits.clamp(-30.0, 30.0)) * off
        z = torch.log(dist.sum((1, 2)) / (n * (n - 1))).unsqueeze(-1)
        b = self.head_scale
        alpha = torch.exp(b * torch.tanh(self.head_alpha(z))).squeeze(-1)
        beta = torch.exp(-b * torch.tanh(self.head_beta(z))).squeeze(-1)
        return dist, alpha, beta, logits
