"""The checks every job's configuration shares: a bad value fails before any work, by name.

Numbers follow the project's one rule (`envs.numbers.is_real`, `envs.numbers.is_integer`):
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
from envs.config import JAMMING_COVERAGE, SPAWN_GAP, check_fits, spawn_coverage
from envs.numbers import is_integer, is_real

__all__ = [
    "check_run_name",
    "env_options_work",
    "need",
    "need_counts",
    "need_int",
    "need_range",
    "need_real",
    "team_fits",
]


def need(ok: bool, field: str, value: object, rule: str) -> None:
    """Raise ``ValueError("<field> must be <rule>, got <value>")`` unless ``ok``."""
    if not ok:
        raise ValueError(f"{field} must be {rule}, got {value!r}")


def need_int(field: str, value: object, low: int) -> None:
    """An int (Python or numpy, not a bool) >= ``low``."""
    need(is_integer(value) and value >= low, field, value, f"an int >= {low}")  # type: ignore[operator]


def need_real(field: str, value: object, rule: str, ok: Any) -> None:
    """A finite real number (not a bool) for which ``ok(value)`` holds."""
    good = is_real(value) and math.isfinite(value) and ok(value)  # type: ignore[arg-type]
    need(good, field, value, rule)


def need_range(field: str, value: Any, lo: float, hi: float) -> None:
    """A ``(low, high)`` pair of finite reals with ``lo <= low <= high <= hi``."""
    ok = (
        isinstance(value, tuple | list)
        and len(value) == 2
        and all(is_real(v) and math.isfinite(v) for v in value)
        and lo <= value[0] <= value[1] <= hi
    )
    need(ok, field, value, f"a (low, high) pair with {lo} <= low <= high <= {hi}")


def need_counts(field: str, value: Any) -> None:
    """A non-empty list of robot counts, each an int >= 2."""
    ok = isinstance(value, tuple | list) and len(value) > 0
    ok = ok and all(is_integer(v) and v >= 2 for v in value)
    need(ok, field, value, "a non-empty list of ints >= 2")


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


def check_run_name(name: object) -> None:
    """A run name is one plain directory name (None: the default name)."""
    if name is None:
        return
    ok = isinstance(name, str) and name not in ("", ".", "..") and Path(name).name == name
    need(ok, "name", name, "a plain directory name (no '/', not '.' or '..')")
