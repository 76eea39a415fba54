"""`swarmgraph train-offline`: minibatch training from recorded datasets (also under torchrun).

:mod:`~training.offline.config` (its configuration and checks), :mod:`~training.offline.run`
(where the job starts: :func:`train_offline`) and :mod:`~training.offline.plan` (the held-out
split and the seeded epoch order).
"""

from __future__ import annotations

from training.offline.config import OfflineConfig, check_offline, check_offline_data
from training.offline.plan import epoch_plan, heldout_batches, heldout_split, parameter_digest
from training.offline.run import OfflineResult, summary, train_offline

__all__ = [
    "OfflineConfig",
    "OfflineResult",
    "check_offline",
    "check_offline_data",
    "epoch_plan",
    "heldout_batches",
    "heldout_split",
    "parameter_digest",
    "summary",
    "train_offline",
]
