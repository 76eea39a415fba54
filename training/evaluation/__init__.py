"""`swarmgraph evaluate`: the paper's protocols and every baseline; tables and figures.

:mod:`~training.evaluation.config` (its configuration), :mod:`~training.evaluation.run` (where
the job starts: :func:`run`), :mod:`~training.evaluation.protocols` (each protocol's test
windows, made by :mod:`training.windows`), :mod:`~training.evaluation.methods` (the learned
identifiers and the baselines), :mod:`~training.evaluation.tuning` (baseline parameters chosen
on a validation split), :mod:`~training.evaluation.results` (rows scored by
:func:`identifier.metrics.summary`, CSV), :mod:`~training.evaluation.report` (markdown) and
:mod:`~training.evaluation.figures` (matplotlib). Imports run one way: results ← report ←
figures, results ← run.
"""

from __future__ import annotations

from training.evaluation.config import EvaluateConfig, Protocol
from training.evaluation.results import METRICS, ProtocolResult, score
from training.evaluation.run import load_models, run, run_protocol, summary

__all__ = [
    "METRICS",
    "EvaluateConfig",
    "Protocol",
    "ProtocolResult",
    "load_models",
    "run",
    "run_protocol",
    "score",
    "summary",
]
