"""Up-front checks of run configurations: a bad value fails before any work, by name."""

from __future__ import annotations

import math
from pathlib import Path

from .config import OnlineConfig


def _need(ok: bool, field: str, value: object, rule: str) -> None:
    if not ok:
        raise ValueError(f"{field} must be {rule}, got {value!r}")


def _range(field: str, value: tuple[float, float], lo: float, hi: float) -> None:
    ok = (
        len(value) == 2
        and all(math.isfinite(v) for v in value)
        and lo <= value[0] <= value[1] <= hi
    )
    _need(ok, field, value, f"a (low, high) pair with {lo} <= low <= high <= {hi}")


def check_online(cfg: OnlineConfig) -> None:
    """Raise `ValueError` naming the first field of ``cfg`` that cannot work.

    Raises:
        ValueError: e.g. ``steps must be an int >= 1, got 0``.
        FileNotFoundError: if ``resume`` names a directory that does not exist.
    """
    _need(cfg.steps >= 1, "steps", cfg.steps, "an int >= 1")
    _need(cfg.window >= 1, "window", cfg.window, "an int >= 1")
    _need(cfg.envs_per_update >= 1, "envs_per_update", cfg.envs_per_update, "an int >= 1")
    _need(math.isfinite(cfg.lr) and cfg.lr > 0, "lr", cfg.lr, "a finite float > 0")
    _need(0 < cfg.lr_final_fraction <= 1, "lr_final_fraction", cfg.lr_final_fraction, "in (0, 1]")
    _need(cfg.grad_clip >= 0, "grad_clip", cfg.grad_clip, ">= 0 (0 disables)")
    _need(0 <= cfg.ema_decay < 1, "ema_decay", cfg.ema_decay, "in [0, 1) (0 disables)")
    for name in ("eval_every", "checkpoint_every"):
        _need(getattr(cfg, name) >= 0, name, getattr(cfg, name), "an int >= 0 (0 disables)")
    _need(cfg.log_every >= 1, "log_every", cfg.log_every, "an int >= 1")
    ep = cfg.episodes
    _need(
        len(ep.n_robots) > 0 and min(ep.n_robots) >= 2,
        "episodes.n_robots",
        ep.n_robots,
        "a non-empty list of ints >= 2",
    )
    _range("episodes.desired_distance", ep.desired_distance, 1e-6, math.inf)
    _range("episodes.spawn_size", ep.spawn_size, 1e-6, math.inf)
    _range("episodes.edge_probability", ep.edge_probability, 0.0, 1.0)
    _need(
        ep.max_cycles >= cfg.window,
        "episodes.max_cycles",
        ep.max_cycles,
        f"an int >= window ({cfg.window})",
    )
    ev = cfg.evaluation
    _need(
        len(ev.n_robots) > 0 and min(ev.n_robots) >= 2,
        "evaluation.n_robots",
        ev.n_robots,
        "a non-empty list of ints >= 2",
    )
    _need(
        ev.windows_per_episode >= 1,
        "evaluation.windows_per_episode",
        ev.windows_per_episode,
        "an int >= 1",
    )
    _need(ev.threshold >= 0, "evaluation.threshold", ev.threshold, ">= 0")
    if cfg.resume is not None and not Path(cfg.resume).is_dir():
        raise FileNotFoundError(f"resume must be an existing run directory, got {cfg.resume!r}")
