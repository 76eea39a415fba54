"""`swarmgraph record`'s configuration and its checks (before any work, by name)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from envs.numbers import is_integer, is_real
from training.windows import EpisodeConfig, check_episodes

__all__ = ["RecordConfig", "check_record"]


@dataclass(frozen=True)
class RecordConfig:
    """`swarmgraph record`: write windows and ground-truth graphs to disk (docs/datasets.md)."""

    source: Literal["flocking", "formation", "gaussian"] = "flocking"
    """flocking | formation: scripted env episodes through TrajectoryWindow; gaussian: the
    paper's sampler, an Erdős–Rényi graph G(n, p) and x ~ N(0, L⁺ + σI), one window per graph."""
    n_episodes: int = 100
    """Episodes to record (env sources), or graphs to draw (gaussian)."""
    windows_per_episode: int = 10
    """Env sources: windows taken per episode, evenly spaced in time."""
    window: int = 10
    """Env sources: window length d, env steps (paper: 10)."""
    target: Literal["mean", "last"] = "mean"
    """Env sources: target graph over the window (paper: the mean)."""
    samples: int = 10_000
    """Gaussian source: samples d per window (paper: 10000)."""
    sigma: float = 0.1
    """Gaussian source: isotropic variance σ added to L⁺ (paper: 0.1)."""
    seed: int = 0
    """The one seed every episode and graph is drawn from (episode i uses episode_rng(seed, i))."""
    out: str | None = None
    """Dataset directory to write (default: datasets/<source>-seed<seed>)."""
    overwrite: bool = False
    """Replace an existing dataset at ``out`` (otherwise a non-empty ``out`` is an error)."""
    chunk_size: int = 512
    """Windows per chunk file at most; windows are grouped by robot count n."""
    max_chunk_mb: float = 256.0
    """A chunk is also closed once its arrays reach this many MiB (bounds memory use)."""
    progress: bool = True
    """Show a progress bar."""
    episodes: EpisodeConfig = field(default_factory=EpisodeConfig)
    """Episode randomisation, drawn as in online training (gaussian: n_robots, edge_probability)."""

    @property
    def out_dir(self) -> str:
        """The dataset directory."""
        return self.out or f"datasets/{self.source}-seed{self.seed}"


def check_record(cfg: RecordConfig) -> None:
    """Raise ValueError naming the first field of ``cfg`` that cannot work."""
    positive = {
        "n_episodes": cfg.n_episodes,
        "windows_per_episode": cfg.windows_per_episode,
        "window": cfg.window,
        "samples": cfg.samples,
        "chunk_size": cfg.chunk_size,
        "episodes.max_cycles": cfg.episodes.max_cycles,
    }
    for name, value in positive.items():
        if not is_integer(value) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    if not (is_real(cfg.max_chunk_mb) and 0 < cfg.max_chunk_mb < math.inf):
        raise ValueError(f"max_chunk_mb must be a finite float > 0, got {cfg.max_chunk_mb!r}")
    if not (is_real(cfg.sigma) and np.isfinite(cfg.sigma) and cfg.sigma >= 0):
        raise ValueError(f"sigma must be a finite float >= 0, got {cfg.sigma!r}")
    if not is_integer(cfg.seed) or cfg.seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {cfg.seed!r}")
    if cfg.source not in ("flocking", "formation", "gaussian"):
        raise ValueError(
            f"source must be 'flocking', 'formation' or 'gaussian', got {cfg.source!r}"
        )
    if cfg.target not in ("mean", "last"):
        raise ValueError(f"target must be 'mean' or 'last', got {cfg.target!r}")
    gaussian = cfg.source == "gaussian"
    check_episodes("formation" if gaussian else cfg.source, cfg.episodes, spawns=not gaussian)
    if cfg.source != "gaussian" and cfg.window > cfg.episodes.max_cycles:
        raise ValueError(
            f"window ({cfg.window}) must not exceed episodes.max_cycles ({cfg.episodes.max_cycles})"
        )
