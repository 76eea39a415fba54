"""A new run never destroys an earlier one; a run killed before its first checkpoint resumes."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import pytest

from identifier import IdentifierConfig
from training.core.runtime import RunLock
from training.offline import OfflineConfig, train_offline
from training.online import EvalConfig, OnlineConfig, train_online
from training.record import RecordConfig, record
from training.windows import EpisodeConfig


def tiny(tmp_path: Path, **kw: object) -> OnlineConfig:
    cfg = OnlineConfig(
        steps=4,
        seed=3,
        window=4,
        eval_every=2,
        checkpoint_every=2,
        rerun="none",
        run_root=str(tmp_path / "runs"),
        name="tiny",
        progress=False,
        device="cpu",
        episodes=EpisodeConfig(n_robots=(5,), max_cycles=20),
        evaluation=EvalConfig(n_robots=(6,), desired_distance=(0.7,), windows_per_episode=1),
        identifier=IdentifierConfig().replace(
            calibration={"kind": "pairwise"}, solver={"iterations": 40, "grad_iterations": 4}
        ),
    )
    return dataclasses.replace(cfg, **kw)


def _digest(run_dir: Path) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(run_dir.iterdir())
        if p.is_file() and not p.name.startswith(".")
    }


def _rows(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


def test_a_second_run_under_the_same_name_is_refused_and_the_first_kept(tmp_path: Path) -> None:
    first = train_online(tiny(tmp_path))
    before = _digest(first.run_dir)
    assert {"checkpoint.pt", "metrics.jsonl", "config.json"} <= set(before)
    with pytest.raises(FileExistsError) as info:
        train_online(tiny(tmp_path, seed=4))
    message = str(info.value)
    assert str(first.run_dir) in message and "--resume" in message and "--name" in message
    assert _digest(first.run_dir) == before, "the earlier run was changed"


def test_the_default_name_twice_like_make_run_keeps_both_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    first = train_online(tiny(tmp_path, name=None))
    assert first.run_dir.name == "flocking-seed3"
    before = _digest(first.run_dir)
    second = train_online(tiny(tmp_path, name=None))
    assert second.run_dir.name == "flocking-seed3-2"
    assert "flocking-seed3 holds an earlier run" in capsys.readouterr().err
    assert _digest(first.run_dir) == before
    assert _rows(second.run_dir) == _rows(first.run_dir)  # same seed, same run
    saved = json.loads((second.run_dir / "config.json").read_text())
    assert saved["name"] == "flocking-seed3-2"  # --resume of the second run finds itself
    assert train_online(tiny(tmp_path, name=None)).run_dir.name == "flocking-seed3-3"


class _Killed(Exception):
    pass


def test_resume_of_a_run_killed_before_its_first_checkpoint_restarts_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import training.online.loop as online

    straight = train_online(tiny(tmp_path / "a"))

    def killed(*args: object, **kw: object) -> None:
        raise _Killed  # dies as its first checkpoint would be written

    monkeypatch.setattr(online, "save_training_state", killed)
    cut = tiny(tmp_path / "b")
    with pytest.raises(_Killed):
        train_online(cut)
    monkeypatch.undo()
    run_dir = tmp_path / "b" / "runs" / "tiny"
    assert not (run_dir / "checkpoint.pt").exists() and _rows(run_dir)
    with pytest.raises(FileExistsError):
        train_online(cut)  # a fresh start would replace its metrics: refused
    resumed = train_online(dataclasses.replace(cut, resume=str(run_dir)))
    assert _rows(resumed.run_dir) == _rows(straight.run_dir)


def _offline(tmp_path: Path, **kw: object) -> OfflineConfig:
    data = record(
        RecordConfig(
            source="gaussian",
            n_episodes=8,
            samples=20,
            out=str(tmp_path / "ds"),
            progress=False,
            episodes=EpisodeConfig(n_robots=(5,)),
        )
    )
    cfg = OfflineConfig(
        datasets=(str(data),),
        heldout_fraction=0.25,
        steps=2,
        batch_size=4,
        eval_every=0,
        checkpoint_every=0,
        run_root=str(tmp_path / "runs"),
        name="off",
        device="cpu",
        progress=False,
        identifier=IdentifierConfig().replace(solver={"iterations": 30, "grad_iterations": 3}),
    )
    return dataclasses.replace(cfg, **kw)


def test_offline_run_under_a_taken_name_is_refused(tmp_path: Path) -> None:
    cfg = _offline(tmp_path)
    first = train_offline(cfg)
    before = _digest(first.run_dir)
    with pytest.raises(FileExistsError, match=r"already holds a run"):
        train_offline(cfg)
    assert _digest(first.run_dir) == before
    assert train_offline(dataclasses.replace(cfg, name=None)).run_dir.name == "offline-seed0"


def test_resuming_a_finished_offline_run_adds_no_row(tmp_path: Path) -> None:
    cfg = _offline(tmp_path, steps=3, eval_every=2)
    done = train_offline(cfg)
    rows = _rows(done.run_dir)
    assert [r["step"] for r in rows if r["split"] == "eval"] == [2, 3]
    again = train_offline(OfflineConfig(resume=str(done.run_dir), progress=False))
    assert _rows(done.run_dir) == rows
    assert again.final_eval == done.final_eval


def test_a_second_trainer_on_a_run_directory_in_use_is_refused(tmp_path: Path) -> None:
    done = train_online(tiny(tmp_path, steps=2))
    rows = _rows(done.run_dir)
    with RunLock(done.run_dir):  # as a trainer still running on it would hold it
        with pytest.raises(RuntimeError, match=r"'.*tiny' is in use by another trainer"):
            train_online(dataclasses.replace(tiny(tmp_path, steps=2), resume=str(done.run_dir)))
    assert _rows(done.run_dir) == rows
    train_online(dataclasses.replace(tiny(tmp_path, steps=2), resume=str(done.run_dir)))  # free
    offline = train_offline(_offline(tmp_path))
    with RunLock(offline.run_dir), pytest.raises(RuntimeError, match="in use by another"):
        train_offline(OfflineConfig(resume=str(offline.run_dir), progress=False))
