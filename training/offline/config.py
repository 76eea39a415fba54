"""`swarmgraph train-offline`'s configuration and its checks (before any work, by name)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from envs.numbers import is_integer, is_real
from identifier import IdentifierConfig
from training.core.checks import check_run_name
from training.core.config import Device
from training.core.dataset import Dataset

__all__ = ["OfflineConfig", "check_offline", "check_offline_data"]


@dataclass(frozen=True)
class OfflineConfig:
    """`swarmgraph train-offline`: minibatch training from recorded datasets."""

    datasets: tuple[str, ...] = ("datasets/flocking-seed0",)
    """Dataset directories to train from (written by `swarmgraph record`)."""
    heldout: str | None = None
    """A held-out dataset directory; None splits ``heldout_fraction`` off the training data."""
    heldout_fraction: float = 0.1
    """Fraction of every training chunk's windows held out when ``heldout`` is None (0: none)."""
    heldout_max_windows: int = 256
    """At most this many held-out windows are evaluated (the first ones, in file order)."""
    steps: int = 2000
    """Optimiser updates (one per minibatch)."""
    batch_size: int = 16
    """Windows per minibatch (all of one robot count n), summed over processes."""
    seed: int = 0
    """The one seed of the run: model initialisation, held-out split and minibatch order."""
    lr: float = 3e-3
    """Adam learning rate."""
    grad_clip: float = 10.0
    """Global gradient-norm clip (0 disables)."""
    eval_every: int = 200
    """Held-out evaluation period, in updates (0 disables periodic evaluation)."""
    checkpoint_every: int = 200
    """Checkpoint period, in updates (a final checkpoint is always written)."""
    threshold: float = 0.1
    """Edge threshold for F1 in the held-out evaluation."""
    cache_mb: float = 1024.0
    """Decoded chunks kept in memory, MiB per dataset (least recently used are dropped)."""
    run_root: str = "runs"
    """Folder holding run directories."""
    name: str | None = None
    """Run name (default: offline-seed<seed>)."""
    resume: str | None = None
    """A run directory to continue from its last checkpoint (same step counter and order)."""
    device: Device = "auto"
    """auto | cpu | cuda, resolved once at start-up (under torchrun: cuda:LOCAL_RANK)."""
    progress: bool = True
    """Show a progress bar (rank 0 only)."""
    identifier: IdentifierConfig = field(default_factory=IdentifierConfig)
    """The identifier (encoder + solver)."""

    @property
    def run_name(self) -> str:
        """The run directory's name."""
        return self.name or f"offline-seed{self.seed}"


def check_offline(cfg: OfflineConfig) -> None:
    """Raise `ValueError` naming the first field of an offline run config that cannot work."""
    if not cfg.datasets or not all(isinstance(d, str) and d for d in cfg.datasets):
        raise ValueError(f"datasets must name at least one dataset directory, got {cfg.datasets!r}")
    for name in ("steps", "batch_size", "heldout_max_windows"):
        if not is_integer(getattr(cfg, name)) or getattr(cfg, name) < 1:
            raise ValueError(f"{name} must be >= 1, got {getattr(cfg, name)!r}")
    for name in ("eval_every", "checkpoint_every", "seed"):
        if not is_integer(getattr(cfg, name)) or getattr(cfg, name) < 0:
            raise ValueError(f"{name} must be an int >= 0, got {getattr(cfg, name)!r}")
    frac = cfg.heldout_fraction
    if not (is_real(frac) and 0.0 <= frac < 1.0):
        raise ValueError(f"heldout_fraction must be in [0, 1), got {frac!r}")
    rules = {"lr": "> 0", "grad_clip": ">= 0", "threshold": ">= 0", "cache_mb": "> 0"}
    for name, rule in rules.items():
        value = getattr(cfg, name)
        ok = is_real(value) and math.isfinite(value)
        if not (ok and (value > 0 if rule == "> 0" else value >= 0)):
            raise ValueError(f"{name} must be a finite float {rule}, got {value!r}")
    check_run_name(cfg.name)


def check_offline_data(cfg: OfflineConfig, data: list[Dataset]) -> None:
    """The datasets must hold what the identifier reads (s state dims per window)."""
    for path, ds in zip(cfg.datasets, data, strict=True):
        s = int(ds.metadata["state_dim"])
        if s != cfg.identifier.state_dim:
            raise ValueError(
                f"identifier.encoder.pre_layers must start at the datasets' state dim, got "
                f"{cfg.identifier.encoder.pre_layers!r}, but {path!r} holds s = {s}"
            )
