"""``FormationEnv``: consensus formation on an Erdős–Rényi graph, driven by process noise."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import EzPickle
from numpy.typing import NDArray
from typing_extensions import override

from envs.base import Edges, Geometry, SwarmEnv
from envs.config import FormationConfig, make_config
from envs.graphs import erdos_renyi
from envs.neighbors import edge_distances, spawn_separated
from envs.scaling import NormalizedIO

__all__ = ["FormationEnv"]

F64 = NDArray[np.float64]


class FormationEnv(NormalizedIO, SwarmEnv):
    """Robots holding a formation over a fixed random communication graph.

    At every reset an Erdős–Rényi graph G(n, p) is drawn from ``self.np_random`` (or taken from
    ``reset(options={"adjacency": A})``; ``options={"p": p}`` changes p for one episode). It is the
    communication graph *and* the ground truth (:meth:`adjacency`, binary, constant over the
    episode unless communication faults take links down: ``link_drop_prob``, ``outages``, see
    :mod:`envs.base`). The robot count is fixed per instance.

    Each robot has a target slot ``c_i`` (all at the origin by default, as in the paper's model;
    on a circle of ``formation_radius`` otherwise). The scripted :class:`envs.FormationPolicy`
    is the consensus law ``u = −k_p (L + ε_a I)(q − c) − k_d p`` (graph neighbours only); with the
    env's Gaussian process noise (``process_noise_std``) the positions are an Ornstein–Uhlenbeck
    process around the formation, stationary covariance ∝ ``(L + ε_a I)⁻¹`` per axis.

    Observation: as :class:`envs.base.SwarmEnv`, with positions expressed as formation errors
    ``e_i = q_i − c_i`` (own) and ``e_j − e_i`` (neighbour slots). Reward of robot i:
    ``−‖e_i‖²`` (m²). :meth:`formation_error` is the mean ``‖e_i‖``.

    Example:
        >>> import envs
        >>> env = envs.FormationEnv(n_robots=6, p=0.5, max_cycles=5)
        >>> obs, infos = env.reset(seed=0)
        >>> obs, rewards, terms, truncs, infos = env.step(envs.FormationPolicy()(env))
        >>> bool((env.adjacency() == env.adjacency().T).all())
        True

    Version history:
        * v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {**SwarmEnv.metadata, "name": "formation_v0"}
    reset_options: ClassVar[tuple[str, ...]] = ("p", "adjacency", *SwarmEnv.reset_options)
    _config: FormationConfig
    _base_config: FormationConfig

    def __init__(
        self,
        n_robots: int = 20,
        *,
        p: float = 0.2,
        max_cycles: int = 150,
        render_mode: str | None = None,
        normalize: bool = False,
        **config_overrides: Any,
    ) -> None:
        EzPickle.__init__(
            self,
            n_robots,
            p=p,
            max_cycles=max_cycles,
            render_mode=render_mode,
            normalize=normalize,
            **config_overrides,
        )
        config = make_config(FormationConfig, {"p": p, **config_overrides})
        super().__init__(
            n_robots,
            max_cycles=max_cycles,
            render_mode=render_mode,
            config=config,
            normalize=normalize,
        )
        self._adj = np.zeros((n_robots, n_robots))
        self._given_adj: F64 | None = None
        self._edge_list: tuple[NDArray[np.intp], NDArray[np.intp], F64] = (
            np.zeros(0, dtype=np.intp),
            np.zeros(0, dtype=np.intp),
            np.zeros(0),
        )
        self._slots = self._make_slots()

    @property
    @override
    def config(self) -> FormationConfig:
        return self._config

    def formation_targets(self) -> F64:
        """(n, 2) float64 copy of the target slots c, in m."""
        return self._slots.copy()

    def formation_error(self) -> float:
        """Mean distance of the robots to their slots, in m."""
        err = self.geometry.pos - self._slots
        return float(np.sqrt((err * err).sum(axis=1)).mean())

    def _make_slots(self) -> F64:
        angle = 2 * np.pi * np.arange(self.n_robots) / self.n_robots
        ring = np.stack([np.cos(angle), np.sin(angle)], axis=1)
        return self._config.formation_radius * ring

    @override
    def _episode_config(self, options: Mapping[str, Any]) -> FormationConfig:
        self._given_adj = None
        if "adjacency" in options:
            self._given_adj = self._check_adjacency(options["adjacency"])
        if "p" not in options:
            return self._base_config
        try:
            return dataclasses.replace(self._base_config, p=options["p"])
        except ValueError as err:
            raise ValueError(f"invalid reset option: {err}") from None

    def _check_adjacency(self, value: Any) -> F64:
        n = self.n_robots
        try:
            adj = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"adjacency option must be an (n, n) array, got {value!r}") from None
        if adj.shape != (n, n):
            raise ValueError(f"adjacency option must have shape ({n}, {n}), got shape {adj.shape}")
        ok = bool(np.isfinite(adj).all() and (adj >= 0).all())
        ok = ok and np.array_equal(adj, adj.T) and not np.diag(adj).any()
        if not ok:
            raise ValueError(
                "adjacency option must be finite, non-negative, symmetric and have a zero "
                f"diagonal, got {adj!r}"
            )
        return adj

    @override
    def _on_reset(self) -> None:
        if self._given_adj is not None:
            self._adj = self._given_adj
        else:
            self._adj = erdos_renyi(self.n_robots, self._config.p, self.np_random)
        self._adj.flags.writeable = False
        i, j = np.nonzero(np.triu(self._adj, k=1))  # row-major: canonical (i, j) order
        self._edge_list = (i, j, self._adj[i, j])

    @override
    def _spawn(self) -> F64:
        cfg = self._config
        return spawn_separated(
            self.np_random, self.n_robots, cfg.spawn_size, 2.2 * cfg.robot_radius
        )

    @override
    def _edges(self, pos: F64) -> Edges:
        i, j, w = self._edge_list
        return edge_distances(pos, i, j), w, None

    @override
    def _targets(self) -> F64:
        return self._slots

    @override
    def _rewards(self, geom: Geometry) -> F64:
        err = geom.pos - self._slots
        return -(err * err).sum(axis=1)
