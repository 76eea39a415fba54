"""Checkpoints and datasets load without executing code; start-up refuses doomed runs."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from identifier import GraphIdentifier
from identifier.checkpoint import load_checkpoint
from training.core import runtime


class _Payload:
    """Unpickling this runs ``Path(marker).touch()``: what a malicious file would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (Path.touch, (self.marker,))


def test_a_malicious_pickle_checkpoint_is_refused_and_runs_nothing(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    bad = tmp_path / "evil.pt"
    torch.save({"format": "swarmgraph-checkpoint", "model": _Payload(marker)}, bad)
    with pytest.raises(ValueError, match="truncated or corrupt"):
        load_checkpoint(bad)
    with pytest.raises(ValueError):
        GraphIdentifier.from_checkpoint(bad)
    assert not marker.exists(), "loading the checkpoint executed code"
    # Sanity: the payload really does execute under an unrestricted unpickler.
    with bad.open("rb") as fh:
        torch.load(fh, weights_only=False)
    assert marker.exists()


def test_a_whole_module_pickle_like_the_authors_ships_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "encoder.pth"
    torch.save(torch.nn.Linear(2, 1), path)  # a pickled module, not a state_dict
    with pytest.raises(ValueError, match="truncated or corrupt"):
        GraphIdentifier.from_checkpoint(path)


def test_a_pickled_dataset_chunk_is_refused_and_runs_nothing(tmp_path: Path) -> None:
    from training.core.dataset import open_dataset
    from training.record import RecordConfig, record
    from training.windows import EpisodeConfig

    cfg = RecordConfig(
        source="gaussian",
        n_episodes=2,
        samples=20,
        out=str(tmp_path / "ds"),
        progress=False,
        episodes=EpisodeConfig(n_robots=(5,)),
    )
    path = record(cfg)
    chunk = sorted(path.glob("chunk-*.npz"))[0]
    marker = tmp_path / "pwned"
    payload = np.array([_Payload(marker)], dtype=object)
    with chunk.open("wb") as fh:
        np.savez(fh, states=payload, adj=payload)
    with pytest.raises(ValueError, match="truncated or altered"):
        open_dataset(path)  # the size recorded in the metadata no longer matches
    meta = json.loads((path / "metadata.json").read_text())
    meta["chunks"][0]["bytes"] = chunk.stat().st_size  # a forger who also edits metadata
    (path / "metadata.json").write_text(json.dumps(meta))
    dataset = open_dataset(path)
    with pytest.raises(ValueError, match=re.escape(chunk.name)):
        dataset.load_chunk(0)
    assert not marker.exists(), "loading the dataset executed code"


def test_unwritable_run_directory_fails_at_start_up(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    with pytest.raises(RuntimeError, match=r"is not writable"):
        runtime.prepare_run_dir(blocker / "run")


def test_full_disk_fails_at_start_up(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(runtime.shutil, "disk_usage", lambda _: usage._replace(free=1024 * 1024))
    with pytest.raises(RuntimeError, match=r"has only 1\.0 MiB free"):
        runtime.prepare_run_dir(tmp_path / "run")


@pytest.mark.parametrize("umask", [0o022, 0o007])
def test_output_files_respect_the_umask(tmp_path: Path, umask: int) -> None:
    from test_run_dirs import tiny

    from identifier.checkpoint import save_checkpoint
    from training.online import train_online
    from training.record import RecordConfig, record
    from training.windows import EpisodeConfig

    old = os.umask(umask)
    try:
        save_checkpoint(tmp_path / "model.pt", GraphIdentifier())
        runtime.atomic_write(tmp_path / "file.bin", lambda f: f.write(b"x"))
        record(
            RecordConfig(
                source="gaussian",
                n_episodes=2,
                samples=20,
                out=str(tmp_path / "ds"),
                progress=False,
                episodes=EpisodeConfig(n_robots=(4,)),
            )
        )
        train_online(tiny(tmp_path, steps=2))
    finally:
        os.umask(old)
    files = [p for p in tmp_path.rglob("*") if p.is_file() and not p.name.startswith(".")]
    assert len(files) >= 7  # checkpoint, file, chunk, metadata, run config, metrics, checkpoint
    modes = {str(p.relative_to(tmp_path)): oct(p.stat().st_mode & 0o777) for p in files}
    assert set(modes.values()) == {oct(0o666 & ~umask)}, modes
