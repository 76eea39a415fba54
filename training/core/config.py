"""What every job's configuration shares: the env and device choices, and dict round trips.

Each job's frozen config sits beside its runner (``training/<job>/config.py``); configs are
parsed from the command line in one place (`training.cli`). Every field has a docstring: tyro
turns them into ``--help``. Derived values are properties, never fields mutated after parsing.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Literal

__all__ = ["Device", "EnvName", "Target", "from_dict", "to_dict"]

EnvName = Literal["flocking", "formation"]
Device = Literal["auto", "cpu", "cuda"]
Target = Literal["mean", "last"]


def to_dict(cfg: object) -> dict:
    """A JSON-friendly dict of a (nested) config dataclass."""
    assert dataclasses.is_dataclass(cfg) and not isinstance(cfg, type)
    return dataclasses.asdict(cfg)


def from_dict(cls: type, data: dict):  # returns an instance of cls
    """Rebuild a (nested) config dataclass from `to_dict` output; lists become tuples.

    Raises:
        ValueError: if the dict holds a field the dataclass does not have.
    """
    own = getattr(cls, "from_dict", None)
    if callable(own):  # a config that reads its own layouts (IdentifierConfig: flat or by part)
        return own(data)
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
