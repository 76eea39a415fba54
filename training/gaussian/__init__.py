"""`swarmgraph train-gaussian`: the identifier on the paper's formation sampler, in memory.

:mod:`~training.gaussian.config` (its configuration and checks) and
:mod:`~training.gaussian.run` (where the job starts: :func:`train_gaussian`).
"""

from __future__ import annotations

from training.gaussian.config import GaussianTrainConfig, check_gaussian
from training.gaussian.run import train_gaussian

__all__ = ["GaussianTrainConfig", "check_gaussian", "train_gaussian"]
