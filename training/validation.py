"""Up-front checks of run configurations: a bad value fails before any work, by name.

Numbers follow the project's one rule (`envs.config.is_real`, `envs.config.is_integer`):
Python or numpy ints and floats; bools, complex numbers and strings are refused. Episode
ranges are checked against the env they will configure (every value of a range is drawn
some day): each end must make a valid env config, and the largest team must be able to
spawn in the smallest square, so a run never fails after its 28th update.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import envs
from envs.config import (
    JAMMING_COVERAGE,
    SPAWN_GAP,
    check_fits,
    is_integer,
    is_real,
    spawn_coverage,
)

from .config import EpisodeConfig, EvalConfig, OfflineConfig, OnlineConfig
from .dataset import Dataset


def _need(ok: bool, field: str, value: object, rule: str) -> None:
    if not ok:
        raise ValueError(f"{field} must be {rule}, got {value!r}")


def _int(field: str, value: object, low: int) -> None:
    _need(is_integer(value) and value >= low, field, value, f"an int >= {low}")  # type: ignore[operator]


def _real(field: str, value: object, rule: str, ok: Any) -> None:
    good = is_real(value) and math.isfinite(value) and ok(value)  # type: ignore[arg-type]
    _need(good, field, value, rule)


def _range(field: str, value: Any, lo: float, hi: float) -> None:
    ok = (
        isinstance(value, tuple | list)
        and len(value) == 2
        and all(is_real(v) and math.isfinite(v) for v in value)
        and lo <= value[0] <= value[1] <= hi
    )
    _need(ok, field, value, f"a (low, high) pair with {lo} <= low <= high <= {hi}")


def _counts(field: str, value: Any) -> None:
    ok = isinstance(value, tuple | list) and len(value) > 0
    ok = ok and all(is_integer(v) and v >= 2 for v in value)
    _need(ok, field, value, "a non-empty list of ints >= 2")


def env_options_work(env: str, field: str, value: object, **options: Any) -> None:
    """Raise ValueError naming ``field`` unless ``options`` make a valid ``env`` config."""
    cls = envs.FlockingConfig if env == "flocking" else envs.FormationConfig
    try:
        cls(**options)
    except ValueError as exc:
        raise ValueError(f"{field} cannot work, got {value!r}: {exc}") from None


def team_fits(env: str, field: str, n_robots: int, spawn_size: float | None) -> None:
    """Raise ValueError naming ``field`` if ``n_robots`` cannot spawn (arena, spawn square)."""
    cfg = envs.FlockingConfig() if env == "flocking" else envs.FormationConfig()
    try:
        check_fits(n_robots, cfg)
    except ValueError as exc:
        raise ValueError(f"{field} cannot work: {exc}") from None
    side = cfg.spawn_size if spawn_size is None else spawn_size
    gap = SPAWN_GAP * cfg.robot_radius
    if spawn_coverage(n_robots, side, gap) > JAMMING_COVERAGE:
        raise ValueError(
            f"{field} cannot work: {n_robots} robots do not spawn {gap:.3g} m apart in a "
            f"{side:.3g} m square (more than {JAMMING_COVERAGE} of it covered)"
        )


def check_episodes(env: str, ep: EpisodeConfig, *, spawns: bool = True) -> None:
    """The training-episode draw of ``env``: robot counts and both ends of every range.

    Args:
        env: ``flocking`` or ``formation``.
        ep: the episode randomisation.
        spawns: whether the episodes run an env (False for the Gaussian sampler, which
            places no robot).
    """
    prefix = "episodes"
    _need(env in ("flocking", "formation"), "env", env, "'flocking' or 'formation'")
    _counts(f"{prefix}.n_robots", ep.n_robots)
    _range(f"{prefix}.desired_distance", ep.desired_distance, 1e-6, math.inf)
    _range(f"{prefix}.spawn_size", ep.spawn_size, 1e-6, math.inf)
    _range(f"{prefix}.edge_probability", ep.edge_probability, 0.0, 1.0)
    _int(f"{prefix}.max_cycles", ep.max_cycles, 1)
    if not spawns:
        return
    if env == "flocking":
        for name in ("desired_distance", "spawn_size"):
            for end in getattr(ep, name):
                env_options_work(env, f"{prefix}.{name}", getattr(ep, name), **{name: end})
        team_fits(env, f"{prefix}.n_robots", max(ep.n_robots), min(ep.spawn_size))
    else:
        team_fits(env, f"{prefix}.n_robots", max(ep.n_robots), None)


def check_evaluation(env: str, ev: EvalConfig) -> None:
    """The fixed held-out set: every listed value must make a valid env config."""
    _counts("evaluation.n_robots", ev.n_robots)
    _int("evaluation.windows_per_episode", ev.windows_per_episode, 1)
    _int("evaluation.seed_offset", ev.seed_offset, 0)
    _real("evaluation.threshold", ev.threshold, "a finite float >= 0", lambda v: v >= 0)
    values = ev.desired_distance if env == "flocking" else ev.edge_probability
    name = "desired_distance" if env == "flocking" else "edge_probability"
    ok = isinstance(values, tuple | list) and len(values) > 0 and all(map(is_real, values))
    _need(ok, f"evaluation.{name}", values, "a non-empty list of real numbers")
    for value in values:
        if env == "flocking":
            options = {"desired_distance": value, "spawn_size": ev.spawn_size}
        else:
            options = {"p": value}
        env_options_work(env, f"evaluation.{name}", values, **options)
    spawn = ev.spawn_size if env == "flocking" else None
    team_fits(env, "evaluation.n_robots", max(ev.n_robots), spawn)


def check_run_name(name: object) -> None:
    """A run name is one plain directory name (None: the default name)."""
    if name is None:
        return
    ok = isinstance(name, str) and name not in ("", ".", "..") and Path(name).name == name
    _need(ok, "name", name, "a plain directory name (no '/', not '.' or '..')")


def check_online(cfg: OnlineConfig) -> None:
    """Raise `ValueError` naming the first field of ``cfg`` that cannot work.

    Raises:
        ValueError: e.g. ``steps must be an int >= 1, got 0``.
        FileNotFoundError: if ``resume`` names a directory that does not exist.
    """
    from .rerun_logger import check_spec

    for name, low in (("steps", 1), ("window", 1), ("envs_per_update", 1), ("log_every", 1)):
        _int(name, getattr(cfg, name), low)
    for name in ("eval_every", "checkpoint_every"):
        _need(is_integer(getattr(cfg, name)) and getattr(cfg, name) >= 0, name,
              getattr(cfg, name), "an int >= 0 (0 disables)")  # fmt: skip
    _int("seed", cfg.seed, 0)
    _real("lr", cfg.lr, "a finite float > 0", lambda v: v > 0)
    _real("lr_final_fraction", cfg.lr_final_fraction, "in (0, 1]", lambda v: 0 < v <= 1)
    _real("grad_clip", cfg.grad_clip, ">= 0 (0 disables)", lambda v: v >= 0)
    _real("ema_decay", cfg.ema_decay, "in [0, 1) (0 disables)", lambda v: 0 <= v < 1)
    _need(cfg.target in ("mean", "last"), "target", cfg.target, "'mean' or 'last'")
    check_run_name(cfg.name)
    check_episodes(cfg.env, cfg.episodes)
    _need(
        cfg.episodes.max_cycles >= cfg.window,
        "episodes.max_cycles",
        cfg.episodes.max_cycles,
        f"an int >= window ({cfg.window})",
    )
    check_evaluation(cfg.env, cfg.evaluation)
    _need(
        cfg.identifier.state_dim == 2,
        "identifier.pre_layers",
        cfg.identifier.pre_layers,
        "a tuple starting at 2 (the windows hold x, y positions)",
    )
    check_spec(cfg.rerun)
    if cfg.resume is not None and not Path(cfg.resume).is_dir():
        raise FileNotFoundError(f"resume must be an existing run directory, got {cfg.resume!r}")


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
                f"identifier.pre_layers must start at the datasets' state dim, got "
                f"{cfg.identifier.pre_layers!r}, but {path!r} holds s = {s}"
            )
