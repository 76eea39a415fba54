"""`swarmgraph monitor`'s configuration and its checks (before any work, by name)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

__all__ = ["MonitorConfig", "check_monitor"]


@dataclass(frozen=True)
class MonitorConfig:
    """`swarmgraph monitor`: watch a FormationEnv with scheduled link outages, identify its graph
    window by window and alarm on links whose weight collapses (docs/reliability.md)."""

    n_robots: int = 50
    """Robots of the formation."""
    p: float = 0.2
    """Erdős–Rényi edge probability of the nominal (fault-free) graph."""
    formation_radius: float = 4.0
    """Radius of the ring of formation slots, m (0 stacks the slots, where collisions dominate)."""
    stiffness: float = 1.0
    """k_p of the formation controller, 1/s² (FormationConfig.stiffness)."""
    damping_gain: float = 2.0
    """k_d of the formation controller, 1/s (FormationConfig.damping_gain)."""
    outage_fraction: float = 0.1
    """Fraction of the nominal links given one scheduled outage (0: a fault-free run)."""
    outage_windows: int = 5
    """Duration of every outage, in windows."""
    window: int = 1000
    """Window length d, env steps (non-overlapping windows; 1000 × 0.04 s = 40 s, the shortest
    benchmarked length meeting the detection targets, benchmarks/results/link_faults.md)."""
    windows: int = 12
    """Monitored windows after the burn-in (the first ``baseline_windows`` calibrate)."""
    burn_in: int = 200
    """Env steps before the first window (the robots settle onto their slots)."""
    identifier: Literal["least-squares", "learned"] = "least-squares"
    """least-squares: couplings of the nominal links by least squares on the consensus law;
    learned: a GraphIdentifier checkpoint (``checkpoint``)."""
    checkpoint: str = "checkpoints/motion.pt"
    """The learned identifier's checkpoint (identifier = learned only): the motion-aware
    model, fed formation errors as the physical evaluation protocol feeds them."""
    learned_output: Literal["probability", "weights"] = "probability"
    """What the learned identifier reports per link (identifier = learned only): probability,
    σ of the model's pair logit (each pair's own evidence); weights, Algorithm 1's output (one
    link's collapse also moves its neighbours' weights: more false alarms)."""
    ridge: float = 1e-6
    """Least squares: Tikhonov weight relative to the normal matrix's mean diagonal."""
    collapse_ratio: float = 0.3
    """A link is low in a window when its weight < collapse_ratio × its baseline; in (0, 1)."""
    confirm_windows: int = 1
    """Consecutive low (high) windows that raise (clear) an alarm."""
    baseline_windows: int = 3
    """First windows taken as the healthy baseline (outages start after them)."""
    baseline: Literal["link", "population"] = "population"
    """link: each link's median over the baseline windows; population: one median of all links."""
    smooth_windows: int = 1
    """The weight compared with the baseline: the mean of the link's last this-many windows."""
    within: int = 3
    """Recall counts outages alarmed within this many windows of their start."""
    seed: int = 0
    """The one seed of the episode (graph, spawn, noise) and of the outage draw."""
    rerun: str = "save"
    """Rerun sink: save | save:PATH | serve | connect:URL | none (save: runs/NAME/recording.rrd)."""
    run_root: str = "runs"
    """Folder holding run directories."""
    name: str | None = None
    """Run name (default: monitor-seed<seed>)."""

    @property
    def run_name(self) -> str:
        """The run directory's name."""
        return self.name or f"monitor-seed{self.seed}"


def check_monitor(cfg: MonitorConfig) -> None:
    """Raise ValueError naming the first inconsistent field of ``cfg``.

    The random schedule needs room after the baseline windows for its outages (they start
    within two windows and last ``outage_windows``); without random outages (``outage_fraction``
    0: a fault-free run, or outages the caller schedules) one window after the baseline will do.
    """
    if not 0.0 <= cfg.outage_fraction <= 1.0:
        raise ValueError(f"outage_fraction must be in [0, 1], got {cfg.outage_fraction!r}")
    if cfg.outage_fraction > 0:
        need = cfg.baseline_windows + 2 + cfg.outage_windows
        rule = f"baseline_windows + 2 + outage_windows = {need}"
    else:
        need, rule = cfg.baseline_windows + 1, f"baseline_windows + 1 = {cfg.baseline_windows + 1}"
    if cfg.windows < need:
        raise ValueError(f"windows must be >= {rule}, got {cfg.windows}")
    for name in ("window", "outage_windows", "n_robots"):
        if getattr(cfg, name) < (4 if name == "window" else 1):
            raise ValueError(f"{name} is too small, got {getattr(cfg, name)!r}")
