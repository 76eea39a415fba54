"""Link-failure monitor: identify the graph window by window and alarm on collapsed links.

:class:`LinkMonitor` compares each nominal link's identified weight with its baseline (learned
over the first, healthy windows) and raises an alarm once the ratio stays below
``collapse_ratio`` for ``confirm_windows`` consecutive windows. Any identifier
``(n, d, s) window -> (n, n) weighted adjacency`` plugs in: :class:`NominalLeastSquares`
(physics-informed, restricted to the nominal links) or :func:`learned_identifier` (a
:class:`identifier.GraphIdentifier` checkpoint). :func:`run_monitor` drives a
:class:`envs.FormationEnv` with scheduled outages, :func:`detection_metrics` scores it and
:func:`log_alarms` streams the alarms to Rerun as coloured edges (docs/reliability.md).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import rerun as rr
from numpy.typing import NDArray

from .config import MonitorConfig

__all__ = [
    "Alarms",
    "Episode",
    "Identify",
    "LinkMonitor",
    "MonitorResult",
    "NominalLeastSquares",
    "detection_metrics",
    "learned_identifier",
    "log_alarms",
    "nominal_links",
]

F64 = NDArray[np.float64]
Identify = Callable[[F64], F64]
"""An identifier: (n, d, s) window of states -> (n, n) weighted adjacency."""
Pair = tuple[int, int]
ALARM_COLOR = np.array([230, 30, 30, 255], dtype=np.uint8)
HEALTHY_COLOR = np.array([120, 200, 120, 120], dtype=np.uint8)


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


class NominalLeastSquares:
    """Per-link coupling of the consensus law, by least squares on the nominal links only.

    Model (one coupling ``w_ij`` per nominal link, gains shared by the robots, centred per robot
    so the formation slots drop out): ``a_i(t) = Σ_{j∈N(i)} w_ij (q_j − q_i)(t) − k_q q_i(t) −
    k_v v_i(t) + b_i + noise`` with accelerations from velocity differences (``s >= 4``) or
    second differences of positions (``s == 2``). An outage removes the term from the controller,
    so its ``w_ij`` collapses toward 0. Healthy links estimate ``k_p a_ij`` (1/s²).

    Args:
        nominal_adj: (n, n) symmetric fault-free graph; its links are the unknowns.
        dt: Seconds per env step.
        ridge: Tikhonov weight, relative to the mean diagonal of the normal matrix.
    """

    def __init__(self, nominal_adj: Any, dt: float, *, ridge: float = 1e-6) -> None:
        if not dt > 0 or not ridge >= 0:
            raise ValueError(f"dt must be > 0 and ridge >= 0, got dt={dt!r}, ridge={ridge!r}")
        self.links = nominal_links(nominal_adj)
        self.n, self.dt, self.ridge = int(np.shape(nominal_adj)[0]), float(dt), float(ridge)
        e = self.links.shape[0]
        self._cols = [  # per robot: (neighbour ids, sign-free edge columns + shared gains)
            (np.r_[self.links[self.links[:, 0] == i, 1], self.links[self.links[:, 1] == i, 0]],
             np.r_[np.flatnonzero(self.links[:, 0] == i), np.flatnonzero(self.links[:, 1] == i),
                   e, e + 1])
            for i in range(self.n)
        ]  # fmt: skip

    def couplings(self, states: F64) -> F64:
        """(E,) estimated couplings of :attr:`links` (1/s²) from an (n, d, s) window."""
        x = np.asarray(states, dtype=np.float64)
        if x.ndim != 3 or x.shape[0] != self.n or x.shape[2] not in (2, 4) or x.shape[1] < 4:
            raise ValueError(f"states must be (n={self.n}, d >= 4, 2 or 4), got {x.shape}")
        q = x[..., :2]
        v = x[..., 2:4] if x.shape[2] == 4 else np.diff(q, axis=1) / self.dt
        acc = np.diff(v, axis=1) / self.dt  # (n, T, 2)
        t = acc.shape[1]
        q, v = q[:, :t], v[:, :t]
        q, v, acc = (a - a.mean(axis=1, keepdims=True) for a in (q, v, acc))
        p = self.links.shape[0] + 2
        gram, rhs = np.zeros((p, p)), np.zeros(p)
        for i, (nbrs, cols) in enumerate(self._cols):
            feats = np.concatenate([q[nbrs] - q[i], -q[i][None], -v[i][None]])  # (k, T, 2)
            f = feats.reshape(len(cols), 2 * t)
            gram[np.ix_(cols, cols)] += f @ f.T
            rhs[cols] += f @ acc[i].reshape(-1)
        gram[np.diag_indices(p)] += self.ridge * gram.diagonal().mean() + 1e-12
        return np.linalg.solve(gram, rhs)[:-2]

    def __call__(self, states: F64) -> F64:
        """(n, d, s) window -> (n, n) symmetric adjacency of the couplings (clipped at 0)."""
        w = np.clip(self.couplings(states), 0.0, None)
        adj = np.zeros((self.n, self.n))
        adj[self.links[:, 0], self.links[:, 1]] = adj[self.links[:, 1], self.links[:, 0]] = w
        return adj


def learned_identifier(checkpoint: str) -> Identify:
    """A :class:`identifier.GraphIdentifier` checkpoint as an ``Identify`` (positions only)."""
    import torch

    from identifier import GraphIdentifier

    model = GraphIdentifier.from_checkpoint(checkpoint).eval()
    s = model.config.state_dim

    def identify(states: F64) -> F64:
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(states)[..., :s], dtype=torch.float32)[None]
            return model(x)[0].double().numpy()

    return identify


@dataclass(frozen=True)
class Alarms:
    """What one :meth:`LinkMonitor.update` found; pairs are ``(i, j)`` with ``i < j``.

    Attributes:
        window: 1-based index of the window.
        active: Links alarmed after this window.
        raised: Links whose alarm started at this window.
        cleared: Links whose alarm ended at this window.
        weights: (E,) identified weight of every nominal link (identifier units).
        ratio: (E,) ``weights / baseline`` (NaN while calibrating).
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
    ) -> None:
        self.links = nominal_links(nominal_adj)
        if not (isinstance(collapse_ratio, int | float) and 0.0 < collapse_ratio < 1.0):
            raise ValueError(f"collapse_ratio must be in (0, 1), got {collapse_ratio!r}")
        for name, value in (("confirm_windows", confirm_windows), ("baseline_windows",
                                                                    baseline_windows)):  # fmt: skip
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        if baseline not in ("link", "population"):
            raise ValueError(f"baseline must be 'link' or 'population', got {baseline!r}")
        self.n = int(np.shape(nominal_adj)[0])
        self.identify, self.collapse_ratio = identify, float(collapse_ratio)
        self.confirm_windows, self.baseline_windows = confirm_windows, baseline_windows
        self.baseline_kind = baseline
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
        """Identify one (n, d, s) window and update the alarms."""
        adj = np.asarray(self.identify(window_states), dtype=np.float64)
        if adj.shape != (self.n, self.n):
            raise ValueError(f"identify must return ({self.n}, {self.n}), got shape {adj.shape}")
        i, j = self.links.T
        w = 0.5 * (adj[i, j] + adj[j, i])
        self.window += 1
        none: tuple[Pair, ...] = ()
        if self.baseline is None:
            self._history.append(w)
            if len(self._history) == self.baseline_windows:
                hist = np.stack(self._history)
                med = np.median(hist, axis=0) if self.baseline_kind == "link" else np.median(hist)
                self.baseline = np.broadcast_to(np.maximum(med, 1e-12), w.shape).copy()
            return Alarms(self.window, none, none, none, w, np.full_like(w, np.nan), True)
        ratio = w / self.baseline
        low = ratio < self.collapse_ratio
        self._low = np.where(low, self._low + 1, 0)
        self._high = np.where(low, 0, self._high + 1)
        raised = ~self.active & (self._low >= self.confirm_windows)
        cleared = self.active & (self._high >= self.confirm_windows)
        self.active = (self.active | raised) & ~cleared
        return Alarms(
            self.window, self._pairs(self.active), self._pairs(raised), self._pairs(cleared),
            w, ratio,
        )  # fmt: skip


def log_alarms(logger: Any, window: int, positions: F64, links: Any, active: Any) -> None:
    """Log the nominal links as ``world/edges/{healthy,alarms}`` (green, red) to a RerunLogger.

    Uses ``logger.rec`` on the timeline already set by ``logger.log_step`` (plus a ``window``
    sequence); a no-op for a closed or disabled logger, and any Rerun error disables it with
    one RuntimeWarning, as the logger's own methods do.

    Args:
        logger: A :class:`training.rerun_logger.RerunLogger` (or NullLogger).
        window: Window index (``window`` timeline).
        positions: (n, 2) robot positions, m.
        links: (E, 2) nominal links.
        active: (E,) bool, which links are alarmed.
    """
    rec = getattr(logger, "rec", None)
    if rec is None or getattr(logger, "_disabled", True):
        return
    try:
        pos = np.asarray(positions, dtype=np.float32)
        links, active = np.asarray(links, dtype=np.intp), np.asarray(active, dtype=bool)
        rec.set_time("window", sequence=int(window))
        for name, mask, color, radius in (
            ("alarms", active, ALARM_COLOR, 0.06),
            ("healthy", ~active, HEALTHY_COLOR, 0.02),
        ):
            segs = np.stack([pos[links[mask, 0]], pos[links[mask, 1]]], axis=1)
            strips = rr.LineStrips2D(segs, radii=radius, colors=color, draw_order=25.0)
            rec.log(f"world/edges/{name}", strips)
    except Exception as exc:  # logging must never stop monitoring
        logger._disabled = True
        warnings.warn(f"rerun logging failed: {exc}; continuing without the viewer", RuntimeWarning,
                      stacklevel=2)  # fmt: skip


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
        at the end of every window (the policy is the env's consensus controller)."""
        import envs

        cfg, policy = self.cfg, envs.FormationPolicy()
        for t in range(1, self.steps + 1):
            self.win.step(policy(self.env))
            if t >= cfg.burn_in + cfg.window and not (t - cfg.burn_in) % cfg.window:
                states, true_adj = self.win.window()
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
