"""``--resume``: a resumed run is the run. Its configuration comes from its ``config.json``.

A flag given with ``--resume`` may only repeat the saved value (or be left at its default);
a flag that differs from both is refused by name, since it would silently change the run
(``--steps`` changes the learning-rate schedule, ``--seed`` the episodes...). Only the
fields that say how a run is watched, not what it computes, may change.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, TypeVar

from training.core.config import from_dict, to_dict

RUNTIME_ONLY = frozenset({"resume", "progress", "rerun", "device"})
"""Top-level fields a resumed run may change: the progress bar, the Rerun sink, the device."""

_C = TypeVar("_C")


def _flag(path: str) -> str:
    return "--" + path.replace("_", "-")


def _merge(given: Any, default: Any, saved: Any, path: str, conflicts: list[str]) -> Any:
    """The saved value, unless ``given`` differs from both (recorded in ``conflicts``)."""
    if isinstance(saved, dict) and isinstance(given, dict) and isinstance(default, dict):
        return {
            key: _merge(given.get(key), default.get(key), value, f"{path}{key}.", conflicts)
            for key, value in saved.items()
        }
    if given != default and given != saved:
        conflicts.append(f"{_flag(path[:-1])} {given!r} (the run has {saved!r})")
    return saved


def saved_config(run_dir: Path, cls: type[_C]) -> dict:
    """The normalised ``config.json`` of ``run_dir`` (lists as tuples, missing fields filled).

    Raises:
        FileNotFoundError: if ``run_dir`` holds no ``config.json``.
        ValueError: if it is not a ``cls`` configuration.
    """
    path = run_dir / "config.json"
    if not path.is_file():
        raise FileNotFoundError(f"resume {str(run_dir)!r}: no config.json, not a run directory")
    try:
        raw = json.loads(path.read_text())
        if not isinstance(raw, dict):
            raise TypeError(f"a JSON {type(raw).__name__}, not an object")
        return to_dict(from_dict(cls, raw))
    except (ValueError, TypeError) as exc:
        raise ValueError(f"resume {str(run_dir)!r}: config.json is not readable: {exc}") from exc


def resumed_config(given: _C, run_dir: Path) -> _C:
    """The configuration of the run in ``run_dir``, with ``given``'s run-time-only fields.

    Raises:
        ValueError: naming every flag of ``given`` that differs from both its default and
            the run's saved value.
    """
    cls = type(given)
    saved = saved_config(run_dir, cls)
    wanted, default = to_dict(given), to_dict(cls())
    conflicts: list[str] = []
    merged = {
        key: wanted[key]
        if key in RUNTIME_ONLY
        else _merge(wanted[key], default[key], value, f"{key}.", conflicts)
        for key, value in saved.items()
    }
    if conflicts:
        raise ValueError(
            f"--resume {run_dir}: a resumed run keeps its configuration, and these flags "
            f"differ from it: {'; '.join(conflicts)}; drop them, or start a new run with --name"
        )
    return from_dict(cls, merged)


def config_mismatch(written: dict, expected: dict, prefix: str = "") -> list[str]:
    """Fields where a checkpoint's saved config ``written`` differs from ``expected``."""
    out = []
    for key in sorted(set(written) | set(expected)):
        if not prefix and key in RUNTIME_ONLY:
            continue
        a, b = written.get(key), expected.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += config_mismatch(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}: {a!r} in the checkpoint, {b!r} in config.json")
    return out
