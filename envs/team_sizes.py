"""``TeamSizes``: a ParallelEnv whose team size is drawn anew at every reset.

PettingZoo fixes ``possible_agents`` per env but lets ``agents`` be any subset, so a team size
per episode fits its API: ``possible_agents`` are ``robot_0 … robot_{max − 1}`` and each episode
plays ``robot_0 … robot_{m − 1}`` with m drawn from ``sizes``. Observation and action spaces do
not depend on the team size (``4 + 5 K`` entries, K neighbour slots), so one Box serves every
size. It serves loops written against PettingZoo itself. The RL libraries cannot take it
(docs/rl.md): SB3's ``VecEnv`` has a fixed ``num_envs`` and no per-env mask, so absent robots
would enter the rollout buffer as real transitions; SuperSuit's ``pettingzoo_env_to_vec_env``
needs every possible agent in every observation dict; TorchRL 0.15's ``PettingZooWrapper``
(even with ``use_mask=True``) needs an observation of every possible agent at reset. For them,
mix fixed sizes across envs instead: ``envs.SwarmVectorEnv([make(10), make(20), ...])``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import EzPickle, seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv
from typing_extensions import override

from envs.base import SwarmEnv

__all__ = ["TeamSizes"]

F64 = NDArray[np.float64]


class TeamSizes(ParallelEnv[str, Any, Any], EzPickle):
    """One swarm env per team size, a size drawn per episode from ``self.np_random``.

    Args:
        make_env: ``make_env(m)`` builds the env of team size m (e.g.
            ``functools.partial(envs.FlockingEnv, max_cycles=150)`` as ``lambda m: ...``);
            picklable for SuperSuit/SB3 copies. Built lazily, once per size.
        sizes: Team sizes to draw from (each >= 2), uniformly.

    ``joint_state()``, ``adjacency()`` and ``state()`` (zero-padded to the largest size) read
    the current episode's env, :attr:`current`; give scripted policies ``policy(env.current)``.
    ``reset(options={"team_size": m})`` picks the size of one episode.
    """

    metadata: dict[str, Any] = SwarmEnv.metadata

    def __init__(self, make_env: Callable[[int], SwarmEnv], sizes: Sequence[int]) -> None:
        EzPickle.__init__(self, make_env, tuple(sizes))
        sizes = tuple(sizes)
        if not sizes or not all(isinstance(m, int) and m >= 2 for m in sizes):
            raise ValueError(f"sizes must be a non-empty sequence of ints >= 2, got {sizes!r}")
        self.sizes = sizes
        self._make = make_env
        self._envs: dict[int, SwarmEnv] = {}
        largest = self._env(max(sizes))
        self.metadata = largest.metadata
        self.possible_agents = largest.possible_agents[:]
        self.agents: list[str] = []
        self.render_mode = largest.render_mode
        self.state_space = largest.state_space
        self._obs_space = largest.observation_space(self.possible_agents[0])
        self._act_space = largest.action_space(self.possible_agents[0])
        self.np_random, _ = seeding.np_random(None)
        self.current: SwarmEnv = largest
        self.max_cycles = largest.max_cycles

    def _env(self, m: int) -> SwarmEnv:
        if m not in self._envs:
            env = self._make(m)
            if len(env.possible_agents) != m:
                raise ValueError(f"make_env({m}) built an env of {len(env.possible_agents)}")
            self._envs[m] = env
        return self._envs[m]

    @override
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._obs_space

    @override
    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._act_space

    @override
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        if seed is not None:
            self.np_random, _ = seeding.np_random(seed)
        opts = dict(options or {})
        m = opts.pop("team_size", None)
        if m is None:
            m = int(self.np_random.choice(self.sizes))
        elif m not in self.sizes:
            raise ValueError(f"team_size option must be one of {self.sizes}, got {m!r}")
        self.current = self._env(m)
        self.current.max_cycles = self.max_cycles  # parallel_api_test sets it on us
        inner_seed = int(self.np_random.integers(2**31 - 1))
        obs, infos = self.current.reset(seed=inner_seed, options=opts or None)
        self.agents = self.current.agents[:]
        return obs, infos

    @override
    def step(self, actions: dict[str, Any]) -> tuple[dict[str, Any], ...]:
        result = self.current.step(actions)
        self.agents = self.current.agents[:]
        return result

    def joint_state(self) -> F64:
        """(m, 4) states of this episode's team."""
        return self.current.joint_state()

    def adjacency(self) -> F64:
        """(m, m) ground truth of this episode's team."""
        return self.current.adjacency()

    @override
    def state(self) -> NDArray[np.float32]:
        out = np.zeros(self.state_space.shape, np.float32)
        inner = self.current.state()
        out[: inner.shape[0]] = inner
        return out

    @override
    def render(self) -> Any:
        return self.current.render()

    @override
    def close(self) -> None:
        for env in self._envs.values():
            env.close()
