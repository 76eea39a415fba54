"""Scripted policies: ``policy(env) -> {agent: action}`` for the live agents.

Each policy evaluates its control law from :mod:`envs.controllers` on the env's current
:class:`envs.base.Geometry`; the laws only use entries of the communication graph, so every robot
acts on what it and its graph neighbours know. Actions are clipped to the action Box.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from envs.controllers import flocking_control_edges, formation_control_edges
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

    def __call__(self, env: Any) -> dict[str, NDArray[np.float32]]:
        """Compute every live robot's acceleration.

        Args:
            env: A :class:`envs.FlockingEnv` or a wrapper of one, after ``reset``.

        Returns:
            ``{agent: (2,) float32 acceleration}`` in m/s².
        """
        base: FlockingEnv = _unwrap(env, FlockingEnv)
        accel = flocking_control_edges(base.geometry, base.config)
        return base.actions_from_array(accel)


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
