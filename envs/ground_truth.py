"""What the identifiers and :class:`envs.TrajectoryWindow` read of a swarm env: the graph and
the states, with and without communication faults; and the faults' schedule.

:class:`GroundTruth` is a mixin of :class:`envs.base.SwarmEnv`, which sets its state.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from envs.config import SwarmConfig
from envs.faults import LinkFaults
from envs.geometry import Geometry, edges_to_dense

__all__ = ["GroundTruth"]

F64 = NDArray[np.float64]


class GroundTruth:
    """The env's current step, read-only: config, time, geometry, graphs and states."""

    n_robots: int
    _config: SwarmConfig
    _cycles: int
    _geom: Geometry | None
    _nominal: Any
    _faults: LinkFaults
    _world: Any
    _state: F64

    def _build_geometry(self, *, redraw: bool) -> Geometry:
        raise NotImplementedError

    def _nominal_edges(self) -> Any:
        """This step's nominal edges ``(pairs, weights, σ-norms or None)``; a step may leave a
        builder in ``_nominal`` instead (the fused cell-list step), called here on first use."""
        assert self._nominal is not None
        if callable(self._nominal):
            self._nominal = self._nominal()
        return self._nominal

    @property
    def config(self) -> SwarmConfig:
        """The frozen config of the current episode (constructor config + reset options)."""
        return self._config

    @property
    def dt(self) -> float:
        """Seconds of simulated time per env step."""
        return self._config.dt

    @property
    def sim_time(self) -> float:
        """Seconds of simulated time since the last reset."""
        return self._cycles * self._config.dt

    @property
    def geometry(self) -> Geometry:
        """The current step's read-only :class:`Geometry` (raises before the first reset)."""
        if self._geom is None:
            raise RuntimeError("call reset() before reading the env state")
        return self._geom

    def adjacency(self) -> F64:
        """(n, n) float64 ground-truth weighted adjacency (a copy): symmetric, zero diagonal.

        This is the degraded graph: links down this step (:attr:`SwarmConfig.link_drop_prob`,
        scheduled outages) are zero, exactly as the observations and the policies see it.
        """
        return self.geometry.adj.copy()

    def nominal_adjacency(self) -> F64:
        """(n, n) float64 graph of this step without communication faults (a fresh array)."""
        self.geometry  # noqa: B018 - raises before reset
        pairs, w, _ = self._nominal_edges()
        return edges_to_dense(self.n_robots, pairs.i, pairs.j, w)

    def schedule_outage(self, i: int, j: int, start_step: int, end_step: int) -> None:
        """Take the link between robots i and j down for env steps ``start_step <= t < end_step``.

        ``t`` counts env steps since reset (0 at reset). Outages last until the next reset
        (which installs ``options["outages"]``); one that covers the current step applies at
        once. Raises ValueError naming a bad argument (index out of range, ``i == j``,
        negative step, ``end_step < start_step``).
        """
        self._faults.schedule(i, j, start_step, end_step)
        if self._world is not None and self._nominal is not None:
            self._geom = self._build_geometry(redraw=False)

    def joint_state(self) -> F64:
        """(n, 4) float64 copy of every robot's (x, y, vx, vy), in m and m/s."""
        self.geometry  # noqa: B018 - raises before reset
        return self._state.copy()
