"""Self-attention trajectory encoder (paper Fig. 2 and appendix), permutation-equivariant."""

from __future__ import annotations

import itertools
import math

import torch
from torch import nn

from identifier.config_parts import EncoderConfig
from identifier.edges import pairwise_sq_dists


def mlp(layers: tuple[int, ...], *, out_tanh: bool, zero_last: bool = False) -> nn.Sequential:
    """Fully connected net with tanh between layers (and after the last if ``out_tanh``)."""
    mods: list[nn.Module] = []
    for k, (a, b) in enumerate(itertools.pairwise(layers)):
        mods.append(nn.Linear(a, b))
        if k < len(layers) - 2 or out_tanh:
            mods.append(nn.Tanh())
    if zero_last:
        last = [m for m in mods if isinstance(m, nn.Linear)][-1]
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
    return nn.Sequential(*mods)


class TrajectoryEncoder(nn.Module):
    """Map trajectories to feature trajectories, their distance matrix Y and the solver's α, β.

    Blocks (paper Fig. 2): (i) a per-state MLP ``x_it ↦ x'_it``; (ii) softmax self-attention
    across robots, ``softmax(X'X'ᵀ/√(d·c)) X'`` with each robot's flattened (d·c) trajectory as
    query, key and value (the paper's 1/√d for c = 1); (iii) a per-robot MLP on each feature
    state; (iv) ``Y_ij = (1/d) Σ_t ‖x''_it − x''_jt‖²`` (mean over the window, so Y has the units
    of a squared feature and does not grow with d) and two heads on ``log(mean Y)``:
    ``α = exp(b·g_α)``, ``β = exp(−b·g_β)`` with g squashed by sigmoid or tanh (positive by
    construction, bounded). With ``config.residual`` (an :class:`~identifier.config_parts
    .EncoderConfig`) every block is a zero-initialised
    correction of an identity path, so at initialisation the features are the centred states.
    """

    def __init__(self, config: EncoderConfig) -> None:
        super().__init__()
        cfg = config
        self.config = cfg
        s, c_pre = cfg.pre_layers[0], cfg.pre_layers[-1]
        self.pre = mlp(cfg.pre_layers, out_tanh=cfg.pre_out_tanh, zero_last=cfg.residual)
        self.skip: nn.Linear | None = None
        if cfg.residual:
            self.skip = nn.Linear(s, c_pre, bias=False)
            with torch.no_grad():
                self.skip.weight.copy_(torch.eye(c_pre, s))
        self.gate = nn.Parameter(torch.zeros(())) if cfg.residual and cfg.attention else None
        self.post: nn.Sequential | None = None
        if cfg.post_layers is not None:
            self.post = mlp(cfg.post_layers, out_tanh=False, zero_last=cfg.residual)
        zero = cfg.residual
        self.head_alpha = mlp(cfg.head_layers, out_tanh=False, zero_last=zero)
        self.head_beta = mlp(cfg.head_layers, out_tanh=False, zero_last=zero)

    def _squash(self, g: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(g) if self.config.head_out == "sigmoid" else torch.tanh(g)

    def forward(
        self, states: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Encode a batch of windows.

        Args:
            states: (B, n, d, s) trajectories (positions in metres for flocking).

        Returns:
            feats (B, n, d, c), dist Y (B, n, n) in squared feature units, alpha (B,), beta (B,).
        """
        cfg = self.config
        x = states
        if cfg.center:
            x = x - x.mean(dim=1, keepdim=True)
        f = self.pre(x)
        if self.skip is not None:
            f = f + self.skip(x)
        if cfg.attention:
            bsz, n, d, c = f.shape
            flat = f.reshape(bsz, n, d * c)
            att = torch.softmax(flat @ flat.transpose(1, 2) / math.sqrt(d * c), dim=-1) @ flat
            att = att.reshape(bsz, n, d, c)
            f = f + self.gate * att if self.gate is not None else att
        if self.post is not None:
            f = f + self.post(f) if cfg.residual else self.post(f)
        dist = pairwise_sq_dists(f) / f.shape[2]
        tiny = torch.finfo(dist.dtype).tiny
        z = torch.log(dist.mean(dim=(1, 2)) + tiny).unsqueeze(-1)  # (B, 1)
        b = cfg.head_scale
        alpha = torch.exp(b * self._squash(self.head_alpha(z))).squeeze(-1)
        beta = torch.exp(-b * self._squash(self.head_beta(z))).squeeze(-1)
        return f, dist, alpha, beta
