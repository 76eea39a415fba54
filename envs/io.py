"""What crosses the env boundary: spaces, action parsing and observation assembly (numpy)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import gymnasium
import numpy as np
from numpy.typing import NDArray

from envs import kernels_actions, kernels_observations
from envs.config import SwarmConfig
from envs.geometry import Geometry

__all__ = [
    "SLOT",
    "Spaces",
    "build_spaces",
    "check_accel",
    "check_step",
    "observations",
    "parse_actions",
]

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
SLOT = 5
"""Entries per neighbour slot: dx, dy (m), dvx, dvy (m/s), edge weight (0 = empty slot)."""


class Spaces(NamedTuple):
    """Observation/action/state spaces of a swarm env and the observation bounds."""

    observation: Mapping[str, gymnasium.spaces.Box]
    action: Mapping[str, gymnasium.spaces.Box]
    state: gymnasium.spaces.Box
    obs_low: F32
    obs_high: F32


def build_spaces(cfg: SwarmConfig, agents: Sequence[str]) -> Spaces:
    """Spaces for ``agents`` under ``cfg`` (one shared Box instance per agent and kind).

    Observation: ``4 + 5 K`` float32 entries (own x, y, vx, vy, then K neighbour slots);
    positions within ±2 arena sizes (m), velocities within ±``max_speed_obs`` (m/s), weights
    in [0, 1]. Action: ``(2,)`` accelerations within ±``max_accel`` (m/s²). State: ``(4 n,)``.
    """
    k = cfg.n_neighbors
    p_hi, v_hi = 2 * cfg.arena_size, cfg.max_speed_obs
    slot = [p_hi, p_hi, v_hi, v_hi, 1.0]
    high = np.array([p_hi, p_hi, v_hi, v_hi, *slot * k], dtype=np.float32)
    low = -high
    low[4 + SLOT - 1 :: SLOT] = 0.0  # weights are non-negative
    obs = {a: gymnasium.spaces.Box(low, high, dtype=np.float32) for a in agents}
    acc = cfg.max_accel
    act = {a: gymnasium.spaces.Box(-acc, acc, shape=(2,), dtype=np.float32) for a in agents}
    s_hi = np.tile(np.array([cfg.arena_size] * 2 + [v_hi] * 2, dtype=np.float32), len(agents))
    return Spaces(obs, act, gymnasium.spaces.Box(-s_hi, s_hi, dtype=np.float32), low, high)


def parse_actions(
    actions: Mapping[str, Any], agents: Sequence[str], index: Mapping[str, int], max_accel: float
) -> F64:
    """``{agent: (2,) acceleration}`` -> (n, 2) float64 in m/s², clipped to ±``max_accel``.

    Missing agents get zero acceleration. Raises ValueError for an unknown agent, a wrong
    shape or a non-finite value (naming the agent).
    """
    n = len(agents)
    accel = None
    if list(actions) == agents:  # fast path: one conversion for all robots
        try:
            accel = np.array(list(actions.values()))
        except (ValueError, TypeError):
            accel = None
        if accel is not None and accel.dtype.kind in _REAL_KINDS and accel.shape == (n, 2):
            accel = accel.astype(np.float64)
        else:
            accel = None  # the loop below names the offending agent
    if accel is None:
        accel = np.zeros((n, 2))
        for agent, action in actions.items():
            if agent not in index:
                raise ValueError(
                    f"unknown agent {agent!r} in actions; agents are robot_0 … robot_{n - 1}"
                )
            accel[index[agent]] = _action(agent, action)
    return check_accel(accel, agents, max_accel)


_REAL_KINDS = "iuf"
"""numpy dtype kinds an action may have: ints and floats (not bool, complex, str, object)."""


def _action(agent: str, action: Any) -> F64:
    """One agent's action as a (2,) float64, refusing non-real values rather than casting."""
    try:
        arr = np.asarray(action)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"action of {agent} must be a (2,) real array, got {action!r}") from exc
    if arr.dtype.kind not in _REAL_KINDS:
        raise ValueError(
            f"action of {agent} must hold real numbers (int or float), got {action!r} "
            f"(dtype {arr.dtype})"
        )
    if arr.shape != (2,):
        raise ValueError(f"action of {agent} must have shape (2,), got shape {arr.shape}")
    return arr.astype(np.float64)


def check_step(actions: object, agents: Sequence[str], cycles: int) -> None:
    """Refuse a ``step`` that cannot be meant: actions that are not a dict, or no live agent.

    Raises:
        TypeError: ``actions`` is not a mapping (an (n, 2) array needs
            ``env.actions_from_array`` first).
        RuntimeError: the episode is over (every agent was truncated); call ``reset()``.
    """
    if not isinstance(actions, Mapping):
        shape = f" of shape {np.shape(actions)}" if hasattr(actions, "shape") else ""
        raise TypeError(
            "actions must be a dict {agent: (2,) acceleration}, got "
            f"{type(actions).__name__}{shape}; turn an (n, 2) array into one with "
            "env.actions_from_array(accel)"
        )
    if not agents:
        raise RuntimeError(
            f"step() called after the episode ended (every agent was truncated at step "
            f"{cycles}); call reset() to start a new episode"
        )


def check_accel(accel: F64, agents: Sequence[str], max_accel: float) -> F64:
    """Raise ValueError (naming the agent) on a non-finite row; clip (n, 2) in place, return it."""
    # PettingZoo convention: clip to the action Box
    if kernels_actions.finite_clip(accel, max_accel):
        return accel
    i = int(np.argmax(~np.isfinite(accel).all(axis=1)))
    raise ValueError(f"action of {agents[i]} is not finite: {accel[i]}")


def observations(
    state: F64,
    targets: F64 | None,
    geom: Geometry,
    k: int,
    *,
    dense: bool,
    bounds: tuple[F32, F32],
) -> F32:
    """(n, 4 + 5 k) float32 observations, one row per robot, clipped to ``bounds``.

    Args:
        state: (n, 4) x, y (m), vx, vy (m/s).
        targets: (n, 2) references the positions are reported against (None: the origin).
        geom: The step's geometry (its edges are the communication graph).
        k: Neighbour slots per robot; the nearest graph neighbours fill them, nearest first.
        dense: Unused (the compiled K-nearest of :mod:`envs.kernels_observations` has one
            layout for the dense and the cell-list paths); kept for callers.
        bounds: (low, high), each (4 + 5 k,), float32.
    """
    if targets is None:
        own = state
    else:
        own = state.copy()
        own[:, :2] -= targets
    e = geom.edges  # one compiled pass: K-nearest per robot, slots, cast, clip to the Box
    return kernels_observations.observations(own, e.i, e.j, e.dist, geom.edge_weight, k, *bounds)
