"""Swarm environments: PettingZoo flocking/formation robots in pymunk, plus ground-truth graphs.

``import envs`` registers ``swarmgraph/flocking-v0`` and ``swarmgraph/formation-v0`` with
``pettingzoo.register``, for both kinds: ``pettingzoo.make("parallel",
"swarmgraph/flocking-v0", n_robots=8)`` builds a :class:`FlockingEnv`, ``pettingzoo.make("aec",
...)`` its AEC form (:mod:`envs.registration`). Without ``import envs`` first, PettingZoo raises
``NamespaceNotFound``. This package never imports torch or rerun.
"""

from __future__ import annotations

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
from envs.registration import register_all
from envs.team_sizes import TeamSizes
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
    "TeamSizes",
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

register_all()
