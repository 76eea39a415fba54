"""Reset options: which keys ``reset(options=...)`` of a swarm env accepts."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["IGNORED_OPTIONS", "check_reset_options"]


IGNORED_OPTIONS = frozenset({"options"})
"""Accepted and ignored: PettingZoo's API tests probe ``reset(options={"options": 1})``."""


def check_reset_options(options: Any, known: Sequence[str], owner: str) -> Mapping[str, Any]:
    """``options`` as a mapping; raises ValueError naming an unknown key or a bad type.

    Args:
        options: What ``reset(options=...)`` received (None or a mapping).
        known: The keys ``owner`` accepts.
        owner: The env class name, for the message.
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
    unknown = [k for k in options if k not in known and k not in IGNORED_OPTIONS]
    if unknown:
        raise ValueError(
            f"unknown reset option {unknown[0]!r} for {owner}; known options: {', '.join(known)}"
        )
    return options
