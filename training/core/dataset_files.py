"""Which files belong to a dataset: their names, their removal, the metadata's chunk entries.

Kept apart from `training.core.dataset` (reading and writing) so that both `swarmgraph record
--overwrite` and `open_dataset` apply one rule: a dataset is the directory's
``metadata.json`` (format ``swarmgraph-dataset``) and plain ``chunk-NNNNN.npz`` files
inside it; nothing else is ever deleted, and no listed chunk may point elsewhere.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

FORMAT = "swarmgraph-dataset"
FORMAT_VERSION = 1
METADATA_NAME = "metadata.json"
CHUNK_FIELDS = ("file", "n_robots", "n_windows", "bytes")
"""The fields of a ``chunks`` entry of the metadata (`training.core.dataset.ChunkInfo`)."""
CHUNK_NAME = re.compile(r"chunk-\d{5,}\.npz")
"""Names of chunk files (``chunk-00000.npz``); a listed chunk must be named so."""
_OWN_TEMP = re.compile(r"\.(chunk-\d{5,}\.npz|metadata\.json)\..+\.tmp")
"""Temporary files `training.core.runtime.atomic_write` leaves behind a killed recording."""


def _own_file(entry: Path) -> bool:
    """Whether ``entry`` is a file a recording writes (metadata, chunk or its temp file)."""
    name = entry.name
    named = name == METADATA_NAME or CHUNK_NAME.fullmatch(name) or _OWN_TEMP.fullmatch(name)
    return bool(named) and (entry.is_symlink() or entry.is_file())


def remove_dataset(path: Path) -> list[Path]:
    """Delete the dataset at ``path``: its metadata first, then its chunk and temp files.

    Nothing else in the directory is touched (sub-directories and foreign files stay), and
    a directory that is neither a swarmgraph dataset (by its ``metadata.json``) nor an
    interrupted recording (chunk files only, no metadata) is refused.

    Returns:
        the files deleted.

    Raises:
        ValueError: if ``path`` does not hold a swarmgraph dataset.
    """
    meta_file = path / METADATA_NAME
    entries = sorted(path.iterdir())
    if meta_file.is_file() and not meta_file.is_symlink():
        try:
            meta = json.loads(meta_file.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(
                f"refusing to overwrite {str(path)!r}: its {METADATA_NAME} is not readable "
                f"JSON ({exc}), so it may not be a swarmgraph dataset; delete it yourself"
            ) from exc
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
            raise ValueError(
                f"refusing to overwrite {str(path)!r}: its {METADATA_NAME} is not a {FORMAT} "
                f"file (format = {got!r}); only a swarmgraph dataset is ever deleted"
            )
    elif not entries or not all(_own_file(e) for e in entries):
        foreign = [e.name for e in entries if not _own_file(e)][:5]
        raise ValueError(
            f"refusing to overwrite {str(path)!r}: it is not a swarmgraph dataset (no "
            f"{METADATA_NAME}) and holds other files ({', '.join(foreign)}); "
            "choose another --out or delete it yourself"
        )
    # Invalidate first, so a crash while deleting never leaves a dataset listing gone chunks.
    removed = [meta_file] if meta_file.is_file() else []
    meta_file.unlink(missing_ok=True)
    for entry in entries:
        if entry.name != METADATA_NAME and _own_file(entry):
            entry.unlink()
            removed.append(entry)
    return removed


def count(value: object, low: int) -> bool:
    """Whether ``value`` is an int (not a bool) >= ``low``."""
    return isinstance(value, int) and not isinstance(value, bool) and value >= low


def check_chunk_entry(path: Path, meta_file: Path, chunk: object) -> None:
    """One ``chunks`` entry: its fields, a plain chunk name inside ``path``, its size."""
    fields = set(CHUNK_FIELDS)
    if not isinstance(chunk, dict) or set(chunk) != fields:
        got = sorted(chunk) if isinstance(chunk, dict) else chunk
        raise ValueError(
            f"{str(meta_file)!r}: a chunks entry must have exactly the fields "
            f"{sorted(fields)}, got {got!r}"
        )
    name = chunk["file"]
    if not isinstance(name, str) or not CHUNK_NAME.fullmatch(name):
        raise ValueError(
            f"{str(meta_file)!r}: chunk file {name!r} is not a chunk name (chunk-NNNNN.npz) "
            "inside the dataset directory"
        )
    for key, low in (("n_robots", 2), ("n_windows", 1), ("bytes", 1)):
        if not count(chunk[key], low):
            raise ValueError(
                f"{str(meta_file)!r}: chunk {name!r} {key} must be an int >= {low}, "
                f"got {chunk[key]!r}"
            )
    file = path / name
    if file.is_symlink():
        raise ValueError(f"dataset chunk {str(file)!r} is a symbolic link; refusing to follow it")
    if not file.is_file():
        raise ValueError(f"dataset {str(path)!r}: listed chunk {name!r} is missing")
    if file.stat().st_size != chunk["bytes"]:
        raise ValueError(
            f"dataset chunk {str(file)!r} is truncated or altered: "
            f"{file.stat().st_size} bytes, metadata lists {chunk['bytes']}"
        )
