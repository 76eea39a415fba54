"""PettingZoo registry entries: ``swarmgraph/flocking-v0`` and ``swarmgraph/formation-v0``.

Both ids are registered for ``pettingzoo.make("parallel", ...)`` (the native
:class:`envs.FlockingEnv` / :class:`envs.FormationEnv`) and ``pettingzoo.make("aec", ...)``
(the same env through ``parallel_to_aec``). PettingZoo 1.27 has no plugin discovery: the entries
exist once ``import envs`` has run (this module is imported by the package); before that,
``pettingzoo.make`` raises ``NamespaceNotFound: Namespace 'swarmgraph' not found in registry``.
"""

from __future__ import annotations

from typing import Any

import pettingzoo
from pettingzoo.utils import parallel_to_aec

__all__ = [
    "ENV_IDS",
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
