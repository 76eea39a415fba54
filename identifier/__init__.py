"""Graph identification from robot trajectories: self-attention encoder + unrolled Algorithm 1.

Torch only. Public API (11 names): :class:`GraphIdentifier` (with its output
:class:`Identification`), :class:`IdentifierConfig` (by part, with the named presets),
:func:`solve_graph` (Algorithm 1; the back-end is ``method=``: ``"auto"``, ``"cpp"``,
``"eager"`` or ``"compile"``), its kNN-restricted twin :func:`solve_graph_knn` (returning a
:class:`SparseGraph`; ``identifier.solver_knn.to_dense`` makes it a matrix),
:class:`SolverState`, and the modules ``metrics``, ``losses``, ``baselines`` and ``checkpoint``.
Everything else (the solver back-ends, the encoders, the config parts) lives in its submodule.
"""

from __future__ import annotations

from identifier import baselines, checkpoint, losses, metrics
from identifier.config import IdentifierConfig
from identifier.model import GraphIdentifier, Identification
from identifier.solver import SolverState, solve_graph
from identifier.solver_knn import SparseGraph, solve_graph_knn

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
    "solve_graph",
    "solve_graph_knn",
]
