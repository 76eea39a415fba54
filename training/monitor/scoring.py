"""How well a monitored episode's alarms caught its scheduled outages."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from training.monitor.links import F64

__all__ = ["MonitorResult", "detection_metrics"]


@dataclass
class MonitorResult:
    """A monitored episode: per-window alarms and the outages that were scheduled.

    Attributes:
        links: (E, 2) nominal links.
        window_ends: (W,) env step of each monitored window's last state.
        active: (W, E) bool alarm state after each window (calibration windows all False).
        outages: Scheduled ``(i, j, start_step, end_step)`` with ``i < j``.
        window: Window length d, env steps.
        baseline_windows: Calibration windows at the start (not scored).
        weights: (W, E) identified weights.
    """

    links: NDArray[np.intp]
    window_ends: NDArray[np.intp]
    active: NDArray[np.bool_]
    outages: list[tuple[int, int, int, int]]
    window: int
    baseline_windows: int
    weights: F64 = field(default_factory=lambda: np.zeros((0, 0)))


def detection_metrics(result: MonitorResult, *, within: int = 3) -> dict[str, float]:
    """Recall, false alarms and delay of a monitored episode.

    A window "covers" an outage ``[start, end)`` once its last state is after ``start``; the
    delay of an outage is the number of covering windows up to its first alarm (1 = the first
    window that saw it). Recall: fraction of outages alarmed with delay <= ``within``.
    False-alarm rate: fraction of scored (healthy link, window) pairs alarmed, where healthy
    means no outage of that link overlaps the window or precedes it (recovery is not scored).

    Returns:
        ``recall``, ``false_alarm_rate``, ``false_alarm_links`` (fraction of never-faulted links
        with any alarm), ``delay_median``, ``delay_p90`` (windows; NaN without detections),
        ``outages`` and ``healthy_pairs``.
    """
    ends, act, b = result.window_ends, result.active, result.baseline_windows
    key = {(int(i), int(j)): e for e, (i, j) in enumerate(result.links)}
    first_start = np.full(len(key), np.iinfo(np.intp).max)
    delays = []
    for i, j, start, _end in result.outages:
        e = key[(i, j)]
        first_start[e] = min(first_start[e], start)
        cover = np.flatnonzero(ends > start)
        hits = np.flatnonzero(act[cover, e])
        delays.append(float(hits[0] + 1) if hits.size else np.inf)
    scored = np.arange(len(ends))[:, None] >= b
    healthy = scored & (ends[:, None] <= first_start[None, :])
    never = first_start == np.iinfo(np.intp).max
    found = np.array([d for d in delays if np.isfinite(d)])
    return {
        "recall": float(np.mean([d <= within for d in delays])) if delays else float("nan"),
        "false_alarm_rate": float(act[healthy].mean()) if healthy.any() else float("nan"),
        "false_alarm_links": float(act[b:, never].any(axis=0).mean()) if never.any() else 0.0,
        "delay_median": float(np.median(found)) if found.size else float("nan"),
        "delay_p90": float(np.percentile(found, 90)) if found.size else float("nan"),
        "outages": float(len(delays)),
        "healthy_pairs": float(healthy.sum()),
    }
