"""The spaces of a swarm env: observation, action and state Boxes, and the observation bounds."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import gymnasium
import numpy as np
from numpy.typing import NDArray

from envs.config import SwarmConfig

__all__ = ["SLOT", "Spaces", "build_spaces"]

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
