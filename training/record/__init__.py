"""`swarmgraph record`: write a dataset of windows and ground-truth graphs (docs/datasets.md).

:mod:`~training.record.config` (its configuration and checks) and :mod:`~training.record.run`
(where the job starts: :func:`record`).
"""

from __future__ import annotations

from training.record.config import RecordConfig, check_record
from training.record.run import generate, record, summary, total_windows

__all__ = ["RecordConfig", "check_record", "generate", "record", "summary", "total_windows"]
