"""Files a hostile (or careless) user plants in run and dataset directories do no harm."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from test_record_safety import _cfg
from test_run_dirs import tiny

from training.core.dataset import open_dataset
from training.core.metrics_log import MetricsLog
from training.core.runtime import RunDirError, RunLock
from training.online import train_online
from training.record import record


def test_a_planted_metrics_symlink_is_replaced_never_followed(tmp_path: Path) -> None:
    precious = tmp_path / "thesis.tex"
    precious.write_text("years of work")
    run_dir = tmp_path / "runs" / "tiny"
    run_dir.mkdir(parents=True)
    (run_dir / "metrics.jsonl").symlink_to(precious)
    missing = tmp_path / "not-yet"
    (tmp_path / "dangling.jsonl").symlink_to(missing)
    MetricsLog(tmp_path / "dangling.jsonl").close()
    assert not missing.exists(), "a dangling metrics symlink created its target"
    with pytest.raises(FileExistsError):  # a metrics file (even a link) makes it a run
        train_online(tiny(tmp_path))
    log = MetricsLog(run_dir / "metrics.jsonl", resume_step=5)
    log.write(1, "train", {"loss": 1.0})
    log.close()
    assert precious.read_text() == "years of work"
    assert not (run_dir / "metrics.jsonl").is_symlink()


def test_a_metrics_row_without_an_int_step_is_dropped_on_resume(tmp_path: Path) -> None:
    path = tmp_path / "metrics.jsonl"
    rows = [{"step": 1, "split": "train"}, {"step": "2", "split": "train"}, [3], {"split": "x"}]
    path.write_text("".join(json.dumps(r) + "\n" for r in rows) + '{"step": 4, "spl')
    log = MetricsLog(path, resume_step=10)
    log.close()
    assert log.rows == [{"step": 1, "split": "train"}]


def test_a_recording_makes_a_directory_a_run(tmp_path: Path) -> None:
    run_dir = tmp_path / "runs" / "tiny"
    run_dir.mkdir(parents=True)
    (run_dir / "recording.rrd").write_bytes(b"someone's recording")
    with pytest.raises(FileExistsError, match=r"already holds a run \(recording\.rrd\)"):
        train_online(tiny(tmp_path, rerun="save"))
    assert (run_dir / "recording.rrd").read_bytes() == b"someone's recording"


def test_two_recorders_on_one_directory_are_refused(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    out.mkdir()
    with RunLock(out), pytest.raises(RunDirError, match="in use by another trainer or recorder"):
        record(_cfg(out))
    assert not any(out.iterdir()), "the refused recorder wrote into the directory"
    assert len(open_dataset(record(_cfg(out)))) == 3
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []


def test_a_forged_chunk_with_nan_is_refused_when_read(tmp_path: Path) -> None:
    path = record(_cfg(tmp_path / "ds"))
    chunk = path / "chunk-00000.npz"
    with np.load(chunk) as npz:
        states, adj = npz["states"].copy(), npz["adj"].copy()
    states[0, 0, 0, 0] = np.nan
    with chunk.open("wb") as fh:
        np.savez(fh, states=states, adj=adj)
    meta = json.loads((path / "metadata.json").read_text())
    meta["chunks"][0]["bytes"] = chunk.stat().st_size  # the forger fixes the size too
    (path / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"chunk-00000\.npz' holds non-finite values"):
        open_dataset(path).load_chunk(0)
