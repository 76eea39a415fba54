"""SIGINT and SIGTERM stop a trainer cleanly; its viewer server dies with it, even on SIGKILL.

A clean stop is: one line on stderr (no traceback), exit status 128 + signal, a checkpoint at
the update where it stopped, and a resume that ends equal, bit for bit, to a straight run.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import time
from pathlib import Path

import psutil
import pytest
from test_crash_resume import _command, _train_rows

from identifier.checkpoint import load_checkpoint

STEPS = 24
ENV = {**os.environ, "PYTHONHASHSEED": "0"}


def _cmd(root: Path, name: str, *extra: str, resume: bool = False) -> list[str]:
    cmd = _command(root, name, resume=resume)
    cmd[cmd.index("--steps") + 1] = str(STEPS)
    return [*cmd, *extra]


def _start(cmd: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_step(proc: subprocess.Popen[str], run_dir: Path, step: int) -> None:
    deadline = time.monotonic() + 120
    while max((r["step"] for r in _train_rows(run_dir)), default=0) < step:
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        assert time.monotonic() < deadline, "the run made no progress"
        time.sleep(0.01)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_checkpoints_at_the_interrupt_and_resumes_exactly(
    tmp_path: Path, sig: signal.Signals
) -> None:
    straight = subprocess.run(_cmd(tmp_path, "straight"), env=ENV, capture_output=True, text=True)
    assert straight.returncode == 0, straight.stderr[-2000:]
    run_dir = tmp_path / "stopped"
    proc = _start(_cmd(tmp_path, "stopped"))
    _wait_for_step(proc, run_dir, 7)  # between checkpoints (every 4)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert f"{sig.name}: stopped after update" in lines[0] and "--resume" in lines[0]
    stopped_at = int(lines[0].split("after update ")[1].split(",")[0])
    assert load_checkpoint(run_dir / "checkpoint.pt")["progress"]["step"] == stopped_at
    assert max(r["step"] for r in _train_rows(run_dir)) == stopped_at  # nothing done is lost
    resumed = subprocess.run(
        _cmd(tmp_path, "stopped", resume=True), env=ENV, capture_output=True, text=True
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert _train_rows(run_dir) == _train_rows(tmp_path / "straight")


def _server_of(proc: subprocess.Popen[str]) -> psutil.Process:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        for child in psutil.Process(proc.pid).children(recursive=True):
            try:
                if child.name() == "rerun" and child.net_connections(kind="inet"):
                    return child
            except psutil.NoSuchProcess:
                continue
        time.sleep(0.05)
    raise AssertionError("no rerun server started")


@pytest.mark.slow
@pytest.mark.viewer
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_the_viewer_server_dies_with_its_trainer(tmp_path: Path, sig: signal.Signals) -> None:
    cmd = _cmd(tmp_path, "served", "--rerun", "serve")
    cmd[cmd.index("--steps") + 1] = "100000"
    proc = _start(cmd)
    server = _server_of(proc)
    try:
        proc.send_signal(sig)
        proc.wait(timeout=60)
        server.wait(timeout=10)  # psutil.TimeoutExpired if it outlives the trainer
        assert not server.is_running()
    finally:
        if server.is_running():
            server.kill()
        if proc.poll() is None:
            proc.kill()
    if sig == signal.SIGTERM:
        assert proc.returncode == 128 + sig


@pytest.mark.slow
@pytest.mark.viewer
def test_a_viewer_that_stops_answering_does_not_hang_the_exit(tmp_path: Path) -> None:
    """Rerun's disconnect waits without a timeout for the viewer to take the data: with the
    server suspended, the trainer hung at its exit for good (the CI failure of stop 18). The
    teardown is bounded (training/viewer/sinks.py close_stream): flush 5 s, then the server is
    stopped (SIGTERM, SIGKILL after 5 s), which frees the stuck disconnect."""
    cmd = _cmd(tmp_path, "served", "--rerun", "serve")
    cmd[cmd.index("--steps") + 1] = "100000"
    proc = _start(cmd)
    server = _server_of(proc)
    try:
        _wait_for_step(proc, tmp_path / "served", 2)  # the stream is open and has data
        server.suspend()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=45)
        assert proc.returncode == 128 + signal.SIGTERM, err
        assert "stopped after update" in err, err
        server.wait(timeout=10)  # stopped by the trainer, not left suspended
    finally:
        if server.is_running():
            server.kill()
        if proc.poll() is None:
            proc.kill()
    step = load_checkpoint(tmp_path / "served" / "checkpoint.pt")["progress"]["step"]
    assert step == max(r["step"] for r in _train_rows(tmp_path / "served"))


@pytest.mark.slow
@pytest.mark.viewer
def test_a_connected_viewer_that_stops_answering_does_not_hang_the_exit(tmp_path: Path) -> None:
    """``--rerun connect:URL`` to a viewer that is then suspended: there is no server of ours
    to stop, so the stream stays stuck; Rerun's own shutdown would wait for it forever, and the
    entry point ends the process with os._exit and the right status instead."""
    from training.viewer.sinks import start_loopback_server, stop_server

    server, grpc_url, _ = start_loopback_server(None)
    try:
        cmd = _cmd(tmp_path, "connected", "--rerun", f"connect:{grpc_url}")
        cmd[cmd.index("--steps") + 1] = "100000"
        proc = _start(cmd)
        try:
            _wait_for_step(proc, tmp_path / "connected", 2)
            psutil.Process(server.pid).suspend()
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=45)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 128 + signal.SIGTERM, err
        assert "stopped after update" in err, err
    finally:
        stop_server(server)  # SIGCONT + SIGTERM: a suspended server stops too


def test_offline_training_stops_at_a_signal_and_resumes_exactly(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from test_run_dirs import _offline, _rows

    import training.offline.run as offline
    from training.core.runtime import Interrupted

    straight = offline.train_offline(_offline(tmp_path / "a", steps=6, eval_every=2))
    step, calls = offline.train_step, [0]

    def signalled_at_3(*args: object, **kw: object) -> object:
        calls[0] += 1
        if calls[0] == 3:
            os.kill(os.getpid(), signal.SIGINT)  # arrives mid-update
        return step(*args, **kw)

    monkeypatch.setattr(offline, "train_step", signalled_at_3)
    cfg = _offline(tmp_path / "b", steps=6, eval_every=2)
    # the handler the run found (Python's default_int_handler, or SIG_IGN when the suite was
    # started in the background by a non-interactive shell) is the one it must leave behind
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(Interrupted, match="SIGINT: stopped after update 3"):
        offline.train_offline(cfg)
    assert signal.getsignal(signal.SIGINT) is before  # handlers restored
    monkeypatch.undo()
    run_dir = tmp_path / "b" / "runs" / "off"
    assert load_checkpoint(run_dir / "checkpoint.pt")["progress"]["step"] == 3
    offline.train_offline(dataclasses.replace(cfg, resume=str(run_dir)))
    assert _rows(run_dir) == _rows(straight.run_dir)


def test_a_diverged_run_ends_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import training.online.loop as online
    from training import cli

    def diverges(*args: object, **kw: object) -> None:
        raise FloatingPointError("non-finite training loss nan; update skipped")

    monkeypatch.setattr(online, "train_step", diverges)
    cmd = _cmd(tmp_path, "nan")[3:]  # the arguments after "python -m training.cli"
    with pytest.raises(SystemExit) as info:
        cli.main(cmd)
    assert info.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "stopped: non-finite training loss nan" in err[0]
    assert "a resume repeats the same updates" in err[0]
