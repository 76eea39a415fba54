"""Held-out metrics of a model over batches of windows (online and offline training).

Scored by :func:`identifier.metrics.summary`, the one definition of a true edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from identifier import GraphIdentifier, metrics

__all__ = ["HELDOUT", "WindowBatch", "evaluate"]


@dataclass(frozen=True)
class WindowBatch:
    """Held-out windows sharing one robot count.

    Attributes:
        states: (B, n, d, 2) positions, metres.
        target: (B, n, n) ground-truth adjacency over each window.
    """

    states: torch.Tensor
    target: torch.Tensor


HELDOUT = ("mae", "l1_sum", "f1", "f1_at_k", "auroc", "l1_sum_empty")
"""The held-out metrics (:func:`identifier.metrics.summary`), in the order they are logged."""


@torch.no_grad()
def evaluate(
    model: GraphIdentifier, batches: list[WindowBatch], *, threshold: float
) -> dict[str, float]:
    """Held-out metrics, averaged over every window of every batch.

    Returns:
        :data:`HELDOUT` of :func:`identifier.metrics.summary` (true edge: ``w > threshold``),
        each the mean of its finite values; ``l1_sum_empty`` is the l1_sum of predicting no
        edge at all: a model that does not beat it has not identified anything.
    """
    model.eval()
    param = next(model.parameters())
    sums: dict[str, float] = {}
    counts: dict[str, int] = {}
    for batch in batches:
        states = batch.states.to(param)
        target = batch.target.to(param)
        values = metrics.summary(model(states), target, threshold=threshold, names=HELDOUT)
        for key, value in values.items():
            finite = value[torch.isfinite(value)]  # AUROC is undefined for an edgeless window
            sums[key] = sums.get(key, 0.0) + float(finite.sum())
            counts[key] = counts.get(key, 0) + int(finite.numel())
    return {key: sums[key] / counts[key] if counts[key] else float("nan") for key in sums}
