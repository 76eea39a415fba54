"""What an env's ``step`` takes: action dicts, parsed and checked, and their packed form.

:class:`PackedActions` is the action dict whose rows are views of one (n, 2) float32 array it
carries (what ``env.actions_from_array``, the scripted policies and ``action_buffer`` return);
``step`` reads that array in one compiled pass. Any other dict is parsed agent by agent
(:func:`parse_actions`); both give the same bits.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from envs import kernels_actions

__all__ = [
    "PackedActions",
    "accelerations",
    "check_accel",
    "check_step",
    "clip_actions",
    "packed_accel",
    "parse_actions",
]

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
Units = Literal["accel", "fraction"]


class PackedActions(dict[str, F32]):
    """``{agent: (2,) float32 row}``, the rows views of one (n, 2) array: :attr:`array`.

    Editing a row in place edits the array (the actions stay what the array says); replacing,
    adding or removing an entry drops the array, and the dict is then parsed like any other.
    Copies and pickles are plain dicts.

    Args:
        agents: the agents, in the order of the array's rows.
        array: (n, 2) float32 C-contiguous actions.
        units: ``accel`` (m/s²) or ``fraction`` (of ``max_accel``: the action units of an env
            with ``normalize=True``).

    Attributes:
        array: the (n, 2) actions in agent order, or None once the dict was edited.
        units: the units of :attr:`array`.
    """

    __slots__ = ("array", "units")

    def __init__(self, agents: Sequence[str], array: F32, units: Units = "accel") -> None:
        if array.dtype != np.float32 or array.ndim != 2 or not array.flags.c_contiguous:
            raise ValueError(f"array must be a C-contiguous (n, 2) float32 array, got {array!r}")
        if units not in ("accel", "fraction"):
            raise ValueError(f"units must be 'accel' or 'fraction', got {units!r}")
        super().__init__(zip(agents, array, strict=False))  # the rows are views
        self.array: F32 | None = array if len(self) == len(array) else None
        self.units: Units = units

    def packed(self, agents: Sequence[str], units: Units) -> F32 | None:
        """:attr:`array` if it holds exactly ``agents``' actions, in order, in ``units``."""
        ok = self.array is not None and self.units == units and len(self) == len(agents)
        return self.array if ok and list(self) == list(agents) else None

    def _edited(self) -> None:
        self.array = None

    def __setitem__(self, key: str, value: F32) -> None:
        self._edited()
        super().__setitem__(key, value)

    def __delitem__(self, key: str) -> None:
        self._edited()
        super().__delitem__(key)

    def __ior__(self, other: Any) -> PackedActions:  # type: ignore[override,misc]
        self._edited()
        return super().__ior__(other)

    def update(self, *args: Any, **kwargs: Any) -> None:
        """``dict.update``; the dict is no longer packed."""
        self._edited()
        super().update(*args, **kwargs)

    def pop(self, *args: Any) -> Any:
        """``dict.pop``; the dict is no longer packed."""
        self._edited()
        return super().pop(*args)

    def popitem(self) -> tuple[str, F32]:
        """``dict.popitem``; the dict is no longer packed."""
        self._edited()
        return super().popitem()

    def setdefault(self, key: str, default: Any = None) -> Any:
        """``dict.setdefault``; the dict is no longer packed."""
        self._edited()
        return super().setdefault(key, default)

    def clear(self) -> None:
        """``dict.clear``; the dict is no longer packed."""
        self._edited()
        super().clear()

    def __reduce__(self) -> tuple[type, tuple[dict[str, F32]]]:
        return dict, (dict(self),)

    def __copy__(self) -> dict[str, F32]:
        return dict(self)


def clip_actions(accel: Any, max_accel: float) -> F32:
    """Accelerations (m/s²) clipped to ±``max_accel`` as float32 ((n, 2): one compiled pass)."""
    accel = np.asarray(accel, dtype=np.float64)
    if accel.ndim == 2 and accel.shape[1] == 2:
        return kernels_actions.clip_to_f32(np.ascontiguousarray(accel), max_accel)
    return np.maximum(np.minimum(accel, max_accel), -max_accel).astype(np.float32)


def packed_accel(actions: Mapping[str, Any], agents: Sequence[str]) -> F32 | None:
    """The (n, 2) float32 m/s² array of :class:`PackedActions` of every agent, in order, or
    None (any other dict)."""
    return actions.packed(agents, "accel") if isinstance(actions, PackedActions) else None


def accelerations(
    actions: Mapping[str, Any], agents: Sequence[str], index: Mapping[str, int], max_accel: float
) -> F64:
    """(n, 2) float64 m/s² clipped to ±``max_accel``: packed actions in one compiled pass, any
    other dict by :func:`parse_actions` (the same bits)."""
    packed = packed_accel(actions, agents)
    if packed is None:
        return parse_actions(actions, agents, index, max_accel)
    accel = np.empty((len(agents), 2))
    if kernels_actions.widen_finite_clip(packed, max_accel, accel):  # one compiled pass
        return accel
    return check_accel(accel, agents, max_accel)  # raises, naming the agent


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
