"""Recorded datasets: round trip, metadata, atomic writes, clear errors, the Gaussian source."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import IO

import numpy as np
import pytest

import training.core.dataset as dataset_mod
from training.core.dataset import FORMAT, FORMAT_VERSION, METADATA_NAME, Dataset, open_dataset
from training.record import RecordConfig, generate, record
from training.windows import EpisodeConfig


def tiny_record(tmp_path: Path, **overrides: object) -> RecordConfig:
    base: dict = {
        "source": "flocking",
        "n_episodes": 3,
        "windows_per_episode": 3,
        "window": 4,
        "seed": 5,
        "out": str(tmp_path / "ds"),
        "chunk_size": 4,
        "progress": False,
        "samples": 30,
        "episodes": EpisodeConfig(n_robots=(4, 6), max_cycles=25),
    }
    base.update(overrides)
    return RecordConfig(**base)


def _all_windows(ds: Dataset) -> dict[int, list[tuple[np.ndarray, np.ndarray]]]:
    by_n: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    for ci, info in enumerate(ds.chunks):
        states, adj = ds.load_chunk(ci)
        by_n.setdefault(info.n_robots, []).extend(zip(states, adj, strict=True))
    return by_n


@pytest.mark.parametrize("source", ["flocking", "formation", "gaussian"])
def test_round_trip_equals_generated(tmp_path: Path, source: str) -> None:
    cfg = tiny_record(tmp_path, source=source)
    path = record(cfg)
    ds = open_dataset(path)
    expected: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    for states, adj in generate(cfg):
        expected.setdefault(states.shape[0], []).append((states, adj))
    got = _all_windows(ds)
    assert sorted(got) == sorted(expected)
    for n, windows in expected.items():  # within one n, chunks keep the recording order
        assert len(got[n]) == len(windows)
        for (s, a), (gs, ga) in zip(windows, got[n], strict=True):
            assert gs.dtype == np.float32 and ga.dtype == np.float32
            np.testing.assert_array_equal(gs, s.astype(np.float32))
            np.testing.assert_array_equal(ga, a.astype(np.float32))
    assert all(info.n_windows <= cfg.chunk_size for info in ds.chunks)


def test_metadata_fields(tmp_path: Path) -> None:
    cfg = tiny_record(tmp_path)
    ds = open_dataset(record(cfg))
    meta = json.loads((ds.path / METADATA_NAME).read_text())
    assert meta["format"] == FORMAT and meta["format_version"] == FORMAT_VERSION
    assert meta["seed"] == 5 and meta["source"] == "flocking"
    assert meta["config"]["window"] == 4 and meta["config"]["episodes"]["n_robots"] == [4, 6]
    assert isinstance(meta["package_version"], str) and meta["package_version"]
    assert meta["window_length"] == 4 and meta["state_dim"] == 2
    assert meta["n_windows"] == len(ds) == sum(meta["windows_per_robot_count"].values())
    files = sorted(p.name for p in ds.path.iterdir())
    assert files == sorted([METADATA_NAME] + [c["file"] for c in meta["chunks"]])
    for chunk in meta["chunks"]:
        assert (ds.path / chunk["file"]).stat().st_size == chunk["bytes"]


def test_same_seed_same_dataset(tmp_path: Path) -> None:
    a = open_dataset(record(tiny_record(tmp_path, out=str(tmp_path / "a"))))
    b = open_dataset(record(tiny_record(tmp_path, out=str(tmp_path / "b"))))
    assert len(a.chunks) == len(b.chunks)
    for i in range(len(a.chunks)):
        for x, y in zip(a.load_chunk(i), b.load_chunk(i), strict=True):
            np.testing.assert_array_equal(x, y)


def test_crash_during_second_chunk_leaves_no_dataset(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = np.savez
    calls = {"n": 0}

    def failing_savez(handle: IO[bytes], **arrays: np.ndarray) -> None:
        calls["n"] += 1
        if calls["n"] == 2:
            handle.write(b"partial bytes")
            raise OSError("disk on fire")
        return real(handle, **arrays)

    monkeypatch.setattr(dataset_mod.np, "savez", failing_savez)
    cfg = tiny_record(tmp_path, source="gaussian", n_episodes=6, chunk_size=2)
    with pytest.raises(OSError, match="disk on fire"):
        record(cfg)
    out = Path(cfg.out_dir)
    assert not (out / METADATA_NAME).exists()
    assert [p.name for p in out.iterdir()] == ["chunk-00000.npz"]  # no temp or partial file
    with pytest.raises(ValueError, match=re.escape(f"dataset {str(out)!r} has no metadata.json")):
        open_dataset(out)


def test_truncated_chunk_is_a_clear_error(tmp_path: Path) -> None:
    ds = open_dataset(record(tiny_record(tmp_path, source="gaussian")))
    chunk = ds.path / ds.chunks[0].file
    chunk.write_bytes(chunk.read_bytes()[:100])
    with pytest.raises(ValueError, match=r"chunk-00000\.npz.* is truncated"):
        open_dataset(ds.path)
    # Same size but garbage (the size check passes; decoding must not).
    size = ds.chunks[0].bytes
    chunk.write_bytes(b"\0" * size)
    with pytest.raises(ValueError, match=r"chunk-00000\.npz.* truncated or corrupt"):
        open_dataset(ds.path).load_chunk(0)


def test_foreign_and_wrong_version_are_clear_errors(tmp_path: Path) -> None:
    ds = open_dataset(record(tiny_record(tmp_path, source="gaussian")))
    meta_file = ds.path / METADATA_NAME
    meta = json.loads(meta_file.read_text())
    meta_file.write_text(json.dumps({**meta, "format_version": 99}))
    with pytest.raises(ValueError, match="has format_version 99"):
        open_dataset(ds.path)
    meta_file.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(ValueError, match=re.escape("format = 'something-else'")):
        open_dataset(ds.path)
    meta_file.write_bytes(b"\x89PNG\r\n")
    with pytest.raises(ValueError, match=str(meta_file)):
        open_dataset(ds.path)
    with pytest.raises(FileNotFoundError, match="is not a directory"):
        open_dataset(tmp_path / "nowhere")


def test_gaussian_windows_and_graphs(tmp_path: Path) -> None:
    cfg = tiny_record(
        tmp_path,
        source="gaussian",
        n_episodes=5,
        samples=40,
        episodes=EpisodeConfig(n_robots=(5, 7), edge_probability=(0.3, 0.5)),
    )
    ds = open_dataset(record(cfg))
    assert ds.window_length == 40 and len(ds) == 5
    for ci, info in enumerate(ds.chunks):
        states, adj = ds.load_chunk(ci)
        assert states.shape == (info.n_windows, info.n_robots, 40, 2)
        assert np.isfinite(states).all()
        np.testing.assert_array_equal(adj, np.swapaxes(adj, 1, 2))
        assert set(np.unique(adj)) <= {0.0, 1.0}
        assert (np.diagonal(adj, axis1=1, axis2=2) == 0).all()


def test_batches_same_n_and_seeded(tmp_path: Path) -> None:
    ds = open_dataset(record(tiny_record(tmp_path, source="gaussian", n_episodes=9)))
    first = [s for s, _ in ds.batches(2, np.random.default_rng(1))]
    again = [s for s, _ in ds.batches(2, np.random.default_rng(1))]
    assert all(np.array_equal(x, y) for x, y in zip(first, again, strict=True))
    assert sum(len(s) for s in first) == len(ds)
    assert all(s.ndim == 4 and len(s) <= 2 for s in first)


def test_existing_out_needs_overwrite(tmp_path: Path) -> None:
    cfg = tiny_record(tmp_path, source="gaussian")
    record(cfg)
    with pytest.raises(ValueError, match="pass --overwrite"):
        record(cfg)
    cfg2 = tiny_record(tmp_path, source="gaussian", overwrite=True, n_episodes=1)
    assert len(open_dataset(record(cfg2))) == 1


@pytest.mark.parametrize(
    ("field", "value"), [("n_episodes", 0), ("chunk_size", 0), ("sigma", -1.0), ("window", 99)]
)
def test_bad_config_names_the_field(tmp_path: Path, field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        record(tiny_record(tmp_path, **{field: value}))
