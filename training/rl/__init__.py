"""RL with the swarm envs (docs/rl.md): the SB3 vector env, the PPO recipe, identification
inside an RL loop. Not a job: a library for RL code (needs the ``rl`` extra).

:mod:`~training.rl.sb3_vec` (:class:`SwarmSB3VecEnv`), :mod:`~training.rl.recipe` (env
factories, the PPO recipe's envs, reference returns) and :mod:`~training.rl.identify`
(identify the graph from the windows an RL rollout carries in its infos).
"""

from __future__ import annotations

from training.rl.identify import BatchIdentifier, IdentifyCallback, windows_from_infos
from training.rl.recipe import EnvFactory, make_sb3_vec_env, per_robot_returns, reference_returns
from training.rl.sb3_vec import SwarmSB3VecEnv

__all__ = [
    "BatchIdentifier",
    "EnvFactory",
    "IdentifyCallback",
    "SwarmSB3VecEnv",
    "make_sb3_vec_env",
    "per_robot_returns",
    "reference_returns",
    "windows_from_infos",
]
