"""A configuration that cannot work fails at start-up, before any file is written."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
from test_run_dirs import _offline, _rows, tiny

from identifier import IdentifierConfig
from training.offline import train_offline
from training.online import EvalConfig, OnlineConfig, train_online
from training.record import RecordConfig, record
from training.windows import EpisodeConfig


def _reads(s: int) -> IdentifierConfig:
    """The default identifier with pre_layers (s, 8, 2): it reads s state dims per robot."""
    return IdentifierConfig().replace(encoder={"pre_layers": (s, 8, 2)})


EPISODES = EpisodeConfig(n_robots=(5,), max_cycles=20)


@pytest.mark.parametrize(
    ("changes", "pattern"),
    [
        (
            {"episodes": dataclasses.replace(EPISODES, desired_distance=(0.6, 1.5))},
            r"episodes\.desired_distance cannot work, got \(0\.6, 1\.5\): .*< comm_radius",
        ),
        (
            {"episodes": dataclasses.replace(EPISODES, spawn_size=(2.0, 13.0))},
            r"episodes\.spawn_size cannot work, got \(2\.0, 13\.0\): spawn_size must be in",
        ),
        (
            {"episodes": dataclasses.replace(EPISODES, n_robots=(5, 3000), spawn_size=(2.0, 5.0))},
            r"episodes\.n_robots cannot work: 3000 robots do not spawn .* 2 m square",
        ),
        (
            {"episodes": dataclasses.replace(EPISODES, n_robots=(5, 10**5))},
            r"episodes\.n_robots cannot work: n_robots must fit the arena, got 100000",
        ),
        (
            {"evaluation": EvalConfig(n_robots=(6,), desired_distance=(0.7, 1.3))},
            r"evaluation\.desired_distance cannot work, got \(0\.7, 1\.3\)",
        ),
        (
            {
                "env": "formation",
                "episodes": dataclasses.replace(EPISODES, edge_probability=(0.1, 1.2)),
            },
            "edge_probability",
        ),
        ({"steps": True}, r"steps must be an int >= 1, got True"),
        ({"lr": 1j}, r"lr must be a finite float > 0, got 1j"),
        ({"name": ".."}, r"name must be a plain directory name .*got '\.\.'"),
        ({"name": "a/b"}, r"got 'a/b'"),
        ({"rerun": "serve:0"}, r"invalid Rerun sink spec 'serve:0'"),
        (
            {"identifier": _reads(4)},
            r"identifier\.encoder\.pre_layers must be a tuple starting at 2",
        ),
    ],
)
def test_a_doomed_run_fails_before_writing_anything(
    tmp_path: Path, changes: dict, pattern: str
) -> None:
    cfg = dataclasses.replace(tiny(tmp_path), **changes)
    with pytest.raises(ValueError, match=pattern):
        train_online(cfg)
    assert not (tmp_path / "runs").exists()


def test_resume_of_a_run_with_a_doomed_config_refuses_at_once(tmp_path: Path) -> None:
    run = train_online(tiny(tmp_path))
    rows = _rows(run.run_dir)
    saved = json.loads((run.run_dir / "config.json").read_text())
    saved["episodes"]["desired_distance"] = [0.6, 1.5]  # as an unchecked older run wrote it
    (run.run_dir / "config.json").write_text(json.dumps(saved))
    with pytest.raises(ValueError, match=r"episodes\.desired_distance cannot work"):
        train_online(OnlineConfig(resume=str(run.run_dir), rerun="none", progress=False))
    assert _rows(run.run_dir) == rows


def test_record_refuses_a_range_that_cannot_work_before_writing(tmp_path: Path) -> None:
    bad = dataclasses.replace(EPISODES, spawn_size=(1.0, 20.0))
    cfg = RecordConfig(source="flocking", out=str(tmp_path / "ds"), progress=False, episodes=bad)
    with pytest.raises(ValueError, match=r"episodes\.spawn_size cannot work"):
        record(cfg)
    assert not (tmp_path / "ds").exists()
    many = dataclasses.replace(EPISODES, n_robots=(20_000,))  # no robot is placed: fine
    gaussian = RecordConfig(source="gaussian", n_episodes=0, out=str(tmp_path / "g"), episodes=many)
    with pytest.raises(ValueError, match="n_episodes must be an int >= 1, got 0"):
        record(gaussian)


def test_offline_refuses_a_model_that_cannot_read_its_datasets(tmp_path: Path) -> None:
    cfg = _offline(tmp_path, identifier=_reads(3))
    with pytest.raises(
        ValueError, match=r"identifier\.encoder\.pre_layers must start at the datasets' state dim"
    ):
        train_offline(cfg)
    assert not (tmp_path / "runs").exists()
    with pytest.raises(ValueError, match=r"lr must be a finite float > 0, got True"):
        train_offline(dataclasses.replace(cfg, lr=True))
