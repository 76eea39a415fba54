"""Offline training at toy size: learning, checkpoints, exact resume, 2-process replicas."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from identifier import GraphIdentifier, IdentifierConfig
from training.core.dataset import open_dataset
from training.core.model import seeded_model
from training.offline import (
    OfflineConfig,
    epoch_plan,
    heldout_split,
    parameter_digest,
    train_offline,
)
from training.record import RecordConfig, record
from training.windows import EpisodeConfig

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("data") / "flock"
    cfg = RecordConfig(
        source="flocking",
        n_episodes=4,
        windows_per_episode=4,
        window=4,
        seed=2,
        out=str(out),
        chunk_size=8,
        progress=False,
        episodes=EpisodeConfig(n_robots=(5, 6), max_cycles=30),
    )
    return record(cfg)


def tiny_config(tmp_path: Path, data: Path, **overrides: object) -> OfflineConfig:
    cfg = OfflineConfig(
        datasets=(str(data),),
        heldout_fraction=0.25,
        steps=6,
        batch_size=4,
        seed=1,
        eval_every=3,
        checkpoint_every=3,
        run_root=str(tmp_path / "runs"),
        name="tiny",
        device="cpu",
        progress=False,
        identifier=IdentifierConfig().replace(solver={"iterations": 60, "grad_iterations": 5}),
    )
    return dataclasses.replace(cfg, **overrides)


def _rows(run_dir: Path, split: str) -> list[dict]:
    lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    return [r for r in map(json.loads, lines) if r["split"] == split]


def test_tiny_offline_run_learns(tmp_path: Path, tiny_dataset: Path) -> None:
    cfg = tiny_config(tmp_path, tiny_dataset)
    initial = seeded_model(cfg.identifier, cfg.seed).state_dict()
    result = train_offline(cfg)
    train = _rows(result.run_dir, "train")
    assert [r["step"] for r in train] == list(range(1, 7))
    assert all(np.isfinite(r["loss"]) and r["loss"] >= 0 for r in train)
    final = GraphIdentifier.from_checkpoint(result.run_dir / "checkpoint.pt").state_dict()
    assert any(not torch.equal(initial[k], final[k]) for k in initial)
    evals = _rows(result.run_dir, "eval")
    assert [r["step"] for r in evals] == [3, 6]
    assert all(np.isfinite(evals[-1][k]) for k in ("mae", "l1_sum", "f1", "l1_sum_empty"))
    assert result.windows_per_s > 0


def test_heldout_windows_never_trained_on(tmp_path: Path, tiny_dataset: Path) -> None:
    cfg = tiny_config(tmp_path, tiny_dataset)
    data = [open_dataset(tiny_dataset)]
    split = heldout_split(cfg, data)
    assert sum(len(v) for v in split[0].values()) > 0
    for epoch in range(3):
        for ref in epoch_plan(cfg, data, split, epoch, 1):
            assert not set(ref.indices) & split[0].get(ref.chunk, set())
            assert len({data[0].chunks[ref.chunk].n_robots}) == 1
    # The order is a pure function of (seed, epoch), and epochs differ.
    assert epoch_plan(cfg, data, split, 1, 1) == epoch_plan(cfg, data, split, 1, 1)
    assert epoch_plan(cfg, data, split, 0, 1) != epoch_plan(cfg, data, split, 1, 1)


class _Crash(Exception):
    pass


def test_resume_equals_uninterrupted(
    tmp_path: Path, tiny_dataset: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # 7 steps cross an epoch boundary (3 minibatches per epoch); the run dies right after
    # its step-4 checkpoint and resumes mid-epoch (a resumed run keeps its --steps).
    import training.offline.run as offline

    straight = train_offline(tiny_config(tmp_path / "a", tiny_dataset, steps=7))
    save = offline.save_training_state

    def save_then_die(run_dir, model, optimizer, progress, **kw):
        save(run_dir, model, optimizer, progress, **kw)
        if progress.step == 4:
            raise _Crash

    monkeypatch.setattr(offline, "save_training_state", save_then_die)
    cut = tiny_config(tmp_path / "b", tiny_dataset, steps=7, checkpoint_every=2)
    with pytest.raises(_Crash):
        train_offline(cut)
    monkeypatch.setattr(offline, "save_training_state", save)
    resumed = train_offline(dataclasses.replace(cut, resume=str(tmp_path / "b/runs/tiny")))
    assert resumed.step == 7
    a = GraphIdentifier.from_checkpoint(straight.run_dir / "checkpoint.pt").state_dict()
    b = GraphIdentifier.from_checkpoint(resumed.run_dir / "checkpoint.pt").state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert _rows(straight.run_dir, "train") == _rows(resumed.run_dir, "train")


def test_bad_config_is_a_clear_error(tmp_path: Path, tiny_dataset: Path) -> None:
    with pytest.raises(ValueError, match="heldout_fraction must be in"):
        train_offline(tiny_config(tmp_path, tiny_dataset, heldout_fraction=1.5))
    with pytest.raises(ValueError, match="batch_size must be >= 1"):
        train_offline(tiny_config(tmp_path, tiny_dataset, batch_size=0))
    with pytest.raises(ValueError, match=re.escape("has no metadata.json")):
        train_offline(tiny_config(tmp_path, tmp_path))


SCRIPT = """
import os, sys, torch
from training.offline import OfflineConfig
from training.offline import parameter_digest, train_offline
from identifier import IdentifierConfig
torch.set_num_threads(1)
cfg = OfflineConfig(datasets=(sys.argv[1],), heldout_fraction=0.25, steps=4, batch_size=4,
    seed=1, eval_every=2, checkpoint_every=2, run_root=sys.argv[2], name="ddp", device="cpu",
    progress=False,
    identifier=IdentifierConfig().replace(solver={"iterations": 60, "grad_iterations": 5}))
result = train_offline(cfg)
with open(os.path.join(sys.argv[2], f"rank{os.environ['RANK']}.txt"), "w") as fh:
    fh.write(parameter_digest(result.model))
"""


def test_two_process_replicas_stay_identical(tmp_path: Path, tiny_dataset: Path) -> None:
    script = tmp_path / "ddp_run.py"
    script.write_text(textwrap.dedent(SCRIPT))
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2"]
    proc = subprocess.run(
        [*cmd, str(script), str(tiny_dataset), str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    digests = [(tmp_path / f"rank{r}.txt").read_text() for r in (0, 1)]
    assert digests[0] == digests[1]
    run_dir = tmp_path / "ddp"
    ckpt = GraphIdentifier.from_checkpoint(run_dir / "checkpoint.pt")
    initial = seeded_model(tiny_config(tmp_path, tiny_dataset).identifier, 0).state_dict()
    assert any(not torch.equal(initial[k], v) for k, v in ckpt.state_dict().items())
    assert parameter_digest(ckpt) == digests[0]
    assert [r["step"] for r in _rows(run_dir, "train")] == [1, 2, 3, 4]  # rank 0 writes once


def test_cli_record_then_train_offline(tmp_path: Path) -> None:
    """CleanRL-style smoke: the two console subcommands chain through the on-disk format."""
    run = [sys.executable, "-m", "training.cli"]
    data = tmp_path / "g"
    rec = [*run, "record", "--source", "gaussian", "--n-episodes", "6", "--samples", "20"]
    rec += ["--episodes.n-robots", "5", "--out", str(data), "--no-progress"]
    proc = subprocess.run(rec, capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "windows: 6 in 1 chunks (d = 20; n=5: 6)" in proc.stdout
    train = [*run, "train-offline", "--datasets", str(data), "--steps", "2", "--batch-size", "2"]
    train += ["--run-root", str(tmp_path / "runs"), "--name", "cli", "--device", "cpu"]
    train += ["--no-progress", "--identifier.solver.iterations", "30"]
    proc = subprocess.run(train, capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "updates: 2" in proc.stdout
    assert (tmp_path / "runs" / "cli" / "checkpoint.pt").is_file()
    help_out = subprocess.run(
        [*run, "train-offline", "--help"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    ).stdout
    assert "--datasets" in help_out and "--heldout-fraction" in help_out
