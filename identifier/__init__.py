"""Graph identification from robot trajectories: self-attention encoder + unrolled Algorithm 1.

Torch only. Public API: :class:`GraphIdentifier`, :class:`IdentifierConfig`,
:func:`solve_graph`, :func:`solve_graph_knn` (with :class:`SparseGraph` and :func:`to_dense`),
:class:`SolverState`, :func:`objective`, and the modules ``metrics``, ``losses``, ``baselines``
and ``checkpoint``.
"""

from __future__ import annotations

from identifier import baselines, checkpoint, losses, metrics
from identifier.config import IdentifierConfig
from identifier.model import GraphIdentifier, Identification
from identifier.solver import SolverState, objective, solve_graph
from identifier.solver_knn import SparseGraph, solve_graph_knn, to_dense

__all__ = [
    "GraphIdentifier",
    "Identification",
    "IdentifierConfig",
    "SolverState",
    "SparseGraph",
    "baselines",
    "checkpoint",
    "losses",
    "metrics",
    "objective",
    "solve_graph",
    "solve_graph_knn",
    "to_dense",
]
