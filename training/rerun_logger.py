"""Stream a swarmgraph run to Rerun: robots, true vs. identified graphs, heat-maps, metrics.

This is the only module of the project that talks to Rerun. Every ``log_*`` call is
guarded: if Rerun raises (a dead viewer, a broken sink, bad data), one ``RuntimeWarning``
is emitted and the logger turns into a no-op, so logging never stops training.
"""

from __future__ import annotations

import collections
import functools
import importlib.util
import json
import os
import pathlib
import shutil
import socket
import subprocess
import sys
import time
import urllib.parse
import warnings
from collections.abc import Callable
from types import TracebackType
from typing import Any, Concatenate, ParamSpec, TypeVar

import numpy as np
import rerun as rr

from training.blueprint import (
    EDGE_STYLE,
    ROBOT_COLOR,
    TRAIL_COLOR,
    edge_colors,
    make_blueprint,
)

__all__ = ["VALID_SPECS", "NullLogger", "RerunLogger", "check_spec", "make_blueprint"]

VALID_SPECS = ("save", "save:PATH", "serve", "serve:GRPC_PORT", "connect:URL", "none")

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
        kind, arg = check_spec(spec)
        if kind == "none":
            return NullLogger(**kw)
        blueprint = make_blueprint()
        rec = rr.RecordingStream(application_id, recording_id=recording_id)
        server = path = viewer_url = None
        if kind == "save":
            path = pathlib.Path(arg) if arg else pathlib.Path(run_dir) / "recording.rrd"
            path.parent.mkdir(parents=True, exist_ok=True)
            rec.save(path, default_blueprint=blueprint)
        else:  # a viewer that is missing or fails to start must not stop training
            try:
                if kind == "connect":
                    if not _is_listening(arg):
                        raise ConnectionError(f"no viewer listening at {arg}")
                    rec.connect_grpc(arg, default_blueprint=blueprint)
                else:
                    server, grpc_url, viewer_url = _start_loopback_server(int(arg) if arg else None)
                    rec.connect_grpc(grpc_url, default_blueprint=blueprint)
                    print(f"Rerun web viewer: {viewer_url}  (gRPC {grpc_url}, loopback only)")
            except Exception as exc:
                if server is not None:
                    _stop(server)
                _warn(f"{type(exc).__name__}: {exc}", stacklevel=3)
                return NullLogger(**kw)
        logger = cls(rec, **kw)
        logger._server, logger.path, logger.viewer_url = server, path, viewer_url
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

        rec.log(
            "world/robots",
            rr.Points2D(pos, radii=0.15, labels=self._ids, colors=ROBOT_COLOR, draw_order=30.0),
        )
        trails = np.stack(self._trail, axis=1)  # (n, T, 2)
        rec.log(
            "world/trails", rr.LineStrips2D(trails, radii=0.02, colors=TRAIL_COLOR, draw_order=5.0)
        )
        rows, cols = np.triu_indices(n, k=1)
        for name, adj in (("true", true_a), ("identified", pred_a)):
            w = adj[rows, cols]
            keep = w > self.edge_threshold
            i, j, w = rows[keep], cols[keep], w[keep]
            segments = np.stack([pos[i], pos[j]], axis=1)  # (E, 2, 2)
            base, gain, order = EDGE_STYLE[name]
            strips = rr.LineStrips2D(
                segments, radii=base + gain * w, colors=edge_colors(name, w), draw_order=order
            )
            rec.log(f"world/edges/{name}", strips)
            if name == "identified":
                edges = np.stack([self._ids[i], self._ids[j]], axis=1).reshape(-1, 2)
                rec.log(
                    "graph/identified",
                    rr.GraphNodes(self._ids, labels=self._ids),
                    rr.GraphEdges(edges, graph_type="undirected"),
                )
        hi = float(max(true_a.max(initial=0.0), pred_a.max(initial=0.0), 1e-6))
        names = ["robot_i", "robot_j"]
        rec.log("adjacency/true", rr.Tensor(true_a, dim_names=names, value_range=(0.0, hi)))
        rec.log("adjacency/identified", rr.Tensor(pred_a, dim_names=names, value_range=(0.0, hi)))
        err = pred_a - true_a
        m = float(max(np.abs(err).max(initial=0.0), 1e-6))
        rec.log("adjacency/error", rr.Tensor(err, dim_names=names, value_range=(-m, m)))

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

    # ------------------------------------------------------------------ teardown
    def close(self) -> None:
        """Flush and disconnect the stream; stop the ``serve`` server. Safe to call twice."""
        rec, self.rec = self.rec, None
        if rec is not None:
            try:
                rec.flush(timeout_sec=_FLUSH_TIMEOUT_S)
                rec.disconnect()
            except Exception as exc:
                self._disable(f"{type(exc).__name__}: {exc}")
        self._disabled = True
        if self._server is not None:
            _stop(self._server)
            self._server = None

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


def check_spec(spec: object) -> tuple[str, str]:
    """Split a sink spec into (kind, argument); ValueError listing the valid forms.

    A ``serve`` port must be in 1..65535 (0 would pick a port nobody can be told about).
    """
    kind, _, arg = spec.partition(":") if isinstance(spec, str) else ("", "", "")
    ok = (kind == "none" and not arg) or kind == "save" or (kind == "connect" and bool(arg))
    ok = ok or (kind == "serve" and (not arg or (arg.isdigit() and 1 <= int(arg) <= 65535)))
    if not ok:
        raise ValueError(f"invalid Rerun sink spec {spec!r}; valid forms: {', '.join(VALID_SPECS)}")
    return kind, arg


def _warn(reason: str, stacklevel: int) -> None:
    warnings.warn(
        f"rerun logging failed: {reason}; continuing without the viewer",
        RuntimeWarning,
        stacklevel=stacklevel,
    )


def _host_port(url: str) -> tuple[str, int]:
    parsed = urllib.parse.urlsplit(url)
    if parsed.hostname is None:
        raise ValueError(f"cannot find host in Rerun URL {url!r}")
    return parsed.hostname, parsed.port or (443 if parsed.scheme.endswith("https") else 80)


def _is_listening(url: str, timeout_s: float = 0.5) -> bool:
    try:
        host, port = _host_port(url)
        with socket.create_connection((host, port), timeout=timeout_s):
            return True
    except (OSError, ValueError):
        return False


def _free_port(preferred: int) -> int:
    """``preferred`` if it is free on 127.0.0.1, else a free ephemeral port."""
    for port in (preferred, 0):
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return int(s.getsockname()[1])
    raise OSError("no free port on 127.0.0.1")


def rerun_executable() -> str:
    """The native ``rerun`` binary shipped in the wheel (one process, unlike the launcher)."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is not None and spec.origin is not None:
        exe = pathlib.Path(spec.origin).parent / "rerun"
        if exe.is_file():
            return str(exe)
    found = shutil.which("rerun")
    if found is None:
        raise FileNotFoundError("the rerun CLI is not installed")
    return found


_PDEATHSIG_EXEC = """
import ctypes, os, signal, sys
ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
if os.getppid() != int(sys.argv[1]):
    sys.exit(0)  # the parent died before the line above
os.execv(sys.argv[2], sys.argv[2:])
"""


def _dies_with_us(cmd: list[str]) -> list[str]:
    """``cmd`` wrapped so that the kernel sends it SIGTERM when this process dies.

    On Linux a tiny launcher sets ``PR_SET_PDEATHSIG`` and then execs ``cmd`` (same pid),
    so a trainer killed by SIGKILL does not leave its viewer server holding the ports;
    elsewhere ``cmd`` is returned unchanged (a clean exit still stops the server).
    """
    if not sys.platform.startswith("linux"):
        return cmd
    return [sys.executable, "-c", _PDEATHSIG_EXEC, str(os.getpid()), *cmd]


def _start_loopback_server(
    grpc_port: int | None, timeout_s: float = 15.0
) -> tuple[subprocess.Popen[bytes], str, str]:
    """Start ``rerun --serve-web --bind 127.0.0.1``; return (process, gRPC URL, viewer URL).

    Rerun's Python ``serve_grpc``/``serve_web_viewer`` bind 0.0.0.0 with no way to change
    it, so the bundled CLI is run as a subprocess instead, listening on loopback only.
    """
    grpc_port = _free_port(9876) if grpc_port is None else grpc_port
    web_port = _free_port(9090)
    cmd = [rerun_executable(), "--serve-web", "--bind", "127.0.0.1"]
    cmd += ["--port", str(grpc_port), "--web-viewer-port", str(web_port)]
    proc = subprocess.Popen(
        _dies_with_us(cmd), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    grpc_url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
    deadline = time.monotonic() + timeout_s
    while not (_is_listening(grpc_url, 0.2) and _is_listening(f"http://127.0.0.1:{web_port}", 0.2)):
        if proc.poll() is not None or time.monotonic() > deadline:
            _stop(proc)
            raise RuntimeError(f"rerun server did not start: {' '.join(cmd)}")
        time.sleep(0.05)
    viewer_url = f"http://127.0.0.1:{web_port}/?url=" + urllib.parse.quote(grpc_url, safe="")
    return proc, grpc_url, viewer_url


def _stop(proc: subprocess.Popen[bytes]) -> None:
    proc.terminate()
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=5)
