"""The fixed held-out evaluation set of online training and its metrics.

Windows are made by :mod:`training.windows` (the one road for windows)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from identifier import GraphIdentifier, metrics

from .config import EnvName, EvalConfig, Target
from .windows import Episode, collect_windows, draw_episode, draw_team, make_env

__all__ = [
    "WindowBatch",
    "build_heldout",
    "collect_windows",
    "draw_episode",
    "draw_team",
    "evaluate",
    "make_env",
]


@dataclass(frozen=True)
class WindowBatch:
    """Held-out windows sharing one robot count.

    Attributes:
        states: (B, n, d, 2) positions, metres.
        target: (B, n, n) ground-truth adjacency over each window.
    """

    states: torch.Tensor
    target: torch.Tensor


def build_heldout(
    env_name: EnvName, cfg: EvalConfig, *, seed: int, length: int, target: Target, max_cycles: int
) -> list[WindowBatch]:
    """The fixed held-out set, one batch per robot count, a pure function of ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([seed + cfg.seed_offset, 2]))
    densities = cfg.desired_distance if env_name == "flocking" else cfg.edge_probability
    batches = []
    for n in cfg.n_robots:
        states, adjs = [], []
        for value in densities:
            if env_name == "flocking":
                options = {"desired_distance": float(value), "spawn_size": cfg.spawn_size}
            else:
                options = {"p": float(value)}
            episode = Episode(n_robots=n, seed=int(rng.integers(2**31 - 1)), options=options)
            s, a = collect_windows(
                env_name,
                episode,
                length=length,
                target=target,
                count=cfg.windows_per_episode,
                max_cycles=max_cycles,
            )
            states.append(s)
            adjs.append(a)
        batches.append(
            WindowBatch(
                states=torch.from_numpy(np.concatenate(states)),
                target=torch.from_numpy(np.concatenate(adjs)),
            )
        )
    return batches


@torch.no_grad()
def evaluate(
    model: GraphIdentifier, batches: list[WindowBatch], *, threshold: float
) -> dict[str, float]:
    """Held-out metrics, averaged over every window of every batch.

    Returns:
        mae, l1_sum, f1 (at ``threshold``), f1_at_k (F1@|E|), auroc, and l1_sum_empty,
        the l1_sum of predicting no edge at all: a model that does not beat it has not
        identified anything.
    """
    model.eval()
    param = next(model.parameters())
    sums: dict[str, float] = {}
    counts: dict[str, int] = {}
    for batch in batches:
        states = batch.states.to(param)
        target = batch.target.to(param)
        adj_hat = model(states)
        truth = (target > threshold).to(target.dtype) * target
        values = {
            "mae": metrics.mae(adj_hat, target),
            "l1_sum": metrics.l1_sum(adj_hat, target),
            "f1": metrics.f1(adj_hat, target, threshold=threshold),
            "f1_at_k": metrics.f1_at_k(adj_hat, truth),
            "auroc": metrics.auroc(adj_hat, truth),
            "l1_sum_empty": metrics.l1_sum(torch.zeros_like(target), target),
        }
        for key, value in values.items():
            finite = value[torch.isfinite(value)]  # AUROC is undefined for an edgeless window
            sums[key] = sums.get(key, 0.0) + float(finite.sum())
            counts[key] = counts.get(key, 0) + int(finite.numel())
    return {key: sums[key] / counts[key] if counts[key] else float("nan") for key in sums}
