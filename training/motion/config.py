"""`swarmgraph train-motion`'s configuration and its checks (before any work, by name)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from identifier import IdentifierConfig
from training.motion.mixture import MixtureConfig

__all__ = ["MotionTrainConfig", "check_motion"]


@dataclass(frozen=True)
class MotionTrainConfig:
    """`swarmgraph train-motion`: the motion-aware identifier on the training mix."""

    steps: int = 3000
    """Optimiser updates (one batch each)."""
    batch_size: int = 4
    """Windows per update (one source, one robot count and one length per batch)."""
    lr: float = 3e-3
    """Adam learning rate."""
    lr_final_fraction: float = 0.1
    """Cosine-decay the learning rate to this fraction of ``lr`` by the last update."""
    grad_clip: float = 10.0
    """Global gradient-norm clip (0 disables)."""
    aux_weight: float = 3.0
    """Weight of the pair-logit ranking term (binary cross-entropy against the target)."""
    output_weight: float = 0.0
    """Weight of the same cross-entropy on the output weights (after Algorithm 1 and the
    calibration): 0 (the shipped recipe) leaves them to the paper's l1 loss alone."""
    seed: int = 0
    """The one seed: model initialisation and every window of the mix."""
    init: str | None = None
    """Start from this checkpoint's weights (same architecture)."""
    out: str = "checkpoints/motion.pt"
    """Checkpoint written every ``checkpoint_every`` updates and at the end."""
    checkpoint_every: int = 250
    """Checkpoint period, in updates."""
    log_every: int = 50
    """Progress line period, in updates (also appended to ``<out>.log.jsonl``)."""
    warm_batches: int = 30
    """Batches of the mix whose pair features set the pair network's feature scale and fit its
    linear read-out before the first update (0: start from zero read-out weights)."""
    progress: bool = True
    """Show a progress bar."""
    mixture: MixtureConfig = field(default_factory=MixtureConfig)
    """The training windows."""
    identifier: IdentifierConfig = field(default_factory=IdentifierConfig.motion_aware)
    """The identifier (the motion-aware preset)."""

    def lr_at(self, step: int) -> float:
        """Learning rate of update ``step`` (0-based), cosine from ``lr`` to the final fraction."""
        progress = min(step / max(self.steps - 1, 1), 1.0)
        cosine = 0.5 * (1 + math.cos(math.pi * progress))
        return self.lr * (self.lr_final_fraction + (1 - self.lr_final_fraction) * cosine)


def check_motion(cfg: MotionTrainConfig) -> None:
    """Raise ValueError naming the first field of ``cfg`` that cannot work."""
    if isinstance(cfg.warm_batches, bool) or not isinstance(cfg.warm_batches, int):
        raise ValueError(f"warm_batches must be an int >= 0, got {cfg.warm_batches!r}")
    if cfg.warm_batches < 0:
        raise ValueError(f"warm_batches must be an int >= 0, got {cfg.warm_batches!r}")
    for name in ("steps", "batch_size", "checkpoint_every", "log_every"):
        value = getattr(cfg, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    for name in ("lr", "lr_final_fraction", "grad_clip", "aux_weight", "output_weight"):
        value = getattr(cfg, name)
        if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be a finite float >= 0, got {value!r}")
    if cfg.identifier.encoder.kind != "motion":
        kind = cfg.identifier.encoder.kind
        raise ValueError(f"identifier.encoder.kind must be 'motion' for train-motion, got {kind!r}")
