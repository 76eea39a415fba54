"""A monitored FormationEnv episode: scheduled link outages, one identification per window.

:class:`MonitoredEpisode` runs the env through :class:`training.windows.EpisodeStream` (the one
road for windows) with seeded outages; :func:`run_monitor` feeds its windows to a
:class:`training.monitor.links.LinkMonitor` and returns what
:func:`training.monitor.scoring.detection_metrics` scores.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from training.monitor.config import MonitorConfig, check_monitor
from training.monitor.identifiers import NominalLeastSquares, learned_identifier
from training.monitor.links import F64, Alarms, Identify, LinkMonitor, nominal_links
from training.monitor.scoring import MonitorResult
from training.windows import Episode, EpisodeStream

__all__ = ["MonitoredEpisode", "draw_outages", "run_monitor"]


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


class MonitoredEpisode:
    """One :class:`envs.FormationEnv` episode with scheduled outages, window by window.

    Built from ``cfg`` (robots, p, slots, gains, seed, burn-in, window length and count);
    outages are drawn from the seed (``cfg.outage_fraction`` of the links, starting within the
    two windows after the baseline, lasting ``cfg.outage_windows`` windows) unless given.
    Windows hold formation errors ``q − c`` (m) and velocities (m/s), exactly what `swarmgraph
    evaluate`'s physical protocol feeds the identifiers in their position columns.

    Args:
        cfg: The run configuration.
        outages: Overrides the random schedule: ``(i, j, start_step, end_step)`` tuples.
    """

    def __init__(
        self, cfg: MonitorConfig, outages: Sequence[tuple[int, int, int, int]] | None = None
    ) -> None:
        check_monitor(cfg)
        self.cfg, self.steps = cfg, cfg.burn_in + cfg.windows * cfg.window
        kwargs = {"p": cfg.p, "formation_radius": cfg.formation_radius,
                  "stiffness": cfg.stiffness, "damping_gain": cfg.damping_gain}  # fmt: skip
        self._stream = EpisodeStream(
            "formation", Episode(cfg.n_robots, cfg.seed, {}, kwargs), length=cfg.window,
            max_cycles=self.steps, source="formation_errors", state_dims=(0, 1, 2, 3),
        )  # fmt: skip
        self.env = self._stream.env
        self.nominal = self.env.nominal_adjacency()
        """(n, n) fault-free graph."""
        self.links = nominal_links(self.nominal)
        if outages is None:
            rng = np.random.default_rng(np.random.SeedSequence(cfg.seed).spawn(1)[0])
            first = cfg.burn_in + cfg.baseline_windows * cfg.window
            span = (first, first + 2 * cfg.window - 1)
            duration = cfg.outage_windows * cfg.window
            outages = draw_outages(self.links, cfg.outage_fraction, span, duration, rng)
        self.outages: list[tuple[int, int, int, int]] = []
        """The schedule, ``(i, j, start_step, end_step)`` with ``i < j``."""
        for outage in outages:
            self.schedule(*outage)

    def schedule(self, i: int, j: int, start_step: int, end_step: int) -> None:
        """Add an outage of link (i, j) for env steps ``start_step <= t < end_step``."""
        self.env.schedule_outage(i, j, start_step, end_step)  # validates, naming a bad value
        self.outages.append((min(i, j), max(i, j), int(start_step), int(end_step)))

    def __iter__(self) -> Iterator[tuple[int, F64, F64, F64]]:
        """Yield ``(step, states (n, d, 4), window-mean true graph (n, n), positions (n, 2))``
        at the end of every window (the policy is the env's consensus controller)."""
        cfg = self.cfg
        ends = range(cfg.burn_in + cfg.window, self.steps + 1, cfg.window)
        for t, states, true_adj in self._stream.windows(ends):
            yield t, states, true_adj, self.env.joint_state()[:, :2]
        self._stream.close()

    def make_monitor(self, identify: Identify | None = None) -> LinkMonitor:
        """A :class:`LinkMonitor` of this episode's nominal graph with ``cfg``'s thresholds and
        identifier (``identify`` overrides it)."""
        cfg = self.cfg
        if identify is None:
            identify = (
                NominalLeastSquares(self.nominal, self.env.dt, ridge=cfg.ridge)
                if cfg.identifier == "least-squares"
                else learned_identifier(cfg.checkpoint, cfg.learned_output)
            )
        return LinkMonitor(
            self.nominal, identify=identify, collapse_ratio=cfg.collapse_ratio,
            confirm_windows=cfg.confirm_windows, baseline_windows=cfg.baseline_windows,
            baseline=cfg.baseline, smooth_windows=cfg.smooth_windows,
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
    """Run one :class:`MonitoredEpisode` as configured.

    Args:
        cfg: The run configuration (env, schedule, identifier, thresholds, seed).
        identify: Overrides ``cfg.identifier``.
        outages: Overrides the random schedule: ``(i, j, start_step, end_step)`` tuples.
        logger: A :class:`training.viewer.RerunLogger` to stream every window to (None: no
            logging).

    Returns:
        The per-window alarms and the schedule, for :func:`detection_metrics`.
    """
    episode = MonitoredEpisode(cfg, outages)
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
            logger.log_alarms(alarms.window, pos, links, monitor.active)
            counts = {"active": len(alarms.active), "raised": len(alarms.raised),
                      "cleared": len(alarms.cleared)}  # fmt: skip
            logger.log_scalars(t, counts, group="monitor")
    return episode.result(ends, history, active)
