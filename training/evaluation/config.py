"""`swarmgraph evaluate`'s configuration: which protocols, at which size, against what."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["EvaluateConfig", "Protocol"]

Protocol = Literal["formation", "flocking", "physical", "flocking-outages", "size"]


@dataclass(frozen=True)
class EvaluateConfig:
    """`swarmgraph evaluate`: the paper's protocols for a checkpoint and every baseline
    (docs/results.md); writes results/<protocol>.csv and .md, and figures."""

    checkpoint: str | None = None
    """Identifier ("ours") to evaluate on every selected protocol; None: the shipped one,
    checkpoints/motion.pt (the motion-aware model, one model for every protocol), except the
    size protocol, whose "ours" is checkpoints/formation_small.pt (trained on n ≤ 20: the
    protocol tests generalisation beyond the training sizes)."""
    compare: tuple[str, ...] = (
        "checkpoints/motion.pt",
        "checkpoints/formation.pt",
        "checkpoints/formation_paper.pt",
        "checkpoints/formation_small.pt",
        "checkpoints/formation_first_order.pt",
    )
    """Further checkpoints reported side by side on formation, physical and size (missing
    files and the one already evaluated as "ours" are skipped): the earlier formation model,
    the paper-configuration model, the n ≤ 20 model and the first-order ablation
    (docs/results.md)."""
    flocking_compare: tuple[str, ...] = (
        "checkpoints/flocking.pt",
        "checkpoints/flocking_offline.pt",
    )
    """Further checkpoints reported side by side on flocking and flocking-outages."""
    protocols: tuple[Protocol, ...] = (
        "formation",
        "flocking",
        "physical",
        "flocking-outages",
        "size",
    )
    """Protocols to run."""
    graphs: int = 20
    """Formation: random graphs per (n, p) cell (paper: 20)."""
    n_values: tuple[int, ...] = (10, 20, 30, 40, 50, 60)
    """Formation: robot counts."""
    p_values: tuple[float, ...] = (0.1, 0.2, 0.4)
    """Formation, physical and size: Erdős–Rényi edge probabilities."""
    samples: int = 10_000
    """Formation and size: samples d per graph (paper: 10000)."""
    sigma: float = 0.1
    """Formation: isotropic variance σ added to L⁺ (paper: 0.1)."""
    iterations: int = 2000
    """Solver iteration cap K for every method (paper: 2000); the identifier also stops at its
    tolerance."""
    size_n_values: tuple[int, ...] = (10, 20, 50, 100)
    """Size generalisation: robot counts (the model is trained on n ≤ 20)."""
    size_p_values: tuple[float, ...] = (0.2, 0.4)
    """Size generalisation: edge probabilities."""
    flocking_robots: int = 50
    """Flocking: robots per episode (paper: 50)."""
    flocking_episodes: int = 2
    """Flocking: episodes (seeds) per test configuration."""
    flocking_steps: int = 150
    """Flocking: env steps per episode (150 × 0.04 s = 6 s)."""
    window: int = 10
    """Flocking: window length d, steps (paper: 10); target = the mean graph over it."""
    physical_robots: int = 50
    """Physical formation: robots."""
    physical_episodes: int = 2
    """Physical formation: episodes per p."""
    physical_burn_in: int = 100
    """Physical formation: steps discarded before the window."""
    physical_windows: tuple[int, ...] = (250, 500, 1000, 2000, 5000)
    """Physical formation: window lengths, env steps (a curve; every window starts right after
    the burn-in)."""
    physical_strides: tuple[int, ...] = (1, 2, 5)
    """Physical formation: frame spacings (keep every k-th env step of the window)."""
    physical_formation_radius: float = 4.0
    """Physical formation: radius of the ring of formation slots, m (0 stacks every slot at the
    origin, where collisions dominate the motion)."""
    outage_robots: int = 50
    """Flocking-outages: robots per episode."""
    outage_fraction: float = 0.2
    """Flocking-outages: fraction of all robot pairs whose link is down for the whole episode
    (persistent outages; truth = the degraded graph)."""
    outage_episodes: int = 2
    """Flocking-outages: episodes (seeds) per flocking test configuration."""
    outage_windows: tuple[int, ...] = (10, 25, 50, 100)
    """Flocking-outages: window lengths, env steps (a curve)."""
    outage_starts: tuple[int, ...] = (0, 50)
    """Flocking-outages: env steps at which the windows start (0: from the spawn)."""
    tune_baselines: bool = True
    """Tune every baseline's free parameter (Kalofolias degree, paper-baseline α/β, threshold
    radius, ridges) on a validation split of the same protocol (other seeds) before testing;
    False: the defaults (faster)."""
    threshold: float = 0.1
    """Edge threshold on truth and prediction for F1 and the edge density (flocking, as the
    held-out evaluation); formation graphs are binary (threshold 0.5 for F1 there)."""
    seed: int = 0
    """The one seed every test graph and episode is drawn from."""
    out_dir: str = "results"
    """Folder for <protocol>.csv and <protocol>.md."""
    figures_dir: str | None = "docs"
    """Folder for the figures (None: no figures)."""
