"""Where a run's Rerun stream goes: the sink spec, the stream, a loopback viewer server.

A spec is checked (:func:`check_spec`) before any work; :func:`open_sink` opens the stream (a
file, a running viewer, or a web viewer served by the bundled ``rerun`` executable, run as a
subprocess bound to 127.0.0.1); :func:`close_stream` ends it within a bounded time, even when
the viewer has stopped answering.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import pathlib
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
from dataclasses import dataclass
from typing import Any

import rerun as rr

__all__ = [
    "VALID_SPECS",
    "Sink",
    "SinkUnavailable",
    "check_spec",
    "close_stream",
    "is_listening",
    "open_sink",
    "rerun_executable",
    "start_loopback_server",
    "stop_server",
    "streams_stuck",
]

VALID_SPECS = ("save", "save:PATH", "serve", "serve:GRPC_PORT", "connect:URL", "none")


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


def _host_port(url: str) -> tuple[str, int]:
    parsed = urllib.parse.urlsplit(url)
    if parsed.hostname is None:
        raise ValueError(f"cannot find host in Rerun URL {url!r}")
    return parsed.hostname, parsed.port or (443 if parsed.scheme.endswith("https") else 80)


def is_listening(url: str, timeout_s: float = 0.5) -> bool:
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


def start_loopback_server(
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
    try:
        while not (
            is_listening(grpc_url, 0.2) and is_listening(f"http://127.0.0.1:{web_port}", 0.2)
        ):
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"rerun server did not start: {' '.join(cmd)}")
            time.sleep(0.05)
    except BaseException:  # a signal while waiting, too: no server left behind
        stop_server(proc)
        raise
    viewer_url = f"http://127.0.0.1:{web_port}/?url=" + urllib.parse.quote(grpc_url, safe="")
    return proc, grpc_url, viewer_url


def stop_server(proc: subprocess.Popen[bytes]) -> None:
    """Stop a viewer server: SIGTERM (and SIGCONT, so a suspended server acts on it), then
    SIGKILL if it is still there after 5 s or if a signal interrupts the wait."""
    proc.terminate()
    with contextlib.suppress(OSError):
        proc.send_signal(signal.SIGCONT)
    try:
        proc.wait(timeout=5)
    except BaseException as exc:
        proc.kill()
        proc.wait(timeout=5)
        if not isinstance(exc, subprocess.TimeoutExpired):
            raise


_STUCK: list[threading.Thread] = []
"""Teardowns that never finished (a ``connect`` viewer that stopped answering, no server of
ours to stop): their streams would hang the interpreter's exit (see :func:`streams_stuck`)."""


def streams_stuck() -> bool:
    """True if a stream could not be closed: Rerun would block this process's exit on it for
    good (its atexit flush and its stream's finaliser wait without a timeout), so the process
    entry point ends with ``os._exit`` instead (``training.cli.entry``)."""
    return any(t.is_alive() for t in _STUCK)


def close_stream(
    rec: rr.RecordingStream,
    server: subprocess.Popen[bytes] | None,
    timeout_s: float = 5.0,
    *,
    bounded: bool = True,
) -> str | None:
    """Flush and disconnect ``rec``, then stop ``server``: done in at most about
    ``timeout_s + 12`` s, whatever the viewer does.

    Rerun 0.41's flush and ``disconnect`` wait, with no timeout that holds, until the gRPC peer
    has taken the stream's data: a viewer that stops answering (overloaded, suspended) would
    hang the process for good. So the flush and the disconnect run in a daemon thread; after
    ``timeout_s`` (plus 1 s) the server is stopped regardless, which severs the connection and
    frees the thread. The server is stopped even if this call is interrupted. A ``connect``
    stream has no server of ours: if it is still stuck, :func:`streams_stuck` says so.

    Args:
        rec: the stream.
        server: the ``serve`` sink's server, or None.
        timeout_s: how long the viewer gets to take the data.
        bounded: False for a file sink: nothing to wait for but the disk, so the flush and the
            disconnect run here, to the end (a recording is never cut short).

    Returns:
        None when the stream was flushed and closed; else why not (the tail of the stream
        may be lost: training state never is, it is in the checkpoint).
    """
    errors: list[str] = []

    def flush_and_disconnect() -> None:
        try:
            rec.flush(timeout_sec=timeout_s if bounded else 1e38)
            rec.disconnect()
        except Exception as exc:  # a broken sink: reported, never raised at teardown
            errors.append(f"{type(exc).__name__}: {exc}")

    if not bounded:
        flush_and_disconnect()
        return errors[0] if errors else None
    worker = threading.Thread(target=flush_and_disconnect, name="rerun-close", daemon=True)
    try:
        worker.start()
        worker.join(timeout_s + 1.0)
    finally:
        if server is not None:
            stop_server(server)
    worker.join(1.0)
    if worker.is_alive():
        _STUCK.append(worker)
        errors.append(f"the viewer did not take the stream's data within {timeout_s + 1:g} s")
    return errors[0] if errors else None


class SinkUnavailable(RuntimeError):
    """A ``connect`` or ``serve`` sink that cannot be reached or started."""


@dataclass
class Sink:
    """An open Rerun stream and what it writes to."""

    rec: rr.RecordingStream
    path: pathlib.Path | None = None
    """The .rrd file of a ``save`` sink."""
    viewer_url: str | None = None
    """The web viewer's address of a ``serve`` sink."""
    server: subprocess.Popen[bytes] | None = None
    """The ``serve`` sink's viewer server."""


def open_sink(
    spec: str, *, run_dir: pathlib.Path, recording_id: str, application_id: str, blueprint: Any
) -> Sink:
    """Open the stream of a ``save``, ``connect`` or ``serve`` spec (see :func:`check_spec`).

    Raises:
        SinkUnavailable: ``connect`` finds nothing listening, or ``serve`` fails (its server
            is stopped first).
    """
    kind, arg = check_spec(spec)
    rec = rr.RecordingStream(application_id, recording_id=recording_id)
    if kind == "save":
        path = pathlib.Path(arg) if arg else pathlib.Path(run_dir) / "recording.rrd"
        path.parent.mkdir(parents=True, exist_ok=True)
        rec.save(path, default_blueprint=blueprint)
        return Sink(rec, path=path)
    server = None
    try:
        if kind == "connect":
            if not is_listening(arg):
                raise ConnectionError(f"no viewer listening at {arg}")
            rec.connect_grpc(arg, default_blueprint=blueprint)
            return Sink(rec)
        server, grpc_url, viewer_url = start_loopback_server(int(arg) if arg else None)
        rec.connect_grpc(grpc_url, default_blueprint=blueprint)
        print(f"Rerun web viewer: {viewer_url}  (gRPC {grpc_url}, loopback only)")
        return Sink(rec, viewer_url=viewer_url, server=server)
    except BaseException as exc:  # a signal too: the server must not outlive the stream
        close_stream(rec, server)
        if not isinstance(exc, Exception):
            raise
        raise SinkUnavailable(f"{type(exc).__name__}: {exc}") from exc
