"""Recorded datasets of trajectory windows and ground-truth graphs (format: docs/datasets.md).

A dataset is a directory holding ``chunk-00000.npz``, ``chunk-00001.npz``, ... and
``metadata.json``. Each chunk holds ``states`` (B, n, d, s) float32 and ``adj`` (B, n, n)
float32 for windows that share the robot count n. Every file is written atomically and
``metadata.json`` last, so a dataset whose metadata exists lists only complete chunks
(`training.core.dataset_writer`). This module reads them.
"""

from __future__ import annotations

import json
import zipfile
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from training.core.dataset_files import (
    FORMAT,
    FORMAT_VERSION,
    METADATA_NAME,
    check_chunk_entry,
    count,
)

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "METADATA_NAME",
    "BatchRef",
    "ChunkInfo",
    "Dataset",
    "open_dataset",
]


@dataclass(frozen=True)
class ChunkInfo:
    """One chunk file as listed in ``metadata.json``.

    Attributes:
        file: file name inside the dataset directory.
        n_robots: robot count n shared by every window of the chunk.
        n_windows: windows B in the chunk.
        bytes: file size, bytes (a shorter file is truncated).
    """

    file: str
    n_robots: int
    n_windows: int
    bytes: int


@dataclass(frozen=True)
class BatchRef:
    """A minibatch by reference: windows ``indices`` of chunk ``chunk`` of dataset ``dataset``."""

    dataset: int
    chunk: int
    indices: tuple[int, ...]


class Dataset:
    """A recorded dataset opened by :func:`open_dataset`; chunks are decoded lazily.

    Attributes:
        path: the dataset directory.
        metadata: the parsed ``metadata.json``.
        chunks: the chunk list.
    """

    def __init__(self, path: Path, meta: dict, *, cache_bytes: int = 2**30) -> None:
        self.path = path
        self.metadata = meta
        self.chunks = [ChunkInfo(**c) for c in meta["chunks"]]
        self.cache_bytes = cache_bytes
        self._cache: OrderedDict[int, tuple[np.ndarray, np.ndarray]] = OrderedDict()

    def __len__(self) -> int:
        return sum(c.n_windows for c in self.chunks)

    @property
    def window_length(self) -> int:
        """Window length d, samples."""
        return int(self.metadata["window_length"])

    def load_chunk(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Chunk ``index``: states (B, n, d, s) and adj (B, n, n), float32, read-only.

        Raises:
            ValueError: if the file is truncated, corrupt or holds other arrays than listed.
        """
        if index in self._cache:
            self._cache.move_to_end(index)
            return self._cache[index]
        info = self.chunks[index]
        file = self.path / info.file
        try:
            with np.load(file, allow_pickle=False) as npz:
                states, adj = npz["states"], npz["adj"]
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
            raise ValueError(f"dataset chunk {str(file)!r} is truncated or corrupt: {exc}") from exc
        d, s = self.window_length, int(self.metadata["state_dim"])
        want = (info.n_windows, info.n_robots, d, s)
        if states.shape != want or adj.shape != (*want[:2], info.n_robots):
            raise ValueError(
                f"dataset chunk {str(file)!r} holds states {states.shape}, adj {adj.shape}; "
                f"metadata lists states {want}"
            )
        if states.dtype != np.float32 or adj.dtype != np.float32:
            raise ValueError(f"dataset chunk {str(file)!r} is not float32")
        if not (np.isfinite(states).all() and np.isfinite(adj).all()):  # once per decode
            raise ValueError(f"dataset chunk {str(file)!r} holds non-finite values")
        states.flags.writeable = False
        adj.flags.writeable = False
        self._cache[index] = (states, adj)
        while len(self._cache) > 1 and sum(a.nbytes + b.nbytes for a, b in self._cache.values()) > (
            self.cache_bytes
        ):
            self._cache.popitem(last=False)
        return states, adj

    def take(self, ref: BatchRef) -> tuple[np.ndarray, np.ndarray]:
        """The windows of ``ref``: states (B, n, d, s), adj (B, n, n) float32 copies."""
        states, adj = self.load_chunk(ref.chunk)
        idx = np.asarray(ref.indices, dtype=np.intp)
        return states[idx], adj[idx]

    def plan(
        self,
        batch_size: int,
        rng: np.random.Generator,
        *,
        dataset: int = 0,
        exclude: dict[int, set[int]] | None = None,
    ) -> list[BatchRef]:
        """One epoch of minibatches, each of same-n windows from one chunk, in ``rng`` order.

        Windows are permuted inside each chunk and cut into ``batch_size`` pieces (the last
        piece of a chunk may be smaller); the batch list is then shuffled.

        Args:
            batch_size: windows per minibatch (>= 1).
            rng: the generator that orders the epoch.
            dataset: the index written into every `BatchRef`.
            exclude: chunk index -> window indices to leave out (a held-out split).
        """
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size!r}")
        refs: list[BatchRef] = []
        for ci, info in enumerate(self.chunks):
            skip = (exclude or {}).get(ci, set())
            keep = np.asarray([i for i in range(info.n_windows) if i not in skip], dtype=np.intp)
            order = rng.permutation(keep)
            for start in range(0, len(order), batch_size):
                piece = tuple(int(i) for i in order[start : start + batch_size])
                refs.append(BatchRef(dataset, ci, piece))
        perm = rng.permutation(len(refs))
        return [refs[i] for i in perm]

    def batches(
        self, batch_size: int, rng: np.random.Generator
    ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """Iterate one epoch of (states (B, n, d, s), adj (B, n, n)) minibatches (see `plan`)."""
        for ref in self.plan(batch_size, rng):
            yield self.take(ref)


def open_dataset(path: str | Path, *, cache_bytes: int = 2**30) -> Dataset:
    """Open and validate a dataset directory written by `swarmgraph record`.

    Args:
        path: the dataset directory.
        cache_bytes: decoded chunks kept in memory, bytes (least recently used dropped).

    Raises:
        FileNotFoundError: if ``path`` is not a directory.
        ValueError: if it holds no (or a foreign, other-version, corrupt) ``metadata.json``,
            or a listed chunk is missing or truncated.
    """
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"dataset {str(path)!r} is not a directory")
    meta_file = path / METADATA_NAME
    if not meta_file.is_file():
        raise ValueError(f"dataset {str(path)!r} has no {METADATA_NAME} (incomplete recording?)")
    try:
        meta = json.loads(meta_file.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{str(meta_file)!r} is not valid JSON: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise ValueError(f"{str(meta_file)!r} is not a {FORMAT} file (format = {got!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{str(meta_file)!r} has format_version {meta.get('format_version')!r}; "
            f"this swarmgraph reads version {FORMAT_VERSION}"
        )
    for key in ("chunks", "window_length", "state_dim"):
        if key not in meta:
            raise ValueError(f"{str(meta_file)!r} lacks the {key!r} field")
    for key in ("window_length", "state_dim"):
        if not count(meta[key], 0):
            raise ValueError(f"{str(meta_file)!r}: {key} must be an int >= 0, got {meta[key]!r}")
    if not isinstance(meta["chunks"], list):
        raise ValueError(f"{str(meta_file)!r}: chunks must be a list, got {meta['chunks']!r}")
    for chunk in meta["chunks"]:
        check_chunk_entry(path, meta_file, chunk)
    return Dataset(path, meta, cache_bytes=cache_bytes)
