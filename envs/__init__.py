"""Swarm environments: PettingZoo flocking/formation robots in pymunk, plus ground-truth graphs.

``import envs`` registers ``swarmgraph/flocking-v0`` and ``swarmgraph/formation-v0`` with
``pettingzoo.register``, so ``pettingzoo.make("parallel", "swarmgraph/flocking-v0", n_robots=8)``
builds a :class:`FlockingEnv`. This package never imports torch or rerun.
"""

from __future__ import annotations

import pettingzoo

from envs.base import Geometry, SwarmEnv
from envs.config import FlockingConfig, FormationConfig, SwarmConfig
from envs.controllers import (
    flocking_control,
    flocking_control_edges,
    formation_control,
    formation_control_edges,
)
from envs.flocking import FlockingEnv
from envs.formation import FormationEnv
from envs.graphs import (
    bump,
    bump_adjacency,
    distances,
    edge_vector,
    erdos_renyi,
    is_connected,
    laplacian,
    pairwise,
    proximity_adjacency,
    sample_formation_signals,
    sigma_norm,
    to_adjacency,
)
from envs.policies import FlockingPolicy, FormationPolicy
from envs.trajectory_window import TrajectoryWindow
from envs.vector import SwarmVectorEnv

__all__ = [
    "FlockingConfig",
    "FlockingEnv",
    "FlockingPolicy",
    "FormationConfig",
    "FormationEnv",
    "FormationPolicy",
    "Geometry",
    "SwarmConfig",
    "SwarmEnv",
    "SwarmVectorEnv",
    "TrajectoryWindow",
    "bump",
    "bump_adjacency",
    "distances",
    "edge_vector",
    "erdos_renyi",
    "flocking_control",
    "flocking_control_edges",
    "formation_control",
    "formation_control_edges",
    "is_connected",
    "laplacian",
    "pairwise",
    "proximity_adjacency",
    "sample_formation_signals",
    "sigma_norm",
    "to_adjacency",
]

_REGISTRY = {
    "swarmgraph/flocking-v0": ("envs.flocking:FlockingEnv", 150),
    "swarmgraph/formation-v0": ("envs.formation:FormationEnv", 150),
}
for _env_id, (_entry_point, _max_cycles) in _REGISTRY.items():
    if _env_id not in pettingzoo.parallel_registry:  # re-import (e.g. importlib.reload) is quiet
        pettingzoo.register("parallel", _env_id, entry_point=_entry_point, max_cycles=_max_cycles)
