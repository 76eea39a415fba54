"""PettingZoo registry entries: ``swarmgraph/flocking-v0`` and ``swarmgraph/formation-v0``.

Both ids are registered for ``pettingzoo.make("parallel", ...)`` (the native
:class:`envs.FlockingEnv` / :class:`envs.FormationEnv`) and ``pettingzoo.make("aec", ...)``
(the same env through ``parallel_to_aec``). PettingZoo 1.27 has no plugin discovery: the entries
exist once ``import envs`` has run (this module is imported by the package); before that,
``pettingzoo.make`` raises ``NamespaceNotFound: Namespace 'swarmgraph' not found in registry``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import pettingzoo
from pettingzoo.utils import parallel_to_aec

__all__ = [
    "ENV_IDS",
    "IGNORED_OPTIONS",
    "check_reset_options",
    "flocking_aec",
    "formation_aec",
    "register_all",
]

ENV_IDS = {
    "swarmgraph/flocking-v0": ("envs.flocking:FlockingEnv", "envs.registration:flocking_aec"),
    "swarmgraph/formation-v0": ("envs.formation:FormationEnv", "envs.registration:formation_aec"),
}
"""id -> (parallel entry point, AEC entry point)."""
MAX_CYCLES = 150
"""Default episode length of every registered id, in env steps."""


def flocking_aec(**kwargs: Any) -> pettingzoo.AECEnv:
    """``parallel_to_aec(FlockingEnv(**kwargs))``: the AEC form of the flocking env."""
    from envs.flocking import FlockingEnv

    return parallel_to_aec(FlockingEnv(**kwargs))


def formation_aec(**kwargs: Any) -> pettingzoo.AECEnv:
    """``parallel_to_aec(FormationEnv(**kwargs))``: the AEC form of the formation env."""
    from envs.formation import FormationEnv

    return parallel_to_aec(FormationEnv(**kwargs))


def register_all() -> None:
    """Register every id in both registries (quiet on re-import, e.g. importlib.reload)."""
    for env_id, (parallel, aec) in ENV_IDS.items():
        for kind, entry_point, registry in (
            ("parallel", parallel, pettingzoo.parallel_registry),
            ("aec", aec, pettingzoo.aec_registry),
        ):
            if env_id not in registry:
                pettingzoo.register(kind, env_id, entry_point=entry_point, max_cycles=MAX_CYCLES)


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
