"""`swarmgraph train-motion`: the motion-aware identifier on a seeded mix of training windows.

:mod:`~training.motion.config` (its configuration and checks), :mod:`~training.motion.run`
(where the job starts: :func:`train_motion`) and :mod:`~training.motion.mixture` (the mix of
physical formation, transients, flocking with outages and the Gaussian sampler).
"""

from __future__ import annotations

from training.motion.config import MotionTrainConfig, check_motion
from training.motion.mixture import MixtureConfig, WindowMixture
from training.motion.run import data_description, summary, train_motion, warm_start

__all__ = [
    "MixtureConfig",
    "MotionTrainConfig",
    "WindowMixture",
    "check_motion",
    "data_description",
    "summary",
    "train_motion",
    "warm_start",
]
