"""Link-failure alarms: compare each nominal link's identified weight with its baseline.

:class:`LinkMonitor` learns a baseline over the first, healthy windows and raises an alarm once
a link's ratio (its weight, or the mean of its last ``smooth_windows`` weights, over the
baseline) stays below ``collapse_ratio`` for ``confirm_windows`` consecutive windows. Any
identifier ``(n, d, s) window -> (n, n) weighted adjacency`` plugs in
(:mod:`training.monitor.identifiers`).
"""

from __future__ import annotations

import warnings
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from envs.numbers import is_integer, is_real

__all__ = ["F64", "Alarms", "Identify", "LinkMonitor", "Pair", "nominal_links"]

F64 = NDArray[np.float64]
Identify = Callable[[F64], F64]
"""An identifier: (n, d, s) window of states -> (n, n) weighted adjacency."""
Pair = tuple[int, int]


def nominal_links(nominal_adj: Any) -> NDArray[np.intp]:
    """(E, 2) links ``i < j`` of a nominal graph, row-major; ValueError naming a bad graph."""
    adj = np.asarray(nominal_adj, dtype=np.float64)
    if adj.ndim != 2 or adj.shape[0] != adj.shape[1] or adj.shape[0] < 2:
        raise ValueError(f"nominal_adj must be an (n, n) array with n >= 2, got shape {adj.shape}")
    if not np.isfinite(adj).all() or (adj < 0).any() or np.diag(adj).any():
        raise ValueError("nominal_adj must be finite, non-negative with a zero diagonal")
    if not np.allclose(adj, adj.T):
        bad = np.argwhere(~np.isclose(adj, adj.T))[0]
        raise ValueError(
            f"nominal_adj must be symmetric, got nominal_adj[{bad[0]}, {bad[1]}] = "
            f"{float(adj[bad[0], bad[1]])} != nominal_adj[{bad[1]}, {bad[0]}] = "
            f"{float(adj[bad[1], bad[0]])}"
        )
    links = np.argwhere(np.triu(adj, 1) > 0)
    if not links.size:
        raise ValueError("nominal_adj has no links to monitor")
    return links.astype(np.intp)


@dataclass(frozen=True)
class Alarms:
    """What one :meth:`LinkMonitor.update` found; pairs are ``(i, j)`` with ``i < j``.

    Attributes:
        window: 1-based index of the window.
        active: Links alarmed after this window.
        raised: Links whose alarm started at this window.
        cleared: Links whose alarm ended at this window.
        weights: (E,) identified weight of every nominal link (identifier units).
        ratio: (E,) the mean of the last ``smooth_windows`` weights over the baseline (NaN
            while calibrating).
        calibrating: True during the first ``baseline_windows`` windows (no alarms).
    """

    window: int
    active: tuple[Pair, ...]
    raised: tuple[Pair, ...]
    cleared: tuple[Pair, ...]
    weights: F64
    ratio: F64
    calibrating: bool = False


class LinkMonitor:
    """Alarm on nominal links whose identified weight collapses relative to their baseline.

    Args:
        nominal_adj: (n, n) symmetric, non-negative fault-free graph (its links are watched).
        identify: (n, d, s) window -> (n, n) weighted adjacency.
        collapse_ratio: A window is low when ``weight < collapse_ratio * baseline``; in (0, 1).
        confirm_windows: Consecutive low (high) windows that raise (clear) an alarm; >= 1.
        baseline_windows: First windows used as the healthy baseline (no alarms then); >= 1.
        baseline: ``"link"``: each link's median over the baseline windows; ``"population"``:
            the median over every nominal link and baseline window (homogeneous gains).
        smooth_windows: The weight compared with the baseline is the mean of the link's last
            ``smooth_windows`` identified weights (this window's included; a non-finite one
            counts as 0): evidence pooled over windows, for identifiers whose single-window
            weight is noisy; 1 (default): this window's alone.
    """

    def __init__(
        self,
        nominal_adj: Any,
        *,
        identify: Identify,
        collapse_ratio: float = 0.5,
        confirm_windows: int = 1,
        baseline_windows: int = 3,
        baseline: Literal["link", "population"] = "population",
        smooth_windows: int = 1,
    ) -> None:
        self.links = nominal_links(nominal_adj)
        if not (is_real(collapse_ratio) and 0.0 < collapse_ratio < 1.0):
            raise ValueError(f"collapse_ratio must be in (0, 1), got {collapse_ratio!r}")
        for name, value in (("confirm_windows", confirm_windows), ("baseline_windows",
                            baseline_windows), ("smooth_windows", smooth_windows)):  # fmt: skip
            if not is_integer(value) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        if baseline not in ("link", "population"):
            raise ValueError(f"baseline must be 'link' or 'population', got {baseline!r}")
        self.n = int(np.shape(nominal_adj)[0])
        self.identify, self.collapse_ratio = identify, float(collapse_ratio)
        self.confirm_windows, self.baseline_windows = int(confirm_windows), int(baseline_windows)
        self.baseline_kind = baseline
        self.smooth_windows = int(smooth_windows)
        self._recent: deque[F64] = deque(maxlen=self.smooth_windows)
        e = self.links.shape[0]
        self.baseline: F64 | None = None
        """(E,) baseline weights, set after the baseline windows."""
        self._history: list[F64] = []
        self._low, self._high = np.zeros(e, dtype=np.intp), np.zeros(e, dtype=np.intp)
        self.active = np.zeros(e, dtype=bool)
        """(E,) which links are alarmed now."""
        self.window = 0

    def _pairs(self, mask: NDArray[np.bool_]) -> tuple[Pair, ...]:
        return tuple((int(i), int(j)) for i, j in self.links[mask])

    def update(self, window_states: F64) -> Alarms:
        """Identify one (n, d, s) window and update the alarms.

        A link whose identified weight is not finite counts as collapsed (it cannot be
        vouched for), with a RuntimeWarning naming it; during the baseline windows it is an
        error, since no baseline can be learned from it.

        Raises:
            ValueError: ``identify`` returned another shape or a non-real array.
            FloatingPointError: a non-finite weight while calibrating the baseline.
        """
        raw = np.asarray(self.identify(window_states))
        if raw.shape != (self.n, self.n) or raw.dtype.kind not in "iuf":
            raise ValueError(
                f"identify must return a real ({self.n}, {self.n}) array, got shape "
                f"{raw.shape} dtype {raw.dtype}"
            )
        adj = raw.astype(np.float64)
        i, j = self.links.T
        w = 0.5 * (adj[i, j] + adj[j, i])
        self.window += 1
        none: tuple[Pair, ...] = ()
        broken = ~np.isfinite(w)
        if broken.any():
            where = self._pairs(broken)
            if self.baseline is None:
                raise FloatingPointError(
                    f"identify returned non-finite weights for links {list(where[:5])} in "
                    f"baseline window {self.window}; no baseline can be learned from them"
                )
            warnings.warn(
                f"identify returned non-finite weights for links {list(where[:5])} in window "
                f"{self.window}; they count as collapsed",
                RuntimeWarning,
                stacklevel=2,
            )
        self._recent.append(np.where(broken, 0.0, w))
        if self.baseline is None:
            self._history.append(w)
            if len(self._history) == self.baseline_windows:
                hist = np.stack(self._history)
                med = np.median(hist, axis=0) if self.baseline_kind == "link" else np.median(hist)
                self.baseline = np.broadcast_to(np.maximum(med, 1e-12), w.shape).copy()
            return Alarms(self.window, none, none, none, w, np.full_like(w, np.nan), True)
        ratio = np.mean(self._recent, axis=0) / self.baseline
        low = (ratio < self.collapse_ratio) | broken
        self._low = np.where(low, self._low + 1, 0)
        self._high = np.where(low, 0, self._high + 1)
        raised = ~self.active & (self._low >= self.confirm_windows)
        cleared = self.active & (self._high >= self.confirm_windows)
        self.active = (self.active | raised) & ~cleared
        return Alarms(
            self.window, self._pairs(self.active), self._pairs(raised), self._pairs(cleared),
            w, ratio,
        )  # fmt: skip
