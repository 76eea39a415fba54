"""Scripted policies: ``policy(env) -> {agent: action}`` for the live agents.

Each policy evaluates its control law from :mod:`envs.controllers` on the env's current
:class:`envs.base.Geometry`; the laws only use entries of the communication graph, so every robot
acts on what it and its graph neighbours know. Actions are clipped to the action Box.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from envs import kernels_actions
from envs.config import FlockingConfig
from envs.controllers import (
    flocking_actions_edges,
    flocking_params,
    formation_control_edges,
)
from envs.flocking import FlockingEnv
from envs.formation import FormationEnv

__all__ = ["FlockingPolicy", "FormationPolicy"]


def _unwrap(env: Any, cls: type) -> Any:
    base = getattr(env, "unwrapped", env)
    if not isinstance(base, cls):
        raise TypeError(f"expected a {cls.__name__} (or a wrapper of one), got {type(base)!r}")
    return base


class FlockingPolicy:
    """The Olfati-Saber flocking controller with the env's :class:`envs.FlockingConfig`."""

    def __init__(self) -> None:
        self._config: FlockingConfig | None = None
        self._params = np.zeros(8)

    def __call__(self, env: Any) -> dict[str, NDArray[np.float32]]:
        """Compute every live robot's acceleration.

        Args:
            env: A :class:`envs.FlockingEnv` or a wrapper of one, after ``reset``.

        Returns:
            ``{agent: (2,) float32 acceleration}`` in m/s².
        """
        base: FlockingEnv = _unwrap(env, FlockingEnv)
        cfg = base.config
        if cfg is not self._config:  # the gains of this episode's config, computed once
            self._config, self._params = cfg, flocking_params(cfg)
        # The law and the clip in one compiled call: the same float32 rows as
        # base.actions_from_array(flocking_control_edges(base.geometry, cfg)).
        geom = base.geometry
        if geom.scripted is not None:  # the fused cell-list step computed them: the same rows
            return base.pack_actions(geom.scripted.copy())
        if geom.packed is not None:  # the fused step's packed edge arrays: fewer arguments
            arr = kernels_actions.flocking_step_actions(
                geom.pos, geom.vel, *geom.packed, self._params, cfg.max_accel
            )
        else:
            arr = flocking_actions_edges(geom, cfg, self._params)
        return base.pack_actions(arr)


class FormationPolicy:
    """The consensus formation controller on the env's Erdős–Rényi graph."""

    def __call__(self, env: Any) -> dict[str, NDArray[np.float32]]:
        """Compute every live robot's acceleration.

        Args:
            env: A :class:`envs.FormationEnv` or a wrapper of one, after ``reset``.

        Returns:
            ``{agent: (2,) float32 acceleration}`` in m/s².
        """
        base: FormationEnv = _unwrap(env, FormationEnv)
        accel = formation_control_edges(base.geometry, base.formation_targets(), base.config)
        return base.actions_from_array(accel)
