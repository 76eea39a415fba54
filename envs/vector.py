"""``SwarmVectorEnv``: k swarm envs stepped as one batch of agents (numpy only, no torch).

The batched core behind the stable-baselines3 adapter (:mod:`training.rl.sb3_vec`) and usable on
its own. Env j contributes its n_j robots as rows ``offsets[j] : offsets[j + 1]`` of every
batched array, so ``num_agents = Σ n_j`` rows in all (the "envs" of SB3's per-agent view).
Episodes that end are reset at once (auto-reset): the step that ends an episode returns the new
episode's first observations and carries the old episode's last ones in the infos, SB3's
convention, with ``TimeLimit.truncated`` set so that a learner bootstraps at a time limit.

Each env is built by its own factory call, so the k copies draw from k independent RNG
streams; ``reset(seed=s)`` seeds env j with ``s + j``. Windows: wrap each env in
:class:`envs.TrajectoryWindow` (in the factory) and :meth:`SwarmVectorEnv.windows` stacks their
current windows for one batched identification; with ``TrajectoryWindow(..., infos=True)`` they
also travel in the per-agent infos, including the final window at the end of an episode.
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Mapping, Sequence
from itertools import repeat
from typing import Any

import gymnasium
import numpy as np
from numpy.typing import NDArray
from pettingzoo.utils.env import ParallelEnv

from envs.base import SwarmEnv

__all__ = ["SwarmVectorEnv"]

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
EnvFn = Callable[[], ParallelEnv[str, Any, Any]]
_BASE = operator.attrgetter("base")


class SwarmVectorEnv:
    """k ParallelEnvs whose agents share one observation and one action space, batched.

    Args:
        env_fns: One factory per env (each returns a fresh ParallelEnv), or a single factory.
        num_envs: With a single factory: how many envs to build from it (k >= 1).

    Attributes:
        envs: The k envs, in batch order.
        offsets: (k + 1,) row offsets; env j owns rows ``offsets[j]:offsets[j + 1]``.
        observation_space / action_space: The single-agent spaces (shared by every agent).
        reset_infos: Per-agent info dicts of the latest reset of each agent's env.

    Example:
        >>> import functools, numpy as np, envs
        >>> venv = envs.SwarmVectorEnv(functools.partial(envs.FlockingEnv, 5), num_envs=3)
        >>> obs, infos = venv.reset(seed=0)
        >>> obs.shape, venv.num_agents
        ((15, 34), 15)
        >>> obs, rew, term, trunc, infos = venv.step(np.zeros((15, 2), np.float32))
    """

    def __init__(self, env_fns: EnvFn | Sequence[EnvFn], num_envs: int | None = None) -> None:
        if callable(env_fns):
            if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
                raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
            fns: list[EnvFn] = [env_fns] * num_envs
        else:
            fns = list(env_fns)
            if not fns or not all(callable(f) for f in fns):
                raise ValueError(f"env_fns must be a callable or callables, got {env_fns!r}")
            if num_envs is not None and num_envs != len(fns):
                raise ValueError(f"num_envs={num_envs!r} but {len(fns)} env_fns were given")
        self.envs = [fn() for fn in fns]
        first = self.envs[0]
        self.observation_space: gymnasium.spaces.Box = first.observation_space(
            first.possible_agents[0]
        )
        self.action_space: gymnasium.spaces.Box = first.action_space(first.possible_agents[0])
        for j, env in enumerate(self.envs):
            for agent in env.possible_agents:
                if (
                    env.observation_space(agent) != self.observation_space
                    or env.action_space(agent) != self.action_space
                ):
                    raise ValueError(
                        f"env {j} agent {agent}: spaces differ from env 0's "
                        f"{self.observation_space} / {self.action_space}"
                    )
        sizes = [len(env.possible_agents) for env in self.envs]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.intp)
        self.num_agents = int(self.offsets[-1])
        # Per env: the env and its rows (Python ints); for a swarm env also its persistent
        # action array and step dict (``action_buffer``: the compiled fast path, no per-step
        # allocation), made at the first reset.
        self._swarm = [isinstance(env.unwrapped, SwarmEnv) for env in self.envs]
        self._parts = [
            (env, int(lo), int(hi))
            for env, lo, hi in zip(self.envs, self.offsets[:-1], self.offsets[1:], strict=True)
        ]
        self._act: list[tuple[F32, dict[str, Any]] | None] = [None] * len(self.envs)
        self._obs = np.zeros((self.num_agents, *self.observation_space.shape), np.float32)
        self.reset_infos: list[dict[str, Any]] = [{} for _ in range(self.num_agents)]
        self._ready = False

    @property
    def num_envs(self) -> int:
        """k, the number of envs."""
        return len(self.envs)

    def agent_env(self, row: int) -> int:
        """The env index j owning batch row ``row``."""
        if not 0 <= row < self.num_agents:
            raise IndexError(f"agent row must be in [0, {self.num_agents}), got {row!r}")
        return int(np.searchsorted(self.offsets, row, side="right") - 1)

    def reset(
        self,
        seed: int | Sequence[int | None] | None = None,
        options: Mapping[str, Any] | Sequence[Mapping[str, Any] | None] | None = None,
    ) -> tuple[F32, list[dict[str, Any]]]:
        """Reset every env; returns (num_agents, obs_dim) float32 obs and per-agent infos.

        Args:
            seed: None (every env continues its own stream), an int s (env j gets ``s + j``)
                or one seed (or None) per env.
            options: One ``reset(options=...)`` dict for all envs, or one per env.
        """
        k = self.num_envs
        if seed is None or isinstance(seed, int | np.integer):
            seeds = [None if seed is None else int(seed) + j for j in range(k)]
        else:
            seeds = list(seed)
        if options is None or isinstance(options, Mapping):
            opts = [options] * k
        else:
            opts = list(options)
        if len(seeds) != k or len(opts) != k:
            raise ValueError(f"need one seed and one options entry per env ({k})")
        for j in range(k):
            self._reset_env(j, seeds[j], opts[j])
        self._ready = True
        return self._obs.copy(), list(self.reset_infos)

    def _reset_env(self, j: int, seed: int | None, options: Mapping[str, Any] | None) -> None:
        env, lo, hi = self._parts[j]
        obs, infos = env.reset(seed=seed, options=None if options is None else dict(options))
        if self._act[j] is None and self._swarm[j]:
            self._act[j] = env.unwrapped.action_buffer()
        self._obs[lo:hi] = self._rows(obs, env, j)
        self.reset_infos[lo:hi] = [infos.get(a, {}) for a in env.possible_agents]

    def _rows(self, obs: Mapping[str, Any], env: ParallelEnv[str, Any, Any], j: int) -> F32:
        n = len(env.possible_agents)
        if self._swarm[j] and len(obs) == n:
            # A SwarmEnv's observation dict holds the rows of one (n, D) array in agent order
            # (its documented layout, tests/test_vector_env.py): use that array, no stacking.
            values = list(obs.values())
            arr = values[0].base
            if (
                arr is not None
                and arr.shape == (n, *self._obs.shape[1:])
                and arr.dtype == np.float32
                and all(map(operator.is_, map(_BASE, values), repeat(arr, n)))
            ):
                return arr
        if len(obs) != n:
            raise RuntimeError(
                f"env {j} returned observations for {len(obs)} of "
                f"{len(env.possible_agents)} agents: SwarmVectorEnv needs all agents to act "
                "until the episode ends"
            )
        return np.array(list(obs.values()), dtype=np.float32)  # 5x faster than np.stack here

    def step(
        self, actions: NDArray[np.floating[Any]]
    ) -> tuple[F32, F64, NDArray[np.bool_], NDArray[np.bool_], list[dict[str, Any]]]:
        """Step every env with its rows of ``actions`` ((num_agents, act_dim), action units).

        Returns:
            ``obs`` (num_agents, obs_dim) float32 (after auto-reset for ended episodes),
            ``rewards`` (num_agents,) float64, ``terminated`` and ``truncated`` (num_agents,)
            bool, and one info dict per agent. An agent whose episode ended has
            ``"terminal_observation"`` (its last observation, float32) and
            ``"TimeLimit.truncated"`` (truncated and not terminated) in its info.
        """
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions)
        if actions.shape != (self.num_agents, *self.action_space.shape):
            raise ValueError(
                f"actions must have shape {(self.num_agents, *self.action_space.shape)}, "
                f"got shape {actions.shape}"
            )
        n_all = self.num_agents
        rewards, term, trunc = np.empty(n_all), np.zeros(n_all, bool), np.zeros(n_all, bool)
        infos: list[dict[str, Any]] = [{}] * n_all
        for j, (env, lo, hi) in enumerate(self._parts):
            rows, m, act = actions[lo:hi], hi - lo, self._act[j]
            if act is None:
                obs, rew, te, tr, inf = env.step(dict(zip(env.agents, rows, strict=True)))
            else:  # the env's own action rows, overwritten in place (its batched fast path)
                np.copyto(act[0], rows, casting="same_kind")
                obs, rew, te, tr, inf = env.step(act[1])
            if len(rew) != m:
                self._rows(obs, env, j)  # raises: an agent left before the episode ended
            rewards[lo:hi] = np.fromiter(rew.values(), np.float64, m)
            if len(inf) == m:  # one info dict per agent, in agent order (the envs)
                infos[lo:hi] = inf.values()
            else:
                infos[lo:hi] = [inf.get(a, {}) for a in env.possible_agents]
            alive = len(env.agents)
            if alive == m:  # nobody is done: PettingZoo removes done agents in the same step
                self._obs[lo:hi] = self._rows(obs, env, j)
                continue
            if alive:
                raise RuntimeError(
                    f"env {j}: {m - alive} of {m} agents ended their episode alone; "
                    "SwarmVectorEnv needs all agents to act until the episode ends"
                )
            term[lo:hi] = np.fromiter(te.values(), bool, m)
            trunc[lo:hi] = np.fromiter(tr.values(), bool, m)
            last = self._rows(obs, env, j)  # episode over: keep the last obs, start anew
            for i in range(hi - lo):
                info = infos[lo + i]
                info["terminal_observation"] = last[i]
                info["TimeLimit.truncated"] = bool(trunc[lo + i] and not term[lo + i])
            self._reset_env(j, None, None)
        return self._obs.copy(), rewards, term, trunc, infos

    def windows(self) -> tuple[F64, F64, NDArray[np.bool_]]:
        """Every env's current :class:`envs.TrajectoryWindow` window, stacked for one batch.

        Returns:
            ``states`` (k, n, d, s) float64, ``graphs`` (k, n, n) float64 and ``ready`` (k,)
            bool; an env whose window is not full yet (just after a reset) has zeros.

        Raises:
            TypeError: An env is not a TrajectoryWindow, or the envs differ in team size.
        """
        wins = [env for env in self.envs if hasattr(env, "window") and hasattr(env, "ready")]
        if len(wins) != self.num_envs:
            raise TypeError("windows() needs every env to be an envs.TrajectoryWindow")
        if len(set(np.diff(self.offsets).tolist())) != 1:
            raise TypeError("windows() needs one team size in every env")
        n, first = int(self.offsets[1]), wins[0]
        states = np.zeros((self.num_envs, n, first.length, len(first.state_dims)))
        graphs = np.zeros((self.num_envs, n, n))
        ready = np.array([w.ready for w in wins])
        for j in np.flatnonzero(ready):
            states[j], graphs[j] = wins[j].window()
        return states, graphs, ready

    def get_attr(self, name: str, indices: Sequence[int] | None = None) -> list[Any]:
        """``getattr(env, name)`` for envs ``indices`` (all by default)."""
        return [getattr(self.envs[j], name) for j in self._indices(indices)]

    def set_attr(self, name: str, value: Any, indices: Sequence[int] | None = None) -> None:
        """``setattr(env, name, value)`` for envs ``indices`` (all by default)."""
        for j in self._indices(indices):
            setattr(self.envs[j], name, value)

    def call(
        self, name: str, *args: Any, indices: Sequence[int] | None = None, **kwargs: Any
    ) -> list[Any]:
        """``env.name(*args, **kwargs)`` for envs ``indices`` (all by default), once each."""
        return [getattr(self.envs[j], name)(*args, **kwargs) for j in self._indices(indices)]

    def _indices(self, indices: Sequence[int] | None) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        out = [int(j) for j in indices]
        bad = [j for j in out if not 0 <= j < self.num_envs]
        if bad:
            raise IndexError(f"env indices must be in [0, {self.num_envs}), got {bad}")
        return out

    def close(self) -> None:
        """Close every env."""
        for env in self.envs:
            env.close()
