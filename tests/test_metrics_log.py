"""The metrics file survives a crash while a resume cuts it: rows are never lost."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

import training.core.metrics_log as metrics_log
from training.core.metrics_log import MetricsLog

ROWS = 660


def _read(path: Path) -> list[dict]:
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:  # a torn line
            continue
    return rows


def _write_rows(path: Path, count: int) -> list[dict]:
    rows = [{"step": s, "split": "train", "loss": 1.0 / s, "f1": 0.5} for s in range(1, count + 1)]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return rows


def test_a_crash_during_the_resume_cut_keeps_every_row(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "metrics.jsonl"
    rows = _write_rows(path, ROWS)
    real_dumps, calls = json.dumps, [0]

    def dies_after_100(obj: object, **kw: object) -> str:
        calls[0] += 1
        if calls[0] > 100:
            raise OSError("disk went away")  # the process dies mid-rewrite
        return real_dumps(obj, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(metrics_log.json, "dumps", dies_after_100)
    with pytest.raises(OSError, match="disk went away"):
        MetricsLog(path, resume_step=600)
    monkeypatch.setattr(metrics_log.json, "dumps", real_dumps)
    assert _read(path) == rows, "rows were lost by a crash during the rewrite"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.jsonl"]  # no temp file left
    log = MetricsLog(path, resume_step=600)  # the retry cuts cleanly, then appends
    log.write(601, "train", {"loss": 0.0})
    log.close()
    assert [r["step"] for r in _read(path)] == [*range(1, 601), 601]


def _cut(path: Path, resume_step: int) -> None:
    MetricsLog(path, resume_step=resume_step).close()


def test_sigkill_during_the_resume_cut_leaves_the_old_or_the_new_file(tmp_path: Path) -> None:
    path = tmp_path / "metrics.jsonl"
    fork = multiprocessing.get_context("fork")  # no interpreter start-up: the kill lands in the cut
    kills = 0
    for delay in np.linspace(0.0, 0.3, 7):  # kills spread over the cut (~0.3 s here)
        rows = _write_rows(path, 60_000)  # the cut takes a few tenths of a second
        proc = fork.Process(target=_cut, args=(path, 30_000))
        proc.start()
        time.sleep(float(delay))
        if proc.is_alive():
            os.kill(proc.pid, signal.SIGKILL)  # type: ignore[arg-type]
            kills += 1
        proc.join()
        got = _read(path)
        assert got in (rows, rows[:30_000]), f"{len(got)} rows after a kill (was {len(rows)})"
    assert kills > 0
