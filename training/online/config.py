"""`swarmgraph train`'s configuration: the run, its training episodes and its held-out set.

Every field is checked before any work by :func:`check_online` (a bad value fails by name).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from envs.numbers import is_integer, is_real
from identifier import IdentifierConfig
from training.core.checks import (
    check_run_name,
    env_options_work,
    need,
    need_counts,
    need_int,
    need_real,
    team_fits,
)
from training.core.config import Device, EnvName, Target
from training.windows import EpisodeConfig, check_episodes

__all__ = ["EvalConfig", "OnlineConfig", "check_online"]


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
    (``--identifier.calibration.kind monotone`` gives the earlier elementwise one)."""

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


def check_evaluation(env: str, ev: EvalConfig) -> None:
    """The fixed held-out set: every listed value must make a valid env config."""
    need_counts("evaluation.n_robots", ev.n_robots)
    need_int("evaluation.windows_per_episode", ev.windows_per_episode, 1)
    need_int("evaluation.seed_offset", ev.seed_offset, 0)
    need_real("evaluation.threshold", ev.threshold, "a finite float >= 0", lambda v: v >= 0)
    values = ev.desired_distance if env == "flocking" else ev.edge_probability
    name = "desired_distance" if env == "flocking" else "edge_probability"
    ok = isinstance(values, tuple | list) and len(values) > 0 and all(map(is_real, values))
    need(ok, f"evaluation.{name}", values, "a non-empty list of real numbers")
    for value in values:
        if env == "flocking":
            options = {"desired_distance": value, "spawn_size": ev.spawn_size}
        else:
            options = {"p": value}
        env_options_work(env, f"evaluation.{name}", values, **options)
    spawn = ev.spawn_size if env == "flocking" else None
    team_fits(env, "evaluation.n_robots", max(ev.n_robots), spawn)


def check_online(cfg: OnlineConfig) -> None:
    """Raise `ValueError` naming the first field of ``cfg`` that cannot work.

    Raises:
        ValueError: e.g. ``steps must be an int >= 1, got 0``.
        FileNotFoundError: if ``resume`` names a directory that does not exist.
    """
    from training.viewer.sinks import check_spec

    for name, low in (("steps", 1), ("window", 1), ("envs_per_update", 1), ("log_every", 1)):
        need_int(name, getattr(cfg, name), low)
    for name in ("eval_every", "checkpoint_every"):
        need(is_integer(getattr(cfg, name)) and getattr(cfg, name) >= 0, name,
              getattr(cfg, name), "an int >= 0 (0 disables)")  # fmt: skip
    need_int("seed", cfg.seed, 0)
    need_real("lr", cfg.lr, "a finite float > 0", lambda v: v > 0)
    need_real("lr_final_fraction", cfg.lr_final_fraction, "in (0, 1]", lambda v: 0 < v <= 1)
    need_real("grad_clip", cfg.grad_clip, ">= 0 (0 disables)", lambda v: v >= 0)
    need_real("ema_decay", cfg.ema_decay, "in [0, 1) (0 disables)", lambda v: 0 <= v < 1)
    need(cfg.target in ("mean", "last"), "target", cfg.target, "'mean' or 'last'")
    check_run_name(cfg.name)
    check_episodes(cfg.env, cfg.episodes)
    need(
        cfg.episodes.max_cycles >= cfg.window,
        "episodes.max_cycles",
        cfg.episodes.max_cycles,
        f"an int >= window ({cfg.window})",
    )
    check_evaluation(cfg.env, cfg.evaluation)
    need(
        cfg.identifier.state_dim == 2,
        "identifier.encoder.pre_layers",
        cfg.identifier.encoder.pre_layers,
        "a tuple starting at 2 (the windows hold x, y positions)",
    )
    check_spec(cfg.rerun)
    if cfg.resume is not None and not Path(cfg.resume).is_dir():
        raise FileNotFoundError(f"resume must be an existing run directory, got {cfg.resume!r}")
