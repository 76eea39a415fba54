"""What offline training reads, and in which order: the held-out split and the epoch plans.

Both are pure functions of (seed, data): the held-out windows of chunk c of dataset i are
``SeedSequence([seed, 4, i, c])``'s choice, the minibatch order of epoch e is
``SeedSequence([seed, 3, e])``'s, so a resumed run recomputes the epoch in progress.
"""

from __future__ import annotations

import hashlib

import numpy as np
import torch

from training.core.dataset import BatchRef, Dataset, open_dataset
from training.core.heldout import WindowBatch
from training.offline.config import OfflineConfig

__all__ = ["epoch_plan", "heldout_batches", "heldout_split", "parameter_digest"]


def parameter_digest(model: torch.nn.Module) -> str:
    """SHA-256 of every parameter's bytes, in ``state_dict`` order (replica comparison)."""
    h = hashlib.sha256()
    for name, tensor in model.state_dict().items():
        h.update(name.encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def heldout_split(cfg: OfflineConfig, data: list[Dataset]) -> list[dict[int, set[int]]]:
    """Per dataset, chunk -> held-out window indices (empty when ``heldout`` is given)."""
    split: list[dict[int, set[int]]] = []
    for di, ds in enumerate(data):
        chosen: dict[int, set[int]] = {}
        if cfg.heldout is None and cfg.heldout_fraction > 0:
            for ci, info in enumerate(ds.chunks):
                rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 4, di, ci]))
                k = round(cfg.heldout_fraction * info.n_windows)
                chosen[ci] = {int(i) for i in rng.permutation(info.n_windows)[:k]}
        split.append(chosen)
    return split


def heldout_batches(
    cfg: OfflineConfig, data: list[Dataset], split: list[dict[int, set[int]]]
) -> list[WindowBatch]:
    """The held-out windows, at most ``heldout_max_windows``, one `WindowBatch` per n."""
    sources: list[tuple[Dataset, dict[int, set[int]] | None]]
    if cfg.heldout is not None:
        sources = [(open_dataset(cfg.heldout), None)]
    else:
        sources = list(zip(data, split, strict=True))
    by_n: dict[int, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    left = cfg.heldout_max_windows
    for ds, chosen in sources:
        for ci, info in enumerate(ds.chunks):
            idx = list(range(info.n_windows)) if chosen is None else sorted(chosen.get(ci, ()))
            idx = idx[:left]
            if not idx:
                continue
            states, adj = ds.take(BatchRef(0, ci, tuple(idx)))
            group = by_n.setdefault(info.n_robots, ([], []))
            group[0].append(states)
            group[1].append(adj)
            left -= len(idx)
    return [
        WindowBatch(torch.from_numpy(np.concatenate(s)), torch.from_numpy(np.concatenate(a)))
        for _, (s, a) in sorted(by_n.items())
    ]


def epoch_plan(
    cfg: OfflineConfig,
    data: list[Dataset],
    split: list[dict[int, set[int]]],
    epoch: int,
    world_size: int,
) -> list[BatchRef]:
    """The minibatches of ``epoch`` in order: a pure function of (seed, epoch, data).

    Minibatches smaller than the number of processes are dropped, so every process
    gets at least one window of every step.
    """
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 3, epoch]))
    refs: list[BatchRef] = []
    for di, ds in enumerate(data):
        refs += ds.plan(cfg.batch_size, rng, dataset=di, exclude=split[di])
    order = rng.permutation(len(refs))
    return [refs[i] for i in order if len(refs[i].indices) >= world_size]
