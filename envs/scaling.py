"""``normalize=True``: observations and actions of the swarm envs in [-1, 1].

:class:`NormalizedIO` sits before :class:`envs.base.SwarmEnv` in the task classes' bases and
changes only what crosses the API: with ``normalize=True`` an action is a fraction of
``max_accel`` per axis (``Box(-1, 1, (2,))``, clipped), and each observation entry is divided by
a fixed scale (:func:`observation_scale`) and clipped to [-1, 1] (``Box(-1, 1, (4 + 5 K,))``).
Physics, rewards, ``state()``, ``joint_state()`` and the ground truth stay in SI units. The
scripted policies and ``actions_from_array`` (which take m/s²) keep working: they return
actions in the env's action units. In ``render_mode="human"`` every reset and step also
renders (Gymnasium's convention).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from numpy.typing import NDArray

from envs.actions import PackedActions
from envs.config import SwarmConfig

__all__ = ["NormalizedIO", "observation_scale"]

F32 = NDArray[np.float32]


def observation_scale(cfg: SwarmConfig) -> F32:
    """(4 + 5 K,) float32 divisors mapping observation entries into [-1, 1] (then clipped).

    Own position: ``arena_size / 2`` (m; a robot inside the walls maps into [-1, 1]); own
    velocity and neighbour relative velocity: ``max_speed_obs`` (m/s, the raw Box bound);
    neighbour relative position: ``comm_radius`` where the task has one (flocking: every
    neighbour lies within it), else ``arena_size`` (m); edge weight: 1.
    """
    reach = float(getattr(cfg, "comm_radius", cfg.arena_size))
    v = cfg.max_speed_obs
    slot = [reach, reach, v, v, 1.0]
    return np.array([cfg.arena_size / 2] * 2 + [v] * 2 + slot * cfg.n_neighbors, np.float32)


class NormalizedIO:
    """Mixin: ``normalize=True`` I/O in [-1, 1] and human-mode auto-rendering (see module)."""

    normalize: bool
    render_mode: str | None
    possible_agents: list[str]
    agents: list[str]
    _base_config: SwarmConfig
    _obs_spaces: Mapping[str, gymnasium.spaces.Box]
    _act_spaces: Mapping[str, gymnasium.spaces.Box]

    def _build_spaces(self) -> None:
        super()._build_spaces()  # type: ignore[misc]
        if not self.normalize:
            return
        cfg = self._base_config
        self._inv_scale = (1.0 / observation_scale(cfg)).astype(np.float32)
        dim = self._inv_scale.shape
        obs = gymnasium.spaces.Box(-1.0, 1.0, dim, np.float32)
        act = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._obs_spaces = dict.fromkeys(self.possible_agents, obs)
        self._act_spaces = dict.fromkeys(self.possible_agents, act)
        self._accel_scale = np.float32(cfg.max_accel)

    def _scale_obs(self, obs: dict[str, F32]) -> dict[str, F32]:
        if not obs:
            return obs
        raw = np.array(list(obs.values()), dtype=np.float32)
        arr = np.clip(raw * self._inv_scale, -1.0, 1.0)
        return dict(zip(obs, arr, strict=True))

    def action_dict(self, rows: NDArray[np.floating[Any]]) -> dict[str, F32]:
        """``{agent: action}`` from (n, 2) actions in the action space's units (clipped).

        The batched fast path of :class:`envs.SwarmVectorEnv`: m/s² without ``normalize``,
        fractions of ``max_accel`` with it.
        """
        if not self.normalize:
            return self.actions_from_array(rows)  # type: ignore[attr-defined]
        arr = np.clip(np.asarray(rows, dtype=np.float32), -1.0, 1.0)
        return PackedActions(self.agents, np.ascontiguousarray(arr), "fraction")

    def action_buffer(self) -> tuple[F32, dict[str, F32]]:
        """A persistent (n, 2) float32 action array and the step dict of its row views.

        Write each step's actions (action space units) into the array and pass the same dict
        to ``step``: the batched fast path without per-step allocations (what
        :class:`envs.SwarmVectorEnv` does). Call after ``reset``. A dict whose entries were
        replaced stays correct, only slower.
        """
        buf = np.zeros((len(self.possible_agents), 2), np.float32)
        return buf, PackedActions(self.agents, buf, "fraction" if self.normalize else "accel")

    def pack_actions(self, accel: F32) -> dict[str, F32]:
        """The action dict of (n, 2) float32 m/s² inside the Box, in the env's action units."""
        if not self.normalize:
            return super().pack_actions(accel)  # type: ignore[misc]
        arr = (accel / self._accel_scale).astype(np.float32)
        return PackedActions(self.agents, arr, "fraction")

    def _physical(self, actions: Mapping[str, Any]) -> dict[str, Any]:
        """Normalised action dict -> the m/s² dict SwarmEnv.step takes (fast path if packed)."""
        packed = None
        if isinstance(actions, PackedActions):
            packed = actions.packed(self.possible_agents, "fraction")
        if packed is not None:  # one multiply, then SwarmEnv's compiled path
            raw = np.clip(packed, -1.0, 1.0) * self._accel_scale
            return super().pack_actions(raw.astype(np.float32))  # type: ignore[misc]
        out = {}
        for agent, value in actions.items():  # SwarmEnv.step validates shapes, NaN, names
            try:
                arr = np.asarray(value, dtype=np.float32)  # the Box dtype
            except (TypeError, ValueError):
                raise ValueError(f"action of {agent} must be numeric, got {value!r}") from None
            # float32 arithmetic, as on the fast path above: the same actions give the same bits
            out[agent] = np.clip(arr, -1.0, 1.0) * self._accel_scale
        return out

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        obs, infos = super().reset(seed=seed, options=options)  # type: ignore[misc]
        if self.render_mode == "human":
            self.render()  # type: ignore[attr-defined]
        return (self._scale_obs(obs) if self.normalize else obs), infos

    def step(self, actions: dict[str, Any]) -> Any:
        if self.normalize:
            actions = self._physical(actions)
        obs, rew, term, trunc, infos = super().step(actions)  # type: ignore[misc]
        if self.render_mode == "human":
            self.render()  # type: ignore[attr-defined]
        return (self._scale_obs(obs) if self.normalize else obs), rew, term, trunc, infos
