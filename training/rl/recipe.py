"""The RL recipe of docs/rl.md: vector envs for SB3 and per-robot returns of reference policies.

Shared by ``examples/ppo_sb3.py``, ``benchmarks/rl_reference.py`` and ``benchmarks/rl_ppo.py``.
A *per-robot return* is the sum of a robot's rewards over one episode (``max_cycles`` steps),
averaged over the robots of the team; tables report its mean over episodes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

import envs
from training.rl.sb3_vec import SwarmSB3VecEnv

__all__ = ["EnvFactory", "make_sb3_vec_env", "per_robot_returns", "reference_returns"]

Task = Literal["flocking", "formation"]
F32 = NDArray[np.float32]
Policy = Callable[[envs.SwarmVectorEnv, F32], NDArray[np.floating[Any]]]
"""``policy(venv, obs)``: (num_agents, obs_dim) observations -> (num_agents, 2) actions."""


@dataclasses.dataclass(frozen=True)
class EnvFactory:
    """A picklable env factory: ``EnvFactory("flocking", 20)()`` builds one env.

    Attributes:
        task: ``"flocking"`` or ``"formation"``.
        n_robots: Team size.
        max_cycles: Episode length in env steps.
        window: Wrap in ``TrajectoryWindow(length=window, infos=True)`` (None: no wrapper).
        kwargs: Further constructor arguments (config fields), as (name, value) pairs.
    """

    task: Task
    n_robots: int
    max_cycles: int = 150
    window: int | None = None
    kwargs: tuple[tuple[str, Any], ...] = ()

    def __call__(self) -> Any:
        """A fresh env (its own unseeded RNG stream)."""
        cls = {"flocking": envs.FlockingEnv, "formation": envs.FormationEnv}[self.task]
        env = cls(self.n_robots, max_cycles=self.max_cycles, **dict(self.kwargs))
        if self.window is not None:
            env = envs.TrajectoryWindow(env, length=self.window, infos=True)
        return env


def make_sb3_vec_env(factory: EnvFactory, num_envs: int) -> SwarmSB3VecEnv:
    """An SB3 VecEnv of ``num_envs`` envs from ``factory`` (``num_envs * n`` SB3 "envs")."""
    return SwarmSB3VecEnv(envs.SwarmVectorEnv(factory, num_envs))


def per_robot_returns(
    factory: EnvFactory, policy: Policy, seeds: Sequence[int]
) -> NDArray[np.float64]:
    """Per-robot return of one episode per seed, all episodes run side by side.

    Args:
        factory: Which env.
        policy: ``policy(venv, obs) -> actions`` in the env's action units.
        seeds: One reset seed per episode.

    Returns:
        (len(seeds),) float64, one per-robot return per episode.
    """
    venv = envs.SwarmVectorEnv([factory] * len(seeds))
    obs, _ = venv.reset(seed=list(seeds))
    total = np.zeros(venv.num_agents)
    done = np.zeros(venv.num_agents, bool)
    while not done.all():
        obs, rew, term, trunc, _ = venv.step(policy(venv, obs))
        total += np.where(done, 0.0, rew)
        done |= term | trunc
    venv.close()
    return np.array(
        [total[lo:hi].mean() for lo, hi in zip(venv.offsets[:-1], venv.offsets[1:], strict=True)]
    )


def zero_policy(venv: envs.SwarmVectorEnv, obs: F32) -> F32:
    """No acceleration."""
    return np.zeros((venv.num_agents, 2), np.float32)


def random_policy(seed: int) -> Policy:
    """Actions uniform over the action Box, from one generator."""
    rng = np.random.default_rng(seed)

    def act(venv: envs.SwarmVectorEnv, obs: F32) -> F32:
        box = venv.action_space
        return rng.uniform(box.low, box.high, (venv.num_agents, 2)).astype(np.float32)

    return act


def scripted_policy(venv: envs.SwarmVectorEnv, obs: F32) -> F32:
    """The task's scripted controller (Olfati-Saber flocking / consensus formation)."""
    rows = []
    for env in venv.envs:
        base = env.unwrapped
        law = (
            envs.FlockingPolicy() if isinstance(base, envs.FlockingEnv) else envs.FormationPolicy()
        )
        rows.append(np.array(list(law(base).values()), np.float32))
    return np.concatenate(rows)


def reference_returns(factory: EnvFactory, seeds: Sequence[int]) -> dict[str, NDArray[np.float64]]:
    """Per-robot returns of zero action, uniform random actions and the scripted controller."""
    return {
        "zero action": per_robot_returns(factory, zero_policy, seeds),
        "uniform random": per_robot_returns(factory, random_policy(0), seeds),
        "scripted controller": per_robot_returns(factory, scripted_policy, seeds),
    }
