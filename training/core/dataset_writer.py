"""Write a recorded dataset: chunk files of same-n windows, then ``metadata.json``.

The format is :mod:`training.core.dataset`'s (docs/datasets.md); every file is written
atomically and the metadata last, so an interrupted recording is never read as a dataset.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import IO

import numpy as np

from training.core.dataset import ChunkInfo
from training.core.dataset_files import FORMAT, FORMAT_VERSION, METADATA_NAME
from training.core.runtime import atomic_write

__all__ = ["DatasetWriter", "package_version"]


def package_version() -> str:
    """The installed swarmgraph version ("unknown" when run from an uninstalled tree)."""
    try:
        return importlib_metadata.version("swarmgraph")
    except importlib_metadata.PackageNotFoundError:
        return "unknown"


def _real_array(name: str, value: object) -> np.ndarray:
    """``value`` as float32, refusing what a cast would change (strings, complex) or NaN."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    arr = arr.astype(np.float32)
    if not np.isfinite(arr).all():
        bad = int((~np.isfinite(arr)).sum())
        raise ValueError(f"{name} must be finite (in float32), got {bad} non-finite values")
    return arr


class DatasetWriter:
    """Stream windows to a dataset directory, one chunk file per full group of same-n windows.

    Memory holds at most one open chunk per robot count. Call :meth:`close` to write the
    metadata; without it the directory is not a dataset (`open_dataset` refuses it).
    """

    def __init__(self, path: Path, *, chunk_size: int, max_chunk_bytes: int) -> None:
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size!r}")
        if max_chunk_bytes < 1:
            raise ValueError(f"max_chunk_bytes must be >= 1, got {max_chunk_bytes!r}")
        self.path = Path(path)
        self.chunk_size = chunk_size
        self.max_chunk_bytes = max_chunk_bytes
        self.chunks: list[ChunkInfo] = []
        self._open: dict[int, tuple[list[np.ndarray], list[np.ndarray]]] = {}
        self._shape: tuple[int, int] | None = None  # (d, s) shared by every window

    def add(self, states: np.ndarray, adj: np.ndarray) -> None:
        """Append one window: states (n, d, s) and its target adjacency (n, n).

        Raises:
            ValueError: for non-real (string, complex, bool, object) or non-finite arrays,
                or shapes that do not match.
        """
        states, adj = _real_array("states", states), _real_array("adj", adj)
        if states.ndim != 3 or adj.shape != (states.shape[0], states.shape[0]):
            raise ValueError(
                f"window must be states (n, d, s) with adj (n, n), got {states.shape}, {adj.shape}"
            )
        if self._shape is None:
            self._shape = (states.shape[1], states.shape[2])
        elif states.shape[1:] != self._shape:
            raise ValueError(f"all windows need (d, s) = {self._shape}, got {states.shape[1:]}")
        n = states.shape[0]
        group = self._open.setdefault(n, ([], []))
        group[0].append(states)
        group[1].append(adj)
        size = len(group[0]) * (states.nbytes + adj.nbytes)
        if len(group[0]) >= self.chunk_size or size >= self.max_chunk_bytes:
            self._flush(n)

    def _flush(self, n: int) -> None:
        states_list, adj_list = self._open.pop(n)
        states, adj = np.stack(states_list), np.stack(adj_list)
        name = f"chunk-{len(self.chunks):05d}.npz"

        def write(handle: IO[bytes]) -> None:
            np.savez(handle, states=states, adj=adj)

        atomic_write(self.path / name, write)
        size = (self.path / name).stat().st_size
        self.chunks.append(ChunkInfo(name, n, len(states_list), size))

    def close(self, **fields: object) -> dict:
        """Flush the open chunks, then write ``metadata.json`` (with ``fields``) atomically."""
        for n in sorted(self._open):
            self._flush(n)
        d, s = self._shape if self._shape is not None else (0, 0)
        counts: dict[str, int] = {}
        for c in self.chunks:
            counts[str(c.n_robots)] = counts.get(str(c.n_robots), 0) + c.n_windows
        meta = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "package_version": package_version(),
            **fields,
            "window_length": d,
            "state_dim": s,
            "n_windows": sum(c.n_windows for c in self.chunks),
            "windows_per_robot_count": counts,
            "chunks": [asdict(c) for c in self.chunks],
        }
        text = json.dumps(meta, indent=2).encode()

        def write_meta(handle: IO[bytes]) -> None:
            handle.write(text)

        atomic_write(self.path / METADATA_NAME, write_meta)
        return meta
