"""A resumed run is the run: its config comes from the run, conflicting flags are refused."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest
from test_run_dirs import _rows, tiny

from identifier import IdentifierConfig
from training.online import OnlineConfig, train_online


class _Crash(Exception):
    pass


def _cut_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, **kw: object) -> Path:
    """A 6-update run that dies right after its step-2 checkpoint."""
    import training.online.loop as online

    save = online.save_training_state

    def save_then_die(run_dir, model, optimizer, progress, **kws):  # type: ignore[no-untyped-def]
        save(run_dir, model, optimizer, progress, **kws)
        if progress.step == 2:
            raise _Crash

    monkeypatch.setattr(online, "save_training_state", save_then_die)
    with pytest.raises(_Crash):
        train_online(tiny(tmp_path, steps=6, **kw))
    monkeypatch.setattr(online, "save_training_state", save)
    return tmp_path / "runs" / "tiny"


def _bare_resume(run_dir: Path, **kw: object) -> OnlineConfig:
    """``swarmgraph train --resume DIR`` with no other flag (plus a quiet sink)."""
    args: dict = {"rerun": "none", "progress": False, **kw}
    return OnlineConfig(resume=str(run_dir), **args)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_resume_without_flags_is_the_run_it_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    straight = train_online(tiny(tmp_path / "a", steps=6))
    run_dir = _cut_run(tmp_path / "b", monkeypatch)
    resumed = train_online(_bare_resume(run_dir))  # steps default 1500 must not apply
    assert resumed.step == 6
    assert _rows(resumed.run_dir) == _rows(straight.run_dir)  # same lr schedule, same rows


def test_a_flag_that_differs_from_the_run_is_refused_by_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_dir = _cut_run(tmp_path, monkeypatch)
    before = {p.name: _sha(p) for p in run_dir.iterdir() if p.is_file()}
    with pytest.raises(ValueError, match=r"--steps 3000 \(the run has 6\)"):
        train_online(_bare_resume(run_dir, steps=3000))
    nested = IdentifierConfig.flocking().replace(solver={"iterations": 77})
    with pytest.raises(ValueError, match=r"--identifier\.solver\.iterations 77 \(the run has 40\)"):
        train_online(_bare_resume(run_dir, identifier=nested))
    with pytest.raises(ValueError, match=r"--seed 9 \(the run has 3\)") as info:
        train_online(_bare_resume(run_dir, seed=9, env="formation"))
    assert "--env 'formation' (the run has 'flocking')" in str(info.value)  # every one named
    assert {p.name: _sha(p) for p in run_dir.iterdir() if p.is_file()} == before
    # Repeating the saved value is fine, and so is a run-time-only flag (the Rerun sink).
    rrd = tmp_path / "watch.rrd"
    done = train_online(_bare_resume(run_dir, steps=6, seed=3, rerun=f"save:{rrd}"))
    assert done.step == 6 and rrd.is_file()


def test_another_envs_checkpoint_in_the_run_directory_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_dir = _cut_run(tmp_path / "flock", monkeypatch)
    other = train_online(tiny(tmp_path / "form", env="formation", steps=2))
    shutil.copy(other.run_dir / "checkpoint.pt", run_dir / "checkpoint.pt")
    metrics = _sha(run_dir / "metrics.jsonl")
    with pytest.raises(ValueError, match=r"does not belong .*env: 'formation' in the checkpoint"):
        train_online(_bare_resume(run_dir))
    assert _sha(run_dir / "metrics.jsonl") == metrics, "metrics were cut before the refusal"


def test_a_checkpoint_of_another_model_config_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    run_dir = _cut_run(tmp_path / "a", monkeypatch)
    small = tiny(tmp_path).identifier.replace(encoder={"pre_layers": (2, 8, 2)})
    other = train_online(tiny(tmp_path / "b", steps=2, identifier=small))
    shutil.copy(other.run_dir / "checkpoint.pt", run_dir / "checkpoint.pt")
    with pytest.raises(
        ValueError, match=r"identifier\.encoder\.pre_layers: \(2, 8, 2\) in the checkpoint"
    ):
        train_online(_bare_resume(run_dir))


def test_resuming_a_finished_run_adds_no_row_and_keeps_the_checkpoint(tmp_path: Path) -> None:
    done = train_online(tiny(tmp_path, steps=3, eval_every=0))  # the final eval only
    rows, ckpt = _rows(done.run_dir), _sha(done.run_dir / "checkpoint.pt")
    again = train_online(_bare_resume(done.run_dir))
    assert _rows(done.run_dir) == rows, "a finished run grew a duplicate row"
    assert _sha(done.run_dir / "checkpoint.pt") == ckpt
    assert again.step == 3 and again.final_eval == done.final_eval
