"""The motion encoder's pair network: pair features to symmetric logits (a learned graph prior)."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from identifier.edges import offdiag_mask
from identifier.encoder import mlp

__all__ = ["CONTEXT", "PairNetwork"]

CONTEXT = 6
"""Window context features: log frames, log robots, lag-1 autocorrelation, its log gap to 1,
and how much of the accelerations the global and the local regressions explain (R²)."""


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

    def forward(self, feats: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, n, n, width) symmetric features -> (B, n, n) symmetric logits and the
        (B, n, n, hidden) pair embedding after the aggregation rounds (symmetric in i, j)."""
        n = feats.shape[1]
        off = offdiag_mask(n, dtype=feats.dtype, device=feats.device)
        z = (feats - self.feat_mean) / self.feat_scale
        e = self.embed(z)
        for layer in self.rounds:
            h = (e * off[..., None]).sum(2) / (n - 1)  # (B, n, hidden): each robot's pairs
            hi, hj = h.unsqueeze(2), h.unsqueeze(1)
            e = e + layer(torch.cat([e, hi + hj, hi * hj], dim=-1))
        logit = (self.out(e) + self.skip(self.readout_inputs(z))).squeeze(-1)
        return 0.5 * (logit + logit.transpose(1, 2)), e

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
