"""The motion-aware encoder: motion evidence per robot pair, a pair network, Algorithm 1's input.

Blocks (each pair feature is symmetrised as ``F_ij + F_ji`` and ``|F_ij − F_ji|``):

1. **fixed statistics** (no parameters, :mod:`identifier.motion`, :mod:`identifier.precision`):
   t-statistics of the global acceleration regression (second differences on every position and
   the own velocity) and of its first-order variant, per direction and pooled (t_ij + t_ji); the
   joint reciprocal and attractive fits and their equal-gain edge log-odds
   (:mod:`identifier.motion_equal_gain`); the spectral-precision scores; window-mean and
   minimum distances in units of the window's nearest-neighbour distance;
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

from identifier.edges import offdiag_mask
from identifier.encoder import mlp
from identifier.motion import (
    acceleration_regression,
    finite_differences,
    standardize_positions,
    velocity_regression,
)
from identifier.motion_attractive import attractive_fit
from identifier.motion_config import MotionConfig
from identifier.motion_equal_gain import equal_gain_fit
from identifier.motion_local import (
    MessageBasis,
    contact_frames,
    local_regression,
    nearest,
    scatter_pairs,
)
from identifier.motion_pairs import CONTEXT, PairNetwork
from identifier.motion_reciprocal import reciprocal_regression
from identifier.precision import normalized_scores, spectral_precision

__all__ = ["MotionEncoder", "local_regression", "pair_feature_count"]


PRIOR_CHANNEL = CONTEXT + 4
"""Feature channel of the acceleration regression's pooled evidence slog(t_ij + t_ji)."""

RECIPROCAL_CHANNEL = CONTEXT + 6
"""Feature channel of the reciprocal acceleration regression's slog(t_ij) (``reciprocal``); the
attractive one's (``attractive``) follows the reciprocal block's two channels when it is on."""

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
    if cfg.reciprocal:
        width += 2  # the reciprocal acceleration and velocity regressions (symmetric)
    if cfg.attractive:
        width += 2  # the same under c_ij >= 0
    if cfg.equal_gain:
        width += 2  # their equal-gain edge log-odds
    if cfg.use_local:
        messages = cfg.basis if cfg.basis > 0 else 2
        width += 2 * messages + 1  # t-statistics symmetrised + candidate count
    if cfg.use_precision:
        width += 1
    if cfg.use_distance:
        width += 3
    return width


def _global_features(
    x64: torch.Tensor, cfg: MotionConfig, dtype: torch.dtype
) -> tuple[list[torch.Tensor], torch.Tensor]:
    """(B, n, d, s) float64 standardised windows -> the global regressions' pair features
    (per-robot t-statistics symmetrised, their pooled evidence t_ij + t_ji and, with
    ``cfg.reciprocal``, the reciprocal regressions' t-statistics, and with ``cfg.attractive``
    those of the attractive ones, with ``cfg.equal_gain`` their equal-gain log-odds), in
    ``dtype``, and the
    acceleration regression's mean R² (B,)."""
    fit = acceleration_regression(x64, ridge=cfg.global_ridge)
    vel_t = velocity_regression(x64, ridge=cfg.global_ridge).tstat
    # every statistic is squashed in float64 and cast after: a noise-free window's t-statistic
    # can pass float32's range (1e146 was seen), its signed log cannot
    stacked = torch.stack((fit.tstat, vel_t), dim=-1)
    # the pooled evidence of both equations, t_ij + t_ji, before any squashing
    parts = [
        _symmetric(_slog(stacked).to(dtype)),
        _slog(stacked + stacked.transpose(1, 2)).to(dtype),
    ]
    if cfg.attractive:  # one solve gives both: the attractive fit starts from the reciprocal one
        acc, acc_free, acc_sys = attractive_fit(x64, ridge=cfg.global_ridge)
        vel, vel_free, vel_sys = attractive_fit(x64, ridge=cfg.global_ridge, first_order=True)
    elif cfg.reciprocal:
        acc_free = reciprocal_regression(x64, ridge=cfg.global_ridge)
        vel_free = reciprocal_regression(x64, ridge=cfg.global_ridge, first_order=True)
    if cfg.reciprocal:
        parts.append(_slog(torch.stack((acc_free.tstat, vel_free.tstat), dim=-1)).to(dtype))
    if cfg.attractive:
        parts.append(_slog(torch.stack((acc.tstat, vel.tstat), dim=-1)).to(dtype))
    if cfg.equal_gain:
        acc_eg = equal_gain_fit(acc_free.coef, acc_sys, acc.coef, acc.tstat).logit
        vel_eg = equal_gain_fit(vel_free.coef, vel_sys, vel.coef, vel.tstat).logit
        parts.append(_slog(torch.stack((acc_eg, vel_eg), dim=-1)).to(dtype))
    return parts, fit.r2.mean(-1).to(dtype)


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
        self.weight_head: nn.Linear | None = None
        if cfg.weight_head:  # r_ij starts at 0: the model starts as without it
            self.weight_head = nn.Linear(cfg.hidden, 1)
            nn.init.zeros_(self.weight_head.weight)
            nn.init.zeros_(self.weight_head.bias)

    def prior(self, feats: torch.Tensor) -> torch.Tensor:
        """(B, n, n, width) features -> (B, n, n) fixed logits: ``prior_weight`` × the acceleration
        regression's pooled evidence ``slog(t_ij + t_ji)``, or with ``reciprocal`` the reciprocal
        regression's ``slog(t_ij)``, or with ``attractive`` the attractive one's, or with
        ``equal_gain_prior`` the equal-gain log-odds ``slog(logit_ij)`` (0 without the global
        regressions).

        Not learned: the pair network learns corrections on top of it, so where a window is
        unlike the training mix the identifier falls back to the regression's ranking."""
        if not self.cfg.use_global or self.cfg.prior_weight == 0:
            return feats.new_zeros(feats.shape[:-1])
        channel = RECIPROCAL_CHANNEL if self.cfg.reciprocal else PRIOR_CHANNEL
        if self.cfg.attractive:
            channel = RECIPROCAL_CHANNEL + (2 if self.cfg.reciprocal else 0)
        if self.cfg.equal_gain_prior:  # its block follows the attractive one's two channels
            channel += 2
        return self.cfg.prior_weight * feats[..., channel]

    def features(self, x: torch.Tensor, exact: torch.Tensor | None = None) -> torch.Tensor:
        """(B, n, d, s) positions -> (B, n, n, width) symmetric pair features (unit-free).

        ``exact``: the same positions as the caller gave them (e.g. float64 before the cast to
        the model's dtype); the global regressions run in float64 on them, since noise-free or
        long windows make those regressions ill-conditioned.
        """
        cfg = self.cfg
        source = x if exact is None else exact
        x64_in = standardize_positions(source.double()) if cfg.use_global else None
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
            if x64_in is not None:
                global_parts, global_r2 = _global_features(x64_in, cfg, x.dtype)
                parts += global_parts
            if cfg.use_precision and d >= cfg.precision_min_ratio * n:
                q = normalized_scores(spectral_precision(x)).to(x.dtype)
                parts.append(torch.tanh(q).unsqueeze(-1))
            elif cfg.use_precision:  # too few frames for n robots' covariance: the channel off
                parts.append(x.new_zeros(bsz, n, n, 1))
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
            local_parts, local_r2 = self._local(x, mean_d, nn_scale)
            parts += local_parts
        ctx = torch.cat([_context(x), global_r2[:, None], local_r2[:, None]], dim=-1)
        feats = torch.cat([ctx.view(bsz, 1, 1, CONTEXT).expand(bsz, n, n, CONTEXT), *parts], -1)
        return feats * offdiag_mask(n, dtype=x.dtype, device=x.device)[..., None]

    def _local(
        self, x: torch.Tensor, mean_d: torch.Tensor, nn_scale: torch.Tensor
    ) -> tuple[list[torch.Tensor], torch.Tensor]:
        """The learned local regression's pair channels (slog t, candidate flags) and (B,) R²
        of (B, n, d, s) standardised positions; (B, n, n) window-mean distances pick the
        candidates."""
        cfg = self.cfg
        n = x.shape[1]
        k = min(cfg.neighbours, n - 1)
        nbr = nearest(mean_d.detach(), k)
        pos, vel, acc = finite_differences(x)
        t = pos.shape[2]
        idx = torch.arange(t, device=x.device)
        if t > cfg.local_samples:
            idx = _even(t, cfg.local_samples, x.device)
            pos, vel, acc = pos[:, :, idx], vel[:, :, idx], acc[:, :, idx]
        keep = None
        if cfg.contact_margin > 0:  # interior frame k of the differences is frame k + 1
            keep = ~contact_frames(x.detach(), idx + 1, cfg.contact_margin)
        tstat, r2 = local_regression(
            pos, vel, acc, nbr, self.basis, nn_scale, cfg.local_ridge, keep
        )
        dense = scatter_pairs(_slog(tstat), nbr, n)
        cand = scatter_pairs(torch.ones_like(tstat[..., :1]), nbr, n)
        return [_symmetric(dense), cand + cand.transpose(1, 2)], r2.mean(-1)

    def forward(
        self, states: torch.Tensor, exact: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """Encode a batch of windows.

        Args:
            states: (B, n, d, s) positions (any units and frame spacing), d >= 3.
            exact: the same positions at the caller's precision (see :meth:`features`).

        Returns:
            Y (B, n, n) = exp(−logits) off the diagonal (0 on it), α (B,), β (B,), the
            logits (B, n, n) (large for edges; diagonal 0) and the weight head's (B, n, n)
            symmetric term r_ij for the pairwise calibration (None without ``weight_head``).
        """
        n = states.shape[1]
        off = offdiag_mask(n, dtype=states.dtype, device=states.device)
        feats = self.features(states, exact)
        net, emb = self.pairs(feats)
        weight = None if self.weight_head is None else self.weight_head(emb).squeeze(-1) * off
        bound = self.cfg.correction_bound
        if bound > 0:  # a bounded correction: the fixed prior's strong evidence stands
            net = bound * torch.tanh(net / bound)
        logits = (net + self.prior(feats)) * off
        dist = torch.exp(-logits.clamp(-30.0, 30.0)) * off
        z = torch.log(dist.sum((1, 2)) / (n * (n - 1))).unsqueeze(-1)
        b = self.head_scale
        alpha = torch.exp(b * torch.tanh(self.head_alpha(z))).squeeze(-1)
        beta = torch.exp(-b * torch.tanh(self.head_beta(z))).squeeze(-1)
        return dist, alpha, beta, logits, weight
