"""`record --overwrite` deletes a dataset's own files only; `open_dataset` checks every field."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import pytest

from training.core.dataset import METADATA_NAME, ChunkInfo, open_dataset
from training.core.dataset_files import CHUNK_FIELDS
from training.record import RecordConfig, record
from training.windows import EpisodeConfig


def _cfg(out: Path, **kw: object) -> RecordConfig:
    base: dict = {
        "source": "gaussian",
        "n_episodes": 3,
        "samples": 20,
        "out": str(out),
        "chunk_size": 2,
        "progress": False,
        "episodes": EpisodeConfig(n_robots=(4, 5)),
    }
    return RecordConfig(**{**base, **kw})


def _tree(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in path.rglob("*") if p.is_file()}


def _someones_folder(path: Path) -> dict[str, bytes]:
    (path / "sub").mkdir(parents=True)
    (path / "thesis.tex").write_text("two years of work")
    (path / "chunk-notes.txt").write_text("a name close to ours")
    (path / "sub" / "data.npz").write_bytes(b"not ours")
    return _tree(path)


def test_overwrite_refuses_a_folder_that_is_not_a_dataset(tmp_path: Path) -> None:
    out = tmp_path / "home"
    before = _someones_folder(out)
    with pytest.raises(ValueError, match=r"refusing to overwrite .*not a swarmgraph dataset"):
        record(_cfg(out, overwrite=True))
    assert _tree(out) == before, "files of a folder that is not a dataset were deleted"


def test_overwrite_refuses_a_foreign_metadata_file(tmp_path: Path) -> None:
    out = tmp_path / "other-tool"
    out.mkdir()
    (out / METADATA_NAME).write_text(json.dumps({"format": "zarr", "chunks": []}))
    (out / "chunk-00000.npz").write_bytes(b"someone else's chunk")
    before = _tree(out)
    with pytest.raises(ValueError, match=r"format = 'zarr'"):
        record(_cfg(out, overwrite=True))
    assert _tree(out) == before


def test_overwrite_replaces_only_the_datasets_own_files(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    record(_cfg(out, n_episodes=5))
    assert len(list(out.glob("chunk-*.npz"))) >= 3
    (out / "README.txt").write_text("notes about this dataset")
    (out / "extra").mkdir()
    (out / "extra" / "keep.bin").write_bytes(b"x")
    path = record(_cfg(out, n_episodes=1, overwrite=True))
    assert len(open_dataset(path)) == 1
    assert (out / "README.txt").read_text() == "notes about this dataset"
    assert (out / "extra" / "keep.bin").read_bytes() == b"x"
    listed = {c["file"] for c in json.loads((out / METADATA_NAME).read_text())["chunks"]}
    assert {p.name for p in out.glob("chunk-*.npz")} == listed, "old chunks were left behind"


def test_overwrite_clears_an_interrupted_recording(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    record(_cfg(out))
    (out / METADATA_NAME).unlink()  # killed before the metadata was written
    (out / ".chunk-00009.npz.abc123.tmp").write_bytes(b"half a chunk")
    assert len(open_dataset(record(_cfg(out, overwrite=True)))) == 3
    assert not list(out.glob(".*.tmp"))


def test_out_that_is_a_file_or_a_link_is_refused(tmp_path: Path) -> None:
    target = tmp_path / "elsewhere"
    _someones_folder(target)
    link = tmp_path / "link"
    link.symlink_to(target, target_is_directory=True)
    with pytest.raises(ValueError, match="exists and is not a directory"):
        record(_cfg(link, overwrite=True))
    assert (target / "thesis.tex").exists()


def _edit_meta(path: Path, edit: Callable[[dict], None]) -> None:
    meta = json.loads((path / METADATA_NAME).read_text())
    edit(meta)
    (path / METADATA_NAME).write_text(json.dumps(meta))


def _set_chunk(key: str, value: object) -> Callable[[dict], None]:
    return lambda meta: meta["chunks"][0].__setitem__(key, value)


@pytest.mark.parametrize(
    ("edit", "pattern"),
    [
        (_set_chunk("file", "../outside.npz"), r"chunk file '\.\./outside\.npz' is not a chunk"),
        (_set_chunk("file", "/etc/passwd"), r"chunk file '/etc/passwd' is not a chunk name"),
        (_set_chunk("file", "sub/chunk-00000.npz"), "is not a chunk name"),
        (lambda m: m["chunks"][0].pop("bytes"), r"exactly the fields .*got \['file', 'n_ro"),
        (_set_chunk("n_windows", "3"), r"n_windows must be an int >= 1, got '3'"),
        (_set_chunk("n_robots", True), r"n_robots must be an int >= 2, got True"),
        (lambda m: m.__setitem__("chunks", {"a": 1}), r"chunks must be a list, got \{'a': 1\}"),
        (lambda m: m["chunks"].append("chunk-9.npz"), "a chunks entry must have exactly"),
        (lambda m: m.__setitem__("window_length", -1), "window_length must be an int >= 0"),
        (lambda m: m.pop("state_dim"), "lacks the 'state_dim' field"),
    ],
)
def test_dataset_metadata_is_checked_field_by_field(
    tmp_path: Path, edit: Callable[[dict], None], pattern: str
) -> None:
    path = record(_cfg(tmp_path / "ds"))
    outside = tmp_path / "outside.npz"
    outside.write_bytes((path / "chunk-00000.npz").read_bytes())
    _edit_meta(path, edit)
    with pytest.raises(ValueError, match=pattern):
        open_dataset(path)


def test_a_chunk_that_is_a_symbolic_link_is_refused(tmp_path: Path) -> None:
    path = record(_cfg(tmp_path / "ds"))
    chunk = path / "chunk-00000.npz"
    elsewhere = tmp_path / "elsewhere.npz"
    chunk.rename(elsewhere)
    chunk.symlink_to(elsewhere)
    with pytest.raises(ValueError, match="is a symbolic link"):
        open_dataset(path)


def test_chunk_fields_match_the_chunk_info() -> None:
    assert CHUNK_FIELDS == tuple(f.name for f in dataclasses.fields(ChunkInfo))
