"""Graph identification from robot trajectories: self-attention encoder + unrolled Algorithm 1.

Torch only. Public API: :class:`GraphIdentifier`, :class:`IdentifierConfig`,
:func:`solve_graph`, :class:`SolverState`, :func:`objective`, and the modules ``metrics``,
``losses``, ``baselines`` and ``checkpoint``.
"""

from __future__ import annotations

from identifier import baselines, checkpoint, losses, metrics
from identifier.config import IdentifierConfig
from identifier.model import GraphIdentifier, Identification
from identifier.solver import SolverState, objective, solve_graph

__all__ = [
    "GraphIdentifier",
    "Identification",
    "IdentifierConfig",
    "SolverState",
    "baselines",
    "checkpoint",
    "losses",
    "metrics",
    "objective",
    "solve_graph",
]
