"""``FlockingEnv``: Olfati-Saber flocking robots in pymunk, with a proximity ground-truth graph."""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import EzPickle
from numpy.typing import NDArray
from typing_extensions import override

from envs import kernels, kernels_cells, kernels_grid, kernels_observations
from envs.base import Edges, Geometry, SwarmEnv
from envs.config import FlockingConfig, make_config
from envs.controllers import flocking_params
from envs.geometry import Graph, LazyGeometry
from envs.neighbors import Pairs, cell_side, spawn_separated
from envs.scaling import NormalizedIO

__all__ = ["EPISODE_OPTIONS", "FlockingEnv"]

EPISODE_OPTIONS = ("desired_distance", "spawn_size", "comm_radius")
"""Keys of ``reset(options=...)`` that change the episode's FlockingConfig (plus the shared
``link_drop_prob`` and ``outages`` of :class:`envs.base.SwarmEnv`)."""


class FlockingEnv(NormalizedIO, SwarmEnv):
    """Flocking robots (the paper's flocking experiment, with real bodies and collisions).

    Robots spawn at rest, uniformly (and non-overlapping) in a ``spawn_size`` square centred on
    the origin. The scripted :class:`envs.FlockingPolicy` is the Olfati-Saber controller with the
    paper's parameters (ε = 0.1, a = b = 5, h = 0.2, c1 = 0.4, c2 = 0.8, d = 0.7 m, r = 1.2 m,
    dt = 0.04 s, target (0, 0)); every parameter is a :class:`envs.FlockingConfig` field.

    Ground truth (:meth:`adjacency`): the proximity graph of radius ``comm_radius``, weighted as
    the controller weighs its neighbours, ``a_ij = ρ_h(‖q_j − q_i‖_σ / ‖r‖_σ)`` in [0, 1]
    (1 up to ≈ 0.53 m for the defaults, cosine roll-off, 0 from ``comm_radius`` on). It is
    recomputed every step. Observation neighbour slots use the same graph. Above
    ``spatial_index_threshold`` robots (default 300) the neighbour search is a cell list of cell
    size ``comm_radius`` (O(n) at bounded density) instead of all pairs; both give bit-identical
    graphs, observations and actions. Under communication faults it is the degraded graph.

    Reward of robot i (higher is better, 0 is perfect): minus the ``a_ij``-weighted mean over
    its neighbours of ``(‖q_j − q_i‖ − d)²`` (lattice) plus ``‖p_j − p_i‖²`` (velocity
    agreement), and minus 1 if it has no neighbour (cohesion).

    With the paper's gains and navigation on, the flock contracts well below ``d`` (as the
    authors' point-mass simulation does); set ``c1=c2=0`` for a free α-lattice.

    Episode options (``reset(options=...)``): ``desired_distance``, ``spawn_size``,
    ``comm_radius``, ``link_drop_prob``, ``outages``; they last one episode, and an unknown key
    raises ValueError naming it.

    Example:
        >>> import envs
        >>> env = envs.FlockingEnv(n_robots=8, max_cycles=5)
        >>> obs, infos = env.reset(seed=0)
        >>> obs, rewards, terms, truncs, infos = env.step(envs.FlockingPolicy()(env))
        >>> env.adjacency().shape, env.joint_state().shape
        ((8, 8), (8, 4))

    Version history:
        * v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {**SwarmEnv.metadata, "name": "flocking_v0"}
    reset_options: ClassVar[tuple[str, ...]] = (*EPISODE_OPTIONS, *SwarmEnv.reset_options)
    _config: FlockingConfig
    _base_config: FlockingConfig

    def __init__(
        self,
        n_robots: int = 50,
        *,
        max_cycles: int = 150,
        render_mode: str | None = None,
        normalize: bool = False,
        **config_overrides: Any,
    ) -> None:
        EzPickle.__init__(
            self,
            n_robots,
            max_cycles=max_cycles,
            render_mode=render_mode,
            normalize=normalize,
            **config_overrides,
        )
        config = make_config(FlockingConfig, config_overrides)
        super().__init__(
            n_robots,
            max_cycles=max_cycles,
            render_mode=render_mode,
            config=config,
            normalize=normalize,
        )
        # Last step's K nearest per robot: where the compiled K-nearest search starts looking
        # (a hint only; the observations do not depend on it).
        self._seeds = np.full((n_robots, config.n_neighbors), -1, dtype=np.intp)
        self._step_config: FlockingConfig | None = None
        self._step_params = np.zeros(6)  # (r², ε, 1 / ‖r‖_σ, h, d, cell) of _step_config
        self._law = np.zeros(8)  # the scripted law's gains (flocking_params) of _step_config

    @property
    @override
    def config(self) -> FlockingConfig:
        return self._config

    @override
    def _episode_config(self, options: Mapping[str, Any]) -> FlockingConfig:
        changes = {k: options[k] for k in EPISODE_OPTIONS if k in options}
        if not changes:
            return self._base_config
        try:
            return dataclasses.replace(self._base_config, **changes)
        except ValueError as err:
            raise ValueError(f"invalid reset option: {err}") from None

    @override
    def _spawn(self) -> NDArray[np.float64]:
        cfg = self._config
        return spawn_separated(
            self.np_random, self.n_robots, cfg.spawn_size, 2.2 * cfg.robot_radius
        )

    @override
    def _spawn_velocity(self) -> NDArray[np.float64]:
        v = self._config.initial_speed
        if v == 0:
            return np.zeros((self.n_robots, 2))
        return self.np_random.uniform(-v, v, size=(self.n_robots, 2))

    @override
    def _edges(self, pos: NDArray[np.float64]) -> Edges:
        return _graph(pos, self._config, grid=self._grid)[:3]

    @override
    def _advance(
        self, state: NDArray[np.float64]
    ) -> tuple[dict[str, NDArray[np.float32]], NDArray[np.float64]]:
        cfg = self._config
        if cfg.link_drop_prob > 0 or self._faults.down_keys(self._cycles).size:
            return super()._advance(state)  # faults act between the graph and the observations
        if cfg is not self._step_config:  # this episode's kernel parameters, computed once
            eps, r = cfg.epsilon, cfg.comm_radius
            inv_r_sigma = eps / (math.sqrt(1.0 + eps * r * r) - 1.0)
            self._step_params = np.array(
                (r * r, eps, inv_r_sigma, cfg.h, cfg.desired_distance, cell_side(r))
            )
            self._law = flocking_params(cfg)
            self._step_config = cfg
            self._seeds = np.full((self.n_robots, cfg.n_neighbors), -1, dtype=np.intp)
        if self._grid:
            return self._advance_cells(state)
        # Fault-free all-pairs step: graph, observations and rewards in one compiled call (the
        # same bits as _update + _observations_rewards).
        idx, geo, pos, vel, obs, rew = kernels_observations.flocking_step(
            state,
            self._state,
            self._step_params,
            cfg.n_neighbors,
            self._obs_low,
            self._obs_high,
            self._seeds,
        )
        for arr in (idx, geo, pos, vel):
            arr.setflags(write=False)
        i, j, key = idx
        dx, dy, d2, dist, sdist, w = geo
        pairs = Pairs(i, j, key, dx, dy, d2, dist)
        self._nominal = (pairs, w, sdist)
        self._pos_vel = (pos, vel)
        self._faults.forget_drops()
        self._geom = Geometry(pos, vel, pairs, w, sdist, packed=(idx, geo))
        return self._obs_dict(obs), rew

    def _advance_cells(
        self, state: NDArray[np.float64]
    ) -> tuple[dict[str, NDArray[np.float32]], NDArray[np.float64]]:
        """Fault-free cell-list step: observations, rewards and the scripted policy's actions
        in one compiled call (the same bits as the edge-list kernels); the graph is built
        only when something reads it (the ground truth, a custom policy)."""
        cfg = self._config
        pos, vel, obs, rew, act = kernels_cells.flocking_cell_step(
            state,
            self._state,
            self._step_params,
            self._law,
            cfg.max_accel,
            cfg.n_neighbors,
            self._obs_low,
            self._obs_high,
            self._seeds,
        )
        for arr in (pos, vel, act):
            arr.setflags(write=False)
        graph = functools.cache(functools.partial(_graph, pos, cfg, grid=True))
        self._nominal = lambda: graph()[:3]  # built on first use (GroundTruth._nominal_edges)
        self._pos_vel = (pos, vel)
        self._faults.forget_drops()
        self._geom = LazyGeometry(pos, vel, graph, scripted=act)
        return self._obs_dict(obs), rew

    def _obs_dict(self, obs: NDArray[np.float32]) -> dict[str, NDArray[np.float32]]:
        agents = self.agents
        if agents == self.possible_agents:  # always, unless the caller edited env.agents
            out: dict[str, NDArray[np.float32]] = self._keys.copy()
            out.update(zip(agents, obs, strict=True))
            return out
        return dict(zip(agents, obs, strict=False))

    @property
    def _grid(self) -> bool:
        """Whether the neighbour search uses the spatial index (cell list): large teams."""
        return self.n_robots > self._config.spatial_index_threshold

    @override
    def _observations_rewards(
        self, geom: Geometry
    ) -> tuple[dict[str, NDArray[np.float32]], NDArray[np.float64]]:
        # Observations and rewards from one compiled pass over the edges (the same values as
        # _observations and _rewards: positions are reported against the origin here).
        e, cfg = geom.edges, self._config
        obs, rew = kernels_observations.flocking_observations(
            self._state,
            geom.vel,
            e.i,
            e.j,
            e.dist,
            geom.edge_weight,
            cfg.n_neighbors,
            self._obs_low,
            self._obs_high,
            cfg.desired_distance,
        )
        return dict(zip(self.agents, obs, strict=False)), rew

    @override
    def _rewards(self, geom: Geometry) -> NDArray[np.float64]:
        # Σ_j a_ij ((‖q_ij‖ − d)² + ‖p_j − p_i‖²) / Σ_j a_ij, summed per robot over its edges.
        e = geom.edges
        d = self._config.desired_distance
        return kernels_observations.flocking_rewards(
            geom.vel, e.i, e.j, e.dist, geom.edge_weight, d
        )


def _graph(pos: NDArray[np.float64], cfg: FlockingConfig, *, grid: bool) -> Graph:
    """The nominal graph at (n, 2) ``pos``: canonical pairs, weights, σ-norms and the packed
    (3, E) / (6, E) rows, in one compiled pass (all pairs, or the cell list: the same bits)."""
    eps, r = cfg.epsilon, cfg.comm_radius
    # σ-norms from the squared lengths (shared with the controller) and bump weights.
    inv_r_sigma = eps / (math.sqrt(1.0 + eps * r * r) - 1.0)
    x, y = pos[:, 0].copy(), pos[:, 1].copy()
    if grid:
        idx, geo = kernels_grid.flocking_grid_graph(
            x, y, r * r, eps, inv_r_sigma, cfg.h, cell_side(r)
        )
    else:
        idx, geo = kernels.flocking_graph(x, y, r * r, eps, inv_r_sigma, cfg.h)
    idx.flags.writeable = geo.flags.writeable = False
    i, j, key = idx
    dx, dy, d2, dist, sdist, w = geo
    return Pairs(i, j, key, dx, dy, d2, dist), w, sdist, (idx, geo)
