"""`swarmgraph train`: online identification against a live env, streamed to Rerun.

:mod:`~training.online.config` (its configuration and checks), :mod:`~training.online.run`
(where the job starts: :func:`train_online`), :mod:`~training.online.loop` (one update per
env step) and :mod:`~training.online.heldout` (the fixed held-out set).
"""

from __future__ import annotations

from training.online.config import EvalConfig, OnlineConfig, check_online
from training.online.run import TrainResult, summary, train_online

__all__ = ["EvalConfig", "OnlineConfig", "TrainResult", "check_online", "summary", "train_online"]
