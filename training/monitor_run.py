"""`swarmgraph monitor`: a FormationEnv episode with scheduled link outages, monitored and scored.

:class:`Episode` runs the env with seeded outages, :func:`run_monitor` feeds its windows to a
`training.monitor.LinkMonitor`, :func:`detection_metrics` scores the alarms (recall within a
few windows, false-alarm rate, delay) and :func:`main` is the CLI entry point.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .config import MonitorConfig
from .monitor import (
    F64,
    Alarms,
    Identify,
    LinkMonitor,
    NominalLeastSquares,
    learned_identifier,
    log_alarms,
    nominal_links,
)

__all__ = ["Episode", "MonitorResult", "detection_metrics", "main", "run_monitor"]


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


def draw_outages(
    links: NDArray[np.intp], fraction: float, starts: Sequence[int], duration: int,
    rng: np.random.Generator,
) -> list[tuple[int, int, int, int]]:  # fmt: skip
    """Outages of ``round(fraction * E)`` (>= 1) distinct links, start steps drawn uniformly
    from the integer range ``starts = (low, high)``, each lasting ``duration`` env steps."""
    if fraction <= 0:
        return []
    k = max(1, round(fraction * links.shape[0]))
    chosen = rng.choice(links.shape[0], size=k, replace=False)
    begin = rng.integers(starts[0], starts[1], size=k, endpoint=True)
    return [(int(links[e, 0]), int(links[e, 1]), int(s), int(s) + duration)
            for e, s in zip(np.sort(chosen), begin, strict=True)]  # fmt: skip


class Episode:
    """One :class:`envs.FormationEnv` episode with scheduled outages, window by window.

    Built from ``cfg`` (robots, p, slots, seed, burn-in, window length and count); outages are
    drawn from the seed (``cfg.outage_fraction`` of the links, starting within the two windows
    after the baseline, lasting ``cfg.outage_windows`` windows) unless given.

    Args:
        cfg: The run configuration.
        outages: Overrides the random schedule: ``(i, j, start_step, end_step)`` tuples.
    """

    def __init__(
        self, cfg: MonitorConfig, outages: Sequence[tuple[int, int, int, int]] | None = None
    ) -> None:
        import envs

        check_monitor(cfg)
        self.cfg, self.steps = cfg, cfg.burn_in + cfg.windows * cfg.window
        self.env = envs.FormationEnv(
            cfg.n_robots,
            p=cfg.p,
            max_cycles=self.steps,
            formation_radius=cfg.formation_radius,
            stiffness=cfg.stiffness,
            damping_gain=cfg.damping_gain,
        )
        self.win = envs.TrajectoryWindow(self.env, length=cfg.window, state_dims=(0, 1, 2, 3))
        self.win.reset(seed=cfg.seed)
        self.nominal = self.env.nominal_adjacency()
        """(n, n) fault-free graph."""
        self.links = nominal_links(self.nominal)
        if outages is None:
            rng = np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(1)[0])
            first = cfg.burn_in + cfg.baseline_windows * cfg.window
            span = (first, first + 2 * cfg.window - 1)
            duration = cfg.outage_windows * cfg.window
            outages = draw_outages(self.links, cfg.outage_fraction, span, duration, rng)
        self.outages = [(min(i, j), max(i, j), int(s), int(e)) for i, j, s, e in outages]
        """The schedule, ``(i, j, start_step, end_step)`` with ``i < j``."""
        for i, j, s, e in self.outages:
            self.env.schedule_outage(i, j, s, e)

    def __iter__(self) -> Iterator[tuple[int, F64, F64, F64]]:
        """Yield ``(step, states (n, d, 4), window-mean true graph (n, n), positions (n, 2))``
        at the end of every window (the policy is the env's consensus controller). The states'
        position columns are formation errors ``q − c``, exactly what `swarmgraph evaluate`'s
        physical protocol feeds the identifiers; columns 2–3 are velocities (m/s)."""
        import envs

        cfg, policy = self.cfg, envs.FormationPolicy()
        slots = self.env.formation_targets()[:, None, :]
        for t in range(1, self.steps + 1):
            self.win.step(policy(self.env))
            if t >= cfg.burn_in + cfg.window and not (t - cfg.burn_in) % cfg.window:
                states, true_adj = self.win.window()
                states[..., :2] -= slots
                yield t, states, true_adj, self.env.joint_state()[:, :2]
        self.env.close()

    def make_monitor(self, identify: Identify | None = None) -> LinkMonitor:
        """A :class:`LinkMonitor` of this episode's nominal graph with ``cfg``'s thresholds and
        identifier (``identify`` overrides it)."""
        cfg = self.cfg
        if identify is None:
            identify = (
                NominalLeastSquares(self.nominal, self.env.dt, ridge=cfg.ridge)
                if cfg.identifier == "least-squares"
                else learned_identifier(cfg.checkpoint)
            )
        return LinkMonitor(
            self.nominal, identify=identify, collapse_ratio=cfg.collapse_ratio,
            confirm_windows=cfg.confirm_windows, baseline_windows=cfg.baseline_windows,
            baseline=cfg.baseline,
        )  # fmt: skip

    def result(self, ends: list[int], history: list[Alarms], active: list[Any]) -> MonitorResult:
        """Pack the alarms of one monitor over this episode into a :class:`MonitorResult`."""
        return MonitorResult(
            self.links, np.asarray(ends, dtype=np.intp), np.stack(active), self.outages,
            self.cfg.window, self.cfg.baseline_windows, np.stack([a.weights for a in history]),
        )  # fmt: skip


def run_monitor(
    cfg: MonitorConfig,
    *,
    identify: Identify | None = None,
    outages: Sequence[tuple[int, int, int, int]] | None = None,
    logger: Any = None,
) -> MonitorResult:
    """Run one monitored :class:`Episode` as configured.

    Args:
        cfg: The run configuration (env, schedule, identifier, thresholds, seed).
        identify: Overrides ``cfg.identifier``.
        outages: Overrides the random schedule: ``(i, j, start_step, end_step)`` tuples.
        logger: A RerunLogger to stream every window to (None: no logging).

    Returns:
        The per-window alarms and the schedule, for :func:`detection_metrics`.
    """
    episode = Episode(cfg, outages)
    monitor, links = episode.make_monitor(identify), episode.links
    ends: list[int] = []
    history: list[Alarms] = []
    active: list[Any] = []
    for t, states, true_adj, pos in episode:
        alarms = monitor.update(states)
        ends.append(t)
        history.append(alarms)
        active.append(monitor.active.copy())
        if logger is not None:
            pred = np.zeros_like(episode.nominal)
            pred[links[:, 0], links[:, 1]] = pred[links[:, 1], links[:, 0]] = alarms.weights
            logger.log_step(step=t, sim_time=t * episode.env.dt, positions=pos,
                            true_adj=true_adj, pred_adj=pred)  # fmt: skip
            log_alarms(logger, alarms.window, pos, links, monitor.active)
            counts = {"active": len(alarms.active), "raised": len(alarms.raised),
                      "cleared": len(alarms.cleared)}  # fmt: skip
            logger.log_scalars(t, counts, group="monitor")
    return episode.result(ends, history, active)


def check_monitor(cfg: MonitorConfig) -> None:
    """Raise ValueError naming the first inconsistent field of ``cfg``."""
    need = cfg.baseline_windows + 2 + cfg.outage_windows
    if cfg.windows < need:
        raise ValueError(
            f"windows must be >= baseline_windows + 2 + outage_windows = {need}, got {cfg.windows}"
        )
    if not 0.0 <= cfg.outage_fraction <= 1.0:
        raise ValueError(f"outage_fraction must be in [0, 1], got {cfg.outage_fraction!r}")
    for name in ("window", "outage_windows", "n_robots"):
        if getattr(cfg, name) < (4 if name == "window" else 1):
            raise ValueError(f"{name} is too small, got {getattr(cfg, name)!r}")


def summary(result: MonitorResult, cfg: MonitorConfig) -> str:
    """The lines `swarmgraph monitor` prints: the schedule and the detection metrics."""
    m = detection_metrics(result, within=cfg.within)
    alarmed = result.active[-1].sum()
    return "\n".join([
        f"identifier: {cfg.identifier}, window {cfg.window} steps, {len(result.window_ends)} "
        f"windows, {result.links.shape[0]} nominal links, {len(result.outages)} outages",
        f"recall (within {cfg.within} windows): {m['recall']:.3f}",
        f"false-alarm rate: {m['false_alarm_rate']:.4f} of {int(m['healthy_pairs'])} healthy "
        f"(link, window) pairs; links with a false alarm: {m['false_alarm_links']:.3f}",
        f"delay (windows): median {m['delay_median']:.1f}, p90 {m['delay_p90']:.1f}",
        f"links alarmed at the end: {alarmed}",
    ])  # fmt: skip


def main(cfg: MonitorConfig) -> str:
    """`swarmgraph monitor`: run, stream to Rerun as configured, return the summary."""
    from pathlib import Path

    from .rerun_logger import RerunLogger

    logger = RerunLogger.from_spec(
        cfg.rerun, run_dir=Path(cfg.run_root) / cfg.run_name, recording_id=cfg.run_name
    )
    try:
        result = run_monitor(cfg, logger=logger)
    finally:
        logger.close()
    text = summary(result, cfg)
    if logger.path is not None:
        text += f"\nopen the recording: .venv/bin/rerun {logger.path}"
    return text
