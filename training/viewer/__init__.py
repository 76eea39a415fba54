"""The Rerun views of a run: the logger (entities, time lines), the blueprint, the sinks.

The only package of the project that imports Rerun; jobs import it lazily, when they open a
logger. :class:`RerunLogger` never stops the work it watches: a Rerun error disables it with one
warning.
"""

from __future__ import annotations

from training.viewer.blueprint import VIEW_NAMES, make_blueprint
from training.viewer.logger import NullLogger, RerunLogger
from training.viewer.sinks import VALID_SPECS, check_spec, rerun_executable

__all__ = [
    "VALID_SPECS",
    "VIEW_NAMES",
    "NullLogger",
    "RerunLogger",
    "check_spec",
    "make_blueprint",
    "rerun_executable",
]
