"""``SwarmEnv``: the shared PettingZoo ``ParallelEnv`` core of the flocking and formation tasks.

Per step the env reads every robot's state once, runs one neighbour search (the task's nominal
graph as a canonical edge list), applies the communication faults (:mod:`envs.faults`) and
reuses the resulting :class:`envs.geometry.Geometry` for observations, rewards, the scripted
policies (through :attr:`SwarmEnv.geometry`) and :meth:`SwarmEnv.adjacency`.

Faults: ``link_drop_prob`` (config field or ``reset(options={"link_drop_prob": p})``) takes each
link down independently in each step, drawn from ``env.np_random`` (no draw at all when 0);
``reset(options={"outages": [(i, j, start_step, end_step), ...]})`` and
:meth:`SwarmEnv.schedule_outage` take a link down for ``start_step <= t < end_step``. The ground
truth, the observations and the policies all see the same degraded graph;
:meth:`SwarmEnv.nominal_adjacency` is the graph without faults.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import gymnasium
import numpy as np
from gymnasium.utils import EzPickle, seeding
from numpy.typing import NDArray
from pettingzoo import ParallelEnv
from typing_extensions import override

from envs.actions import (
    PackedActions,
    accelerations,
    check_accel,
    check_step,
    clip_actions,
    packed_accel,
)
from envs.config import SwarmConfig, check_fits
from envs.faults import LinkFaults, check_drop_prob
from envs.geometry import Geometry, pos_diff
from envs.ground_truth import GroundTruth
from envs.neighbors import Pairs, spawn_separated
from envs.numbers import integer
from envs.observations import observations
from envs.options import check_reset_options
from envs.physics import World
from envs.rendering import Renderer
from envs.spaces import build_spaces

__all__ = ["Edges", "Geometry", "SwarmEnv", "pos_diff", "spawn_separated"]

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
IdxArray = NDArray[np.intp]
Edges = tuple[Pairs, F64, F64 | None]
"""A nominal graph: canonical pairs, (E,) weights (> 0) and (E,) σ-norms or None."""


class SwarmEnv(GroundTruth, ParallelEnv[str, F32, F32], EzPickle):
    """Base class; subclasses define the graph, spawn, rewards and episode options; the graphs
    and states it exposes are :class:`envs.ground_truth.GroundTruth`'s.

    Pickling (and ``copy.copy`` / ``copy.deepcopy``) goes through the constructor arguments, as
    for PettingZoo's own envs (``gymnasium.utils.EzPickle``; subclasses call
    ``EzPickle.__init__`` with their arguments): a copy is a new, not yet reset env with its
    own unseeded RNG stream, so the copies a vectorising library makes (SuperSuit's
    ``concat_vec_envs_v1``, SB3's ``SubprocVecEnv``) spawn different episodes unless each is
    seeded. A ``max_cycles`` set after construction is kept.

    Observation of robot i (float32, always inside its Box): own ``(x, y, vx, vy)`` (position
    relative to the robot's own target, zero for flocking) followed by ``n_neighbors`` slots
    ``(dx, dy, dvx, dvy, w)`` for the nearest graph neighbours (relative states, edge weight w),
    nearest first; unused slots are all zero. Action: a world-frame acceleration (m/s²) in
    ``Box(-max_accel, max_accel, (2,))``; out-of-Box actions are clipped, NaN/inf raise.
    Missing agents in the action dict get zero acceleration.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "name": "swarm_v0",
        "render_modes": ["human", "rgb_array"],
        "is_parallelizable": True,
        "render_fps": 25,
    }
    state_dim: ClassVar[int] = 4
    """Columns of :meth:`joint_state`: x, y (m), vx, vy (m/s)."""
    reset_options: ClassVar[tuple[str, ...]] = ("link_drop_prob", "outages")
    """Keys ``reset(options=...)`` accepts (subclasses add theirs); any other key raises."""

    def __init__(
        self,
        n_robots: int,
        *,
        max_cycles: int,
        render_mode: str | None,
        config: SwarmConfig,
        normalize: bool = False,
    ) -> None:
        n_robots = integer("n_robots", n_robots, 2)  # numpy ints too; bools and floats refused
        max_cycles = integer("max_cycles", max_cycles, 1)
        check_fits(n_robots, config)  # a team that can never spawn fails here, not in reset()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}"
            )
        if not isinstance(normalize, bool):
            raise ValueError(f"normalize must be a bool, got {normalize!r}")
        self.n_robots = n_robots
        self.normalize = normalize  # observations and actions in [-1, 1] (envs.scaling)
        self.max_cycles = max_cycles  # read in step: parallel_api_test overwrites it
        self.render_mode = render_mode
        self._renderer = Renderer(render_mode, self.metadata["render_fps"])
        self._base_config = config
        self._config = config
        self.possible_agents = [f"robot_{i}" for i in range(n_robots)]
        self.agents: list[str] = []
        self.index = {agent: i for i, agent in enumerate(self.possible_agents)}
        self._build_spaces()
        self.np_random, self._np_random_seed = seeding.np_random(None)
        self._world: World | None = None
        self._geom: Geometry | None = None
        self._nominal: Edges | Callable[[], Edges] | None = None  # a builder: lazy edges
        self._faults = LinkFaults(n_robots)
        self._pos_vel = (np.zeros((n_robots, 2)), np.zeros((n_robots, 2)))
        self._state = np.zeros((n_robots, 4))
        self._cycles = 0
        # Per-step dicts copied from templates (a fresh dict each step, presized, keys in order)
        # instead of rebuilt: the constant terminations/truncations, and the keys alone.
        self._all_false = dict.fromkeys(self.possible_agents, False)
        self._all_true = dict.fromkeys(self.possible_agents, True)
        self._keys: dict[str, Any] = dict.fromkeys(self.possible_agents)

    @override
    def __getstate__(self) -> dict[str, Any]:
        state = EzPickle.__getstate__(self)  # the constructor arguments, nothing else
        state["_ezpickle_kwargs"] = {**state["_ezpickle_kwargs"], "max_cycles": self.max_cycles}
        return state

    def _build_spaces(self) -> None:
        spaces = build_spaces(self._config, self.possible_agents)
        self._obs_low, self._obs_high = spaces.obs_low, spaces.obs_high
        self._obs_spaces, self._act_spaces = spaces.observation, spaces.action
        self.state_space = spaces.state

    # ----- task hooks -------------------------------------------------------------------------
    def _episode_config(self, options: Mapping[str, Any]) -> SwarmConfig:
        return self._base_config

    def _on_reset(self) -> None:
        """Draw per-episode randomness other than the spawn (e.g. a graph)."""

    def _spawn(self) -> F64:
        raise NotImplementedError

    def _spawn_velocity(self) -> F64:
        """(n, 2) initial velocities, m/s (at rest by default)."""
        return np.zeros((self.n_robots, 2))

    def _edges(self, pos: F64) -> Edges:
        """The nominal (fault-free) graph at positions ``pos`` (n, 2) as a canonical edge list."""
        raise NotImplementedError

    def _rewards(self, geom: Geometry) -> F64:
        raise NotImplementedError

    def _targets(self) -> F64 | None:
        """(n, 2) per-robot reference the own position is reported against (None: the origin)."""
        return None

    def actions_from_array(self, accel: F64) -> dict[str, F32]:
        """Turn (n, 2) accelerations (m/s²) into the action dict, clipped to the Box: a
        :class:`envs.actions.PackedActions`, which ``step`` reads in one compiled pass."""
        return self.pack_actions(clip_actions(accel, self._config.max_accel))

    def pack_actions(self, accel: F32) -> dict[str, F32]:
        """The action dict of (n, 2) float32 accelerations (m/s²) already inside the Box, in
        the env's action units (:class:`envs.actions.PackedActions` over ``accel``)."""
        return PackedActions(self.agents, np.ascontiguousarray(accel))  # agents: all or none

    # ----- ParallelEnv API --------------------------------------------------------------------
    @override
    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._obs_spaces[agent]

    @override
    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        return self._act_spaces[agent]

    @override
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, F32], dict[str, dict[str, Any]]]:
        if seed is not None:
            self.np_random, self._np_random_seed = seeding.np_random(seed)
        opts = check_reset_options(options, self.reset_options, type(self).__name__)
        self._config = self._episode_config(opts)
        if "link_drop_prob" in opts:
            prob = check_drop_prob(opts["link_drop_prob"], "link_drop_prob option")
            self._config = dataclasses.replace(self._config, link_drop_prob=prob)
        self._faults.set(opts.get("outages", ()))
        self._on_reset()
        pos = self._spawn()
        self._world = World(pos, self._config, self._spawn_velocity())  # a fresh pymunk Space
        self.agents = self.possible_agents[:]
        self._cycles = 0
        geom = self._update(self._world.read())
        return self._observations(geom), {a: {} for a in self.agents}

    @override
    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, F32], dict[str, float], dict[str, bool], dict[str, bool], dict[str, Any]]:
        world = self._world
        if world is None:
            raise RuntimeError("call reset() before step()")
        check_step(actions, self.agents, self._cycles)  # a dict, and an episode still running
        cfg = self._config
        packed = packed_accel(actions, self.possible_agents) if cfg.process_noise_std == 0 else None
        if packed is not None:
            # Packed actions, no noise: clip and scale into the force buffer in one compiled
            # pass (the same bits as _parse_actions, then World.step's multiply).
            if not world.write_accel(packed, cfg.max_accel):
                check_accel(packed.astype(np.float64), self.possible_agents, cfg.max_accel)
            self._cycles += 1  # the new state's step index: faults are scheduled by it
            obs, rew_arr = self._advance(world.advance())
        else:
            accel = accelerations(actions, self.possible_agents, self.index, self._config.max_accel)
            if self._config.process_noise_std > 0:
                accel += self.np_random.normal(0.0, self._config.process_noise_std, accel.shape)
            self._cycles += 1
            obs, rew_arr = self._advance(world.step(accel))
        live = self.agents
        rew = rew_arr.tolist()
        truncated = self._cycles >= self.max_cycles
        if live == self.possible_agents:  # always, unless the caller edited env.agents
            rewards: dict[str, float] = self._keys.copy()
            rewards.update(zip(live, rew, strict=True))
            terms = self._all_false.copy()
            truncs = (self._all_true if truncated else self._all_false).copy()
        else:
            rewards = dict(zip(live, rew, strict=True))
            terms, truncs = dict.fromkeys(live, False), dict.fromkeys(live, truncated)
        if truncated:
            self.agents = []
        return obs, rewards, terms, truncs, {a: {} for a in live}

    @override
    def state(self) -> F32:
        high = self.state_space.high
        return np.clip(self._state.astype(np.float32).ravel(), -high, high)

    @override
    def render(self) -> NDArray[np.uint8] | None:
        """``"rgb_array"``: the (400, 400, 3) uint8 frame (:func:`envs.rendering.draw_frame`);
        ``"human"``: the frame in a matplotlib window, None. None before the first reset."""
        cfg = self._config
        geom = self._geom
        return self._renderer.render(None if geom is None else (geom.pos, geom.adj), cfg)

    @override
    def close(self) -> None:
        self._world = None
        self._renderer.close()

    # ----- internals --------------------------------------------------------------------------
    def _advance(self, state: F64) -> tuple[dict[str, F32], F64]:
        """Update to the (n, 4) physics ``state``; return the observation dict and (n,) rewards.

        A task may fuse the geometry, observations and rewards into one pass (same values).
        """
        return self._observations_rewards(self._update(state))

    def _update(self, state: F64) -> Geometry:
        self._state[:] = state
        pos, vel = self._state[:, :2].copy(), self._state[:, 2:].copy()
        pos.flags.writeable = vel.flags.writeable = False
        self._nominal = self._edges(pos)  # the one neighbour search of this step
        for arr in (*self._nominal[0], *self._nominal[1:]):
            if arr is not None and arr.flags.writeable:
                arr.flags.writeable = False
        self._pos_vel = (pos, vel)
        self._geom = self._build_geometry(redraw=True)
        return self._geom

    def _build_geometry(self, *, redraw: bool) -> Geometry:
        """Apply this step's faults to the nominal edges (``redraw``: draw the random drops)."""
        edges = self._faults.degrade(self._nominal_edges(), self._cycles,
                                     self._config.link_drop_prob, self.np_random,
                                     redraw=redraw)  # fmt: skip
        return Geometry(*self._pos_vel, *edges)

    def _observations_rewards(self, geom: Geometry) -> tuple[dict[str, F32], F64]:
        """This step's observation dict and (n,) rewards (a task may fuse the two)."""
        return self._observations(geom), self._rewards(geom)

    def _observations(self, geom: Geometry) -> dict[str, F32]:
        bounds = (self._obs_low, self._obs_high)
        obs = observations(self._state, self._targets(), geom, self._config.n_neighbors, bounds)
        return dict(zip(self.agents, obs, strict=False))  # agents: all robots or none
