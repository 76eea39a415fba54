"""Nothing is lost on a crash: SIGKILL training at random moments, resume, compare.

Each kill lands at a random time in a real `swarmgraph train` subprocess. After every
kill the checkpoint must load (never torn), lose at most one checkpoint interval of the
updates the metrics file shows were done, and the run must finish equal, bit for bit, to
an uninterrupted run with the same seed.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from identifier import GraphIdentifier
from identifier.checkpoint import load_checkpoint

STEPS = 60
EVERY = 4
KILLS = 10


def _command(run_root: Path, name: str, *, resume: bool) -> list[str]:
    cmd = [
        sys.executable,
        "-m",
        "training.cli",
        "train",
        "--steps",
        str(STEPS),
        "--seed",
        "5",
        "--window",
        "4",
        "--checkpoint-every",
        str(EVERY),
        "--eval-every",
        "0",
        "--rerun",
        "none",
        "--no-progress",
        "--device",
        "cpu",
        "--run-root",
        str(run_root),
        "--name",
        name,
        "--episodes.n-robots",
        "5",
        "6",
        "--episodes.max-cycles",
        "30",
        "--evaluation.n-robots",
        "5",
        "--evaluation.desired-distance",
        "0.7",
        "--evaluation.windows-per-episode",
        "1",
        "--identifier.solver.iterations",
        "40",
        "--identifier.solver.grad-iterations",
        "4",
    ]
    if resume:
        cmd += ["--resume", str(run_root / name)]
    return cmd


def _train_rows(run_dir: Path) -> list[dict]:
    path = run_dir / "metrics.jsonl"
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:  # the torn last line of a killed writer
            continue
    return [r for r in rows if r["split"] == "train"]


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    straight = subprocess.run(
        _command(tmp_path, "straight", resume=False), env=env, capture_output=True, text=True
    )
    assert straight.returncode == 0, straight.stderr[-2000:]

    rng = np.random.default_rng(2024)
    run_dir = tmp_path / "killed"
    kills = 0
    targets = np.sort(rng.choice(np.arange(2, STEPS - 1), size=KILLS, replace=False))
    for target in [*targets.tolist(), None]:
        resume = (run_dir / "config.json").exists()  # a new run never reuses a run directory
        proc = subprocess.Popen(
            _command(tmp_path, "killed", resume=resume),
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        if target is None:
            _, err = proc.communicate(timeout=300)
            assert proc.returncode == 0, err.decode()[-2000:]
            break
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            if max((r["step"] for r in _train_rows(run_dir)), default=0) >= target:
                break
            time.sleep(0.005)
        time.sleep(float(rng.uniform(0.0, 0.05)))  # land anywhere, mid-write included
        assert proc.poll() is None, "the run ended before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
        done = max((r["step"] for r in _train_rows(run_dir)), default=0)
        if (run_dir / "checkpoint.pt").exists():
            data = load_checkpoint(run_dir / "checkpoint.pt")  # never torn
            saved = data["progress"]["step"]
            assert done - saved <= EVERY, f"lost {done - saved} updates (> {EVERY})"
        else:
            assert done <= EVERY
    assert kills == KILLS
    rows, expected = _train_rows(run_dir), _train_rows(tmp_path / "straight")
    assert [r["step"] for r in rows] == list(range(1, STEPS + 1))
    diverged = [r["step"] for r, e in zip(rows, expected, strict=True) if r != e]
    assert not diverged, f"resumed run diverges from step {diverged[0]}"
    a = GraphIdentifier.from_checkpoint(tmp_path / "straight" / "checkpoint.pt").state_dict()
    b = GraphIdentifier.from_checkpoint(run_dir / "checkpoint.pt").state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_same_seed_gives_a_bit_identical_metrics_file(tmp_path: Path) -> None:
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    for name in ("one", "two"):
        proc = subprocess.run(
            [*_command(tmp_path, name, resume=False), "--steps", "8", "--eval-every", "4"],
            env=env,
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
    one = (tmp_path / "one" / "metrics.jsonl").read_bytes()
    two = (tmp_path / "two" / "metrics.jsonl").read_bytes()
    assert one.count(b"\n") == 8 + 2
    assert one == two
