"""``SwarmSB3VecEnv``: a stable-baselines3 ``VecEnv`` over :class:`envs.SwarmVectorEnv`.

SB3 sees every robot of every env as one of its ``num_envs`` (parameter sharing, the recipe of
the PettingZoo SB3 tutorials), so ``num_envs = Σ n_j`` agents. Unlike SuperSuit's
``ConcatVecEnv`` this adapter has ``seed``, ``get_attr``, ``set_attr`` and ``env_method``, sets
``TimeLimit.truncated`` so PPO bootstraps at the time limit, and is several times cheaper per
step (``benchmarks/rl_vec_env.py``). It lives in ``training`` because SB3 imports torch.

Index mapping: SB3's ``indices`` count agents. Attribute reads repeat an env's value for each of
its agents; ``set_attr`` and ``env_method`` act on each selected *env once* (so
``env_method("reset")`` does not reset an env n times) and return one value per agent.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from envs.vector import SwarmVectorEnv

__all__ = ["SwarmSB3VecEnv"]


class SwarmSB3VecEnv(VecEnv):
    """SB3 view of a :class:`envs.SwarmVectorEnv`: one SB3 "env" per robot.

    Args:
        venv: The batched core (k envs; build it with ``envs.SwarmVectorEnv(factory, k)``).

    Seeding: ``seed(s)`` (called by ``PPO(..., seed=s)``) seeds env j with ``s + j`` at the next
    reset, exactly as ``venv.reset(seed=s)``; without a seed each env continues its own stream.
    """

    def __init__(self, venv: SwarmVectorEnv) -> None:
        if not isinstance(venv, SwarmVectorEnv):
            raise TypeError(f"venv must be an envs.SwarmVectorEnv, got {type(venv)!r}")
        self.venv = venv
        self._rows = np.repeat(np.arange(venv.num_envs), np.diff(venv.offsets))  # agent -> env
        self._actions: NDArray[np.float32] | None = None
        super().__init__(venv.num_agents, venv.observation_space, venv.action_space)

    # ----- stepping -----------------------------------------------------------------------
    def reset(self) -> NDArray[np.float32]:
        """Reset every env (with the seeds/options set by ``seed``/``set_options``)."""
        first = self.venv.offsets[:-1]
        seeds = [self._seeds[i] for i in first]
        options = [self._options[i] or None for i in first]
        obs, self.reset_infos = self.venv.reset(seed=seeds, options=options)
        self._reset_seeds()
        self._reset_options()
        return obs

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed env j with ``seed + j`` at the next reset; returns one seed per agent."""
        if seed is None:
            seed = int(np.random.default_rng().integers(np.iinfo(np.uint32).max))  # OS entropy
        self._seeds = [int(seed) + int(j) for j in self._rows]
        return self._seeds

    def step_async(self, actions: np.ndarray) -> None:
        """Remember the (num_envs, 2) actions for :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env; ``dones`` is terminated or truncated (episodes auto-reset)."""
        if self._actions is None:
            raise RuntimeError("call step_async() before step_wait()")
        obs, rewards, term, trunc, infos = self.venv.step(self._actions)
        self._actions = None
        return obs, rewards.astype(np.float32), term | trunc, infos

    def close(self) -> None:
        """Close every env."""
        self.venv.close()

    # ----- windows ------------------------------------------------------------------------
    def windows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(k, n, d, s) windows, (k, n, n) graphs and (k,) ready: :meth:`SwarmVectorEnv.windows`."""
        return self.venv.windows()

    # ----- attribute access ---------------------------------------------------------------
    def _envs_of(self, indices: VecEnvIndices) -> tuple[list[int], list[int]]:
        """Agent indices and the distinct envs they belong to (in first-seen order)."""
        agents = list(self._get_indices(indices))
        bad = [i for i in agents if not 0 <= i < self.num_envs]
        if bad:
            raise IndexError(f"agent indices must be in [0, {self.num_envs}), got {bad}")
        envs_seen = list(dict.fromkeys(int(self._rows[i]) for i in agents))
        return agents, envs_seen

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute of each selected agent's env (repeated per agent)."""
        agents, _ = self._envs_of(indices)
        return [getattr(self.venv.envs[self._rows[i]], attr_name) for i in agents]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the attribute once on each env that owns a selected agent."""
        _, env_ids = self._envs_of(indices)
        self.venv.set_attr(attr_name, value, env_ids)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **kwargs: Any
    ) -> list[Any]:
        """Call the method once per env owning a selected agent; one result per agent."""
        agents, env_ids = self._envs_of(indices)
        results = dict(
            zip(
                env_ids,
                self.venv.call(method_name, *method_args, indices=env_ids, **kwargs),
                strict=True,
            )
        )
        return [results[int(self._rows[i])] for i in agents]

    def env_is_wrapped(
        self, wrapper_class: type[gymnasium.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Whether each selected agent's env has ``wrapper_class`` in its wrapper chain."""
        agents, _ = self._envs_of(indices)
        out = []
        for i in agents:
            env, found = self.venv.envs[self._rows[i]], False
            while env is not None and not found:
                found = isinstance(env, wrapper_class)
                env = getattr(env, "env", None)
            out.append(found)
        return out

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One rgb frame per env (not per agent): ``render()`` tiles the k frames."""
        return [env.render() for env in self.venv.envs]
