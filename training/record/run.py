"""`swarmgraph record`: write a dataset of windows and ground-truth graphs to disk.

Sources:

- ``flocking`` / ``formation``: scripted env episodes through `envs.TrajectoryWindow`,
  randomised exactly like online training (episode i is
  ``draw_episode(source, cfg.episodes, episode_rng(seed, i))``), ``windows_per_episode``
  windows evenly spaced in time per episode (`training.windows.collect_windows`).
- ``gaussian``: the paper's formation sampler; graph i draws n and p the same way, an
  Erdős–Rényi graph G(n, p) and one window ``x ~ N(0, L⁺ + σI)`` of ``samples`` steps.

Windows stream to chunk files as they are generated (docs/datasets.md).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
from tqdm import tqdm

from training.core.config import to_dict
from training.core.dataset import open_dataset
from training.core.dataset_files import remove_dataset
from training.core.dataset_writer import DatasetWriter
from training.core.runtime import RunLock, episode_rng
from training.record.config import RecordConfig, check_record
from training.windows import collect_windows, draw_episode, gaussian_window


def total_windows(cfg: RecordConfig) -> int:
    """Windows the recording aims for (env episodes can yield fewer if they end early)."""
    return cfg.n_episodes if cfg.source == "gaussian" else cfg.n_episodes * cfg.windows_per_episode


def generate(cfg: RecordConfig) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Yield (states (n, d, 2) float64, adj (n, n) float64) windows in recording order."""
    for i in range(cfg.n_episodes):
        rng = episode_rng(cfg.seed, i)
        if cfg.source == "gaussian":
            episode = draw_episode("formation", cfg.episodes, rng)
            sample_rng = np.random.default_rng(episode.seed)
            yield gaussian_window(
                episode.n_robots, episode.options["p"], cfg.samples, cfg.sigma, sample_rng
            )
            continue
        episode = draw_episode(cfg.source, cfg.episodes, rng)
        states_b, adj_b = collect_windows(
            cfg.source,
            episode,
            length=cfg.window,
            target=cfg.target,
            count=cfg.windows_per_episode,
            max_cycles=cfg.episodes.max_cycles,
        )
        yield from zip(states_b, adj_b, strict=True)


def _prepare_out(path: Path, overwrite: bool) -> None:
    """Make ``path`` an empty place for a new dataset; with ``overwrite`` replace an old one.

    Only a swarmgraph dataset (or the chunk files of an interrupted recording) is ever
    deleted, and only its own files (`training.core.dataset_files.remove_dataset`). Called with
    the directory's lock held.
    """
    if any(path.iterdir()):
        if not overwrite:
            raise ValueError(f"out {str(path)!r} is not empty; pass --overwrite to replace it")
        remove_dataset(path)


def record(cfg: RecordConfig) -> Path:
    """Write the dataset ``cfg`` describes and return its directory.

    One recorder at a time writes a directory (`training.core.runtime.RunLock`).

    Raises:
        ValueError: for a bad config value, or a non-empty ``out`` without ``overwrite``.
        RunDirError: if another recorder is writing ``out``.
    """
    check_record(cfg)
    path = Path(cfg.out_dir)
    if path.is_symlink() or (path.exists() and not path.is_dir()):
        raise ValueError(f"out {str(path)!r} exists and is not a directory")
    path.mkdir(parents=True, exist_ok=True)
    with RunLock(path):
        _prepare_out(path, cfg.overwrite)
        writer = DatasetWriter(
            path, chunk_size=cfg.chunk_size, max_chunk_bytes=int(cfg.max_chunk_mb * 2**20)
        )
        bar = tqdm(total=total_windows(cfg), disable=not cfg.progress, unit="win", desc="record")
        try:
            for states, adj in generate(cfg):
                writer.add(states, adj)
                bar.update(1)
        finally:
            bar.close()
        writer.close(source=cfg.source, seed=cfg.seed, config=to_dict(cfg))
    return path


def summary(path: Path) -> str:
    """The lines `swarmgraph record` prints when it ends."""
    ds = open_dataset(path)
    counts = ds.metadata["windows_per_robot_count"]
    per_n = ", ".join(f"n={n}: {c}" for n, c in sorted(counts.items(), key=lambda x: int(x[0])))
    return (
        f"dataset: {path}\n"
        f"windows: {len(ds)} in {len(ds.chunks)} chunks (d = {ds.window_length}; {per_n})"
    )


def main(cfg: RecordConfig) -> str:
    """`swarmgraph record`: write the dataset; the lines to print."""
    return summary(record(cfg))


__all__ = ["generate", "main", "record", "summary", "total_windows"]
