"""Frozen run configurations, parsed from the command line in one place (`training.cli`).

Every field has a docstring: tyro turns them into ``--help``. Derived values are
properties, never fields mutated after parsing.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Literal

from identifier import IdentifierConfig

EnvName = Literal["flocking", "formation"]
Device = Literal["auto", "cpu", "cuda"]
Target = Literal["mean", "last"]


@dataclass(frozen=True)
class EpisodeConfig:
    """How training episodes are randomised (all draws from the run's one seed)."""

    n_robots: tuple[int, ...] = (10, 20, 30)
    """Robot counts drawn per episode (a new env instance is built when the count changes)."""
    desired_distance: tuple[float, float] = (0.6, 1.0)
    """Flocking: desired inter-robot distance range, metres (uniform draw per episode)."""
    spawn_size: tuple[float, float] = (2.0, 5.0)
    """Flocking: side of the square spawn box range, metres (uniform draw per episode)."""
    edge_probability: tuple[float, float] = (0.1, 0.4)
    """Formation: Erdős–Rényi edge probability range (uniform draw per episode)."""
    max_cycles: int = 150
    """Env steps per episode (150 × 0.04 s = the paper's 6 s flocking episodes)."""


@dataclass(frozen=True)
class EvalConfig:
    """The fixed, seeded held-out set: other robot counts and densities than training."""

    n_robots: tuple[int, ...] = (15, 40)
    """Held-out robot counts."""
    desired_distance: tuple[float, ...] = (0.7, 0.9)
    """Flocking: held-out desired distances, metres (one episode per value and robot count)."""
    spawn_size: float = 4.0
    """Flocking: held-out spawn box side, metres."""
    edge_probability: tuple[float, ...] = (0.15, 0.3)
    """Formation: held-out edge probabilities."""
    windows_per_episode: int = 6
    """Windows taken per held-out episode, evenly spaced in time."""
    seed_offset: int = 1_000_003
    """Added to the run seed for the held-out set, so it never overlaps training episodes."""
    threshold: float = 0.1
    """Edge threshold for F1: pairs with weight above it count as edges (truth and prediction)."""


@dataclass(frozen=True)
class OnlineConfig:
    """`swarmgraph train`: online identification against a live env, streamed to Rerun."""

    env: EnvName = "flocking"
    """Which environment to identify."""
    steps: int = 1500
    """Optimiser updates (one per env step once the window is full)."""
    seed: int = 0
    """The one seed every generator of the run is derived from."""
    window: int = 10
    """Window length d, env steps (paper: 10)."""
    envs_per_update: int = 4
    """Envs run side by side (one robot count, independent seeds and options); each update
    is one batch of their current windows."""
    target: Target = "mean"
    """Target graph over the window (paper: the mean)."""
    lr: float = 3e-3
    """Adam learning rate (paper: 1e-3; 3e-3 reaches the F1 target within the default budget)."""
    lr_final_fraction: float = 0.1
    """Cosine-decay the learning rate to this fraction of ``lr`` by the last update (1: none)."""
    grad_clip: float = 10.0
    """Global gradient-norm clip (0 disables)."""
    ema_decay: float = 0.99
    """Exponential moving average of the parameters (0 disables): evaluated, shipped in the
    checkpoint and streamed, since single-window online updates oscillate between episodes."""
    eval_every: int = 200
    """Held-out evaluation period, in updates (0 disables periodic evaluation)."""
    checkpoint_every: int = 200
    """Checkpoint period, in updates (a final checkpoint is always written)."""
    log_every: int = 2
    """Rerun logging period for robots and graphs, in updates."""
    rerun: str = "save"
    """Rerun sink: save | save:PATH | serve | connect:URL | none (save: runs/NAME/recording.rrd)."""
    run_root: str = "runs"
    """Folder holding run directories."""
    name: str | None = None
    """Run name (default: <env>-seed<seed>)."""
    resume: str | None = None
    """A run directory to continue from its last checkpoint (same step counter and RNG)."""
    device: Device = "auto"
    """auto | cpu | cuda, resolved once at start-up."""
    progress: bool = True
    """Show a progress bar."""
    episodes: EpisodeConfig = field(default_factory=EpisodeConfig)
    """Training episode randomisation."""
    evaluation: EvalConfig = field(default_factory=EvalConfig)
    """Held-out evaluation set."""
    identifier: IdentifierConfig = field(default_factory=IdentifierConfig.flocking)
    """The identifier (encoder + solver); online default: the pairwise calibration φ(w, Y)
    (``--identifier.calibration monotone`` gives the earlier elementwise one)."""

    def lr_at(self, step: int) -> float:
        """Learning rate of update ``step`` (0-based): a pure function, so resume needs no state."""
        progress = min(step / max(self.steps - 1, 1), 1.0)
        scale = self.lr_final_fraction + (1 - self.lr_final_fraction) * 0.5 * (
            1 + math.cos(math.pi * progress)
        )
        return self.lr * scale

    @property
    def run_name(self) -> str:
        """The run directory's name."""
        return self.name or f"{self.env}-seed{self.seed}"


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


def to_dict(cfg: object) -> dict:
    """A JSON-friendly dict of a (nested) config dataclass."""
    assert dataclasses.is_dataclass(cfg) and not isinstance(cfg, type)
    return dataclasses.asdict(cfg)


def from_dict(cls: type, data: dict):  # returns an instance of cls
    """Rebuild a (nested) config dataclass from `to_dict` output; lists become tuples.

    Raises:
        ValueError: if the dict holds a field the dataclass does not have.
    """
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names
    if unknown:
        raise ValueError(f"unknown {cls.__name__} fields in saved config: {sorted(unknown)}")
    kwargs = {}
    for name, value in data.items():
        kind = hints.get(name)
        if isinstance(value, dict) and dataclasses.is_dataclass(kind):
            value = from_dict(kind, value)  # type: ignore[arg-type]
        elif isinstance(value, list):
            value = tuple(value)
        kwargs[name] = value
    return cls(**kwargs)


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
    checkpoint: str = "checkpoints/formation.pt"
    """The learned identifier's checkpoint (identifier = learned only)."""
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
