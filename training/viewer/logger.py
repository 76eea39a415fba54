"""Stream a swarmgraph run to Rerun: robots, true vs. identified graphs, heat-maps, metrics.

Every ``log_*`` call is guarded: if Rerun raises (a dead viewer, a broken sink, bad data), one
``RuntimeWarning`` is emitted and the logger turns into a no-op, so logging never stops
training. What each entity holds is built in :mod:`training.viewer.entities`.
"""

from __future__ import annotations

import collections
import functools
import json
import pathlib
import subprocess
import warnings
from collections.abc import Callable
from types import TracebackType
from typing import Any, Concatenate, ParamSpec, TypeVar

import numpy as np
import rerun as rr

from training.viewer.blueprint import ALARM_COLOR, HEALTHY_COLOR, make_blueprint
from training.viewer.entities import adjacency_entities, world_entities
from training.viewer.sinks import (
    SinkUnavailable,
    check_spec,
    close_stream,
    open_sink,
    stop_server,
)

__all__ = ["NullLogger", "RerunLogger"]

_P = ParamSpec("_P")
_LoggerT = TypeVar("_LoggerT", bound="RerunLogger")

_FLUSH_TIMEOUT_S = 5.0


def _guarded(
    method: Callable[Concatenate[_LoggerT, _P], None],
) -> Callable[Concatenate[_LoggerT, _P], None]:
    """Make a logging method a no-op once disabled and turn its errors into one warning."""

    @functools.wraps(method)
    def wrapper(self: _LoggerT, *args: _P.args, **kwargs: _P.kwargs) -> None:
        if self._disabled:
            return
        try:
            method(self, *args, **kwargs)
        except Exception as exc:  # logging must never stop training
            self._disable(f"{type(exc).__name__}: {exc}")

    return wrapper


class RerunLogger:
    """Logs a run to an injected ``rr.RecordingStream`` (never Rerun's global stream).

    Entities: ``world/robots``, ``world/trails``, ``world/edges/{true,identified}``,
    ``graph/identified``, ``adjacency/{true,identified,error}``, ``metrics/<group>/<name>``
    and ``config``; time lines ``step`` (sequence) and ``sim_time`` (duration, seconds).

    Args:
        rec: The stream to log to, with its sink already set.
        trail_length: Number of past positions drawn per robot in ``world/trails``.
        edge_threshold: Pairs with weight above this are drawn as edges.
    """

    def __init__(
        self, rec: rr.RecordingStream, *, trail_length: int = 20, edge_threshold: float = 0.05
    ) -> None:
        if trail_length < 1:
            raise ValueError(f"trail_length must be >= 1, got {trail_length}")
        self.rec: rr.RecordingStream | None = rec
        self.trail_length = trail_length
        self.edge_threshold = float(edge_threshold)
        self.path: pathlib.Path | None = None
        """The .rrd file written by a ``save`` sink, else None."""
        self.viewer_url: str | None = None
        """The web viewer's address for a ``serve`` sink, else None."""
        self._disabled = False
        self._server: subprocess.Popen[bytes] | None = None
        self._trail: collections.deque[np.ndarray] = collections.deque(maxlen=trail_length)
        self._ids = np.empty(0, dtype=str)
        self._styled: set[str] = set()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_spec(
        cls,
        spec: str,
        *,
        run_dir: pathlib.Path,
        recording_id: str,
        application_id: str = "swarmgraph",
        **kw: Any,
    ) -> RerunLogger:
        """Build a logger from a command-line sink spec.

        Args:
            spec: ``"save"`` (``run_dir/recording.rrd``), ``"save:PATH"``, ``"serve"`` or
                ``"serve:GRPC_PORT"`` (gRPC server + web viewer on 127.0.0.1 only),
                ``"connect:URL"`` (a running viewer, e.g. ``rerun+http://127.0.0.1:9876/proxy``)
                or ``"none"``.
            run_dir: Directory of the run; holds the default recording file.
            recording_id: Id shared by every stream of the run.
            application_id: Rerun application id.
            **kw: Passed on to the constructor (``trail_length``, ``edge_threshold``).

        Returns:
            The logger. For ``"none"`` a :class:`NullLogger`; also one, with a single
            ``RuntimeWarning``, when ``connect`` finds nothing listening or ``serve`` fails.

        Raises:
            ValueError: If ``spec`` is not one of :data:`VALID_SPECS`.
        """
        if check_spec(spec)[0] == "none":
            return NullLogger(**kw)
        try:
            sink = open_sink(spec, run_dir=run_dir, recording_id=recording_id,
                             application_id=application_id, blueprint=make_blueprint())  # fmt: skip
        except SinkUnavailable as exc:  # a missing viewer must not stop training
            _warn(str(exc), stacklevel=3)
            return NullLogger(**kw)
        logger = cls(sink.rec, **kw)
        logger._server, logger.path, logger.viewer_url = sink.server, sink.path, sink.viewer_url
        return logger

    # ------------------------------------------------------------------ logging
    @_guarded
    def log_config(self, config: dict[str, Any]) -> None:
        """Log the run configuration as a static markdown document at ``config``."""
        text = "# Run configuration\n\n```json\n" + json.dumps(config, indent=2, default=str)
        self._rec().log(
            "config", rr.TextDocument(text + "\n```", media_type="text/markdown"), static=True
        )

    @_guarded
    def log_step(
        self,
        *,
        step: int,
        sim_time: float,
        positions: np.ndarray,
        true_adj: np.ndarray,
        pred_adj: np.ndarray,
    ) -> None:
        """Log one simulation step.

        Args:
            step: Value of the ``step`` time line.
            sim_time: Simulated time in seconds (``sim_time`` time line).
            positions: ``(n, 2)`` robot positions in metres.
            true_adj: ``(n, n)`` symmetric weighted ground-truth adjacency.
            pred_adj: ``(n, n)`` symmetric weighted identified adjacency.
        """
        rec = self._rec()
        pos = np.asarray(positions, dtype=np.float32)
        true_a = np.asarray(true_adj, dtype=np.float32)
        pred_a = np.asarray(pred_adj, dtype=np.float32)
        n = pos.shape[0]
        if pos.shape != (n, 2) or true_a.shape != (n, n) or pred_a.shape != (n, n):
            raise ValueError(
                f"shape mismatch: positions {pos.shape}, true_adj {true_a.shape}, "
                f"pred_adj {pred_a.shape}"
            )
        if n != self._ids.shape[0]:  # new episode with another team size
            self._ids = np.array([f"robot_{i}" for i in range(n)])
            self._trail.clear()
        self._trail.append(pos)
        rec.set_time("step", sequence=int(step))
        rec.set_time("sim_time", duration=float(sim_time))

        trails = np.stack(self._trail, axis=1)  # (n, T, 2)
        for path, archetypes in world_entities(pos, trails, self._ids, true_a, pred_a,
                                               self.edge_threshold):  # fmt: skip
            rec.log(path, *archetypes)
        for path, tensor in adjacency_entities(true_a, pred_a):
            rec.log(path, tensor)

    @_guarded
    def log_scalars(self, step: int, values: dict[str, float], *, group: str = "train") -> None:
        """Log scalars at ``metrics/<group>/<name>`` on the ``step`` time line.

        Each series is styled once (static ``rr.SeriesLines``) the first time it appears.
        """
        rec = self._rec()
        rec.set_time("step", sequence=int(step))
        for name, value in values.items():
            path = f"metrics/{group}/{name}"
            if path not in self._styled:
                rec.log(path, rr.SeriesLines(names=f"{group}/{name}", widths=2.0), static=True)
                self._styled.add(path)
            rec.log(path, rr.Scalars(float(value)))

    @_guarded
    def log_alarms(self, window: int, positions: np.ndarray, links: Any, active: Any) -> None:
        """Log a link monitor's nominal links as ``world/edges/{healthy,alarms}`` (green, red).

        On the timeline already set by :meth:`log_step`, plus a ``window`` sequence.

        Args:
            window: Window index (``window`` timeline).
            positions: (n, 2) robot positions, m.
            links: (E, 2) nominal links.
            active: (E,) bool, which links are alarmed.
        """
        rec = self._rec()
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

    # ------------------------------------------------------------------ teardown
    def close(self) -> None:
        """Flush and disconnect the stream; stop the ``serve`` server. Safe to call twice.

        Bounded in time (:func:`training.viewer.sinks.close_stream`): a viewer that stopped
        answering costs one warning and the stream's tail, never a hung exit.
        """
        rec, self.rec = self.rec, None
        server, self._server = self._server, None
        if rec is not None:
            failed = close_stream(rec, server, timeout_s=_FLUSH_TIMEOUT_S,
                                  bounded=self.path is None)  # fmt: skip  # a file: to the end
            if failed is not None:
                self._disable(failed)
        elif server is not None:
            stop_server(server)
        self._disabled = True

    def __enter__(self: _LoggerT) -> _LoggerT:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _rec(self) -> rr.RecordingStream:
        if self.rec is None:
            raise RuntimeError("logger is closed")
        return self.rec

    def _disable(self, reason: str) -> None:
        if not self._disabled:
            self._disabled = True
            _warn(reason, stacklevel=4)


class NullLogger(RerunLogger):
    """A logger whose methods do nothing (sink spec ``"none"``)."""

    def __init__(self, *, trail_length: int = 20, edge_threshold: float = 0.05) -> None:
        self.rec = None
        self.path = self.viewer_url = None
        self.trail_length = trail_length
        self.edge_threshold = edge_threshold
        self._disabled = True
        self._server = None

    def close(self) -> None:
        """Nothing to close."""


def _warn(reason: str, stacklevel: int) -> None:
    warnings.warn(
        f"rerun logging failed: {reason}; continuing without the viewer",
        RuntimeWarning,
        stacklevel=stacklevel,
    )
