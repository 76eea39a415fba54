"""Communication-link faults: i.i.d. per-step link drops and scheduled outages.

Both act on the canonical edge list of the nominal graph (``i < j``); the surviving edges are the
degraded graph that the ground truth, the observations and the scripted policies all use.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["LinkFaults", "check_drop_prob"]

IdxArray = NDArray[np.intp]


def check_drop_prob(value: Any, name: str = "link_drop_prob") -> float:
    """Return ``value`` as a float in [0, 1]; raise ValueError naming ``name`` otherwise."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if not ok or not math.isfinite(float(value)) or not 0.0 <= float(value) <= 1.0:
        raise ValueError(f"{name} must be in [0, 1], got {value!r}")
    return float(value)


def _check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if not ok or value < low or (high is not None and value >= high):
        bound = f"an int in [{low}, {high})" if high is not None else f"an int >= {low}"
        raise ValueError(f"outage {name} must be {bound}, got {value!r}")
    return int(value)


class LinkFaults:
    """Scheduled outages of one env, plus the per-step drop draw.

    An outage ``(i, j, start_step, end_step)`` removes the link between robots i and j from the
    graph of every env step ``t`` (``t = 0`` at reset, +1 per ``step``) with
    ``start_step <= t < end_step``.

    Args:
        n: Number of robots.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self._key = np.zeros(0, dtype=np.intp)  # i * n + j with i < j
        self._start = np.zeros(0, dtype=np.intp)
        self._end = np.zeros(0, dtype=np.intp)
        self._drops: NDArray[np.bool_] | None = None  # this step's random drops (keep mask)

    def clear(self) -> None:
        """Remove every scheduled outage."""
        self.__init__(self.n)  # type: ignore[misc]

    def schedule(self, i: Any, j: Any, start_step: Any, end_step: Any) -> None:
        """Add one outage; raises ValueError naming the bad argument and its value."""
        n = self.n
        i, j = _check_int("i", i, 0, n), _check_int("j", j, 0, n)
        if i == j:
            raise ValueError(f"outage j must differ from i (no self-links), got i = j = {i}")
        start = _check_int("start_step", start_step, 0)
        end = _check_int("end_step", end_step, 0)
        if end < start:
            raise ValueError(f"outage end_step must be >= start_step = {start}, got {end}")
        key = min(i, j) * n + max(i, j)
        self._key = np.append(self._key, key)
        self._start = np.append(self._start, start)
        self._end = np.append(self._end, end)

    def set(self, outages: Iterable[Any]) -> None:
        """Replace the schedule by ``outages``, an iterable of ``(i, j, start, end)``."""
        self.clear()
        try:
            items = [tuple(item) for item in outages]
        except TypeError:
            raise ValueError(
                f"outages must be a sequence of (i, j, start_step, end_step), got {outages!r}"
            ) from None
        for item in items:
            if len(item) != 4:
                raise ValueError(f"outage must be (i, j, start_step, end_step), got {item!r}")
            self.schedule(*item)

    def down_keys(self, step: int) -> IdxArray:
        """(m,) keys ``i * n + j`` of the links under an outage at env step ``step``."""
        if not self._key.size:
            return self._key
        return self._key[(self._start <= step) & (step < self._end)]

    def keep_mask(
        self,
        i: IdxArray,
        j: IdxArray,
        step: int,
        drop_prob: float,
        rng: np.random.Generator,
    ) -> NDArray[np.bool_] | None:
        """Which nominal edges survive this step; None when all of them do.

        Draws one uniform per nominal edge from ``rng`` iff ``drop_prob > 0`` (so a fault-free
        configuration consumes no randomness).

        Args:
            i: (E,) first endpoints, j: (E,) second endpoints of the nominal edges (``i < j``).
            step: Env step index.
            drop_prob: Per-step, per-link drop probability.
            rng: The env's generator.

        Returns:
            (E,) bool mask, or None.
        """
        keep: NDArray[np.bool_] | None = None
        if drop_prob > 0:
            keep = np.asarray(rng.random(i.shape[0]) >= drop_prob, dtype=bool)
        down = self.down_keys(step)
        if down.size:
            up = ~np.isin(i * self.n + j, down)
            keep = up if keep is None else keep & up
        return keep

    def degrade(
        self, nominal: tuple[Any, Any, Any], step: int, drop_prob: float,
        rng: np.random.Generator, *, redraw: bool,
    ) -> tuple[Any, Any, Any]:  # fmt: skip
        """The nominal edges ``(pairs, (E,) weights, (E,) σ-norms or None)`` that survive env
        step ``step``.

        ``redraw`` draws this step's random drops (:meth:`keep_mask`) and keeps them; without
        it (the outages changed mid-step) the kept drops are applied with the new outages.
        """
        pairs, w, sdist = nominal
        i, j = pairs.i, pairs.j
        if redraw:
            self._drops = keep = self.keep_mask(i, j, step, drop_prob, rng)
        else:  # same random drops, new outage mask
            keep = self.keep_mask(i, j, step, 0.0, rng)
            if self._drops is not None:
                keep = self._drops if keep is None else keep & self._drops
        if keep is None:
            return pairs, w, sdist
        return pairs.select(keep), w[keep], None if sdist is None else sdist[keep]

    def forget_drops(self) -> None:
        """No random drops this step (a step that drew none)."""
        self._drops = None
