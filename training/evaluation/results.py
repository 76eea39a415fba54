"""What a protocol produced: its rows (every method, every cell), how they are scored and written.

Scores come from :func:`identifier.metrics.summary` (the one definition of a true edge); the
markdown report (:mod:`training.evaluation.report`) and the figures
(:mod:`training.evaluation.figures`) read a :class:`ProtocolResult`.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from identifier import metrics
from training.core.runtime import atomic_write

__all__ = ["METRICS", "ProtocolResult", "score", "write_csv", "write_text"]

METRICS = ("mae", "l1_sum", "auroc", "auprc", "f1_at_k", "f1")
"""The metrics of every row, in column order."""


@dataclass
class ProtocolResult:
    """Aggregated results of one protocol.

    Attributes:
        name: protocol name.
        key_names: the cell coordinates' names, e.g. ("n", "p").
        rows: one dict per (cell, method): keys, ``method``, ``count``, ``<metric>`` (mean)
            and ``<metric>_std``.
        models: names of the learned methods (ours first).
        examples: method -> (prediction, target) (n, n) of one example window, for panels.
        seconds: wall time of the protocol.
        tuned: each baseline's parameters chosen on the validation split (empty: defaults).
    """

    name: str
    key_names: tuple[str, ...]
    rows: list[dict[str, Any]] = field(default_factory=list)
    models: list[str] = field(default_factory=list)
    examples: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    seconds: float = 0.0
    tuned: dict[str, dict[str, Any]] = field(default_factory=dict)


def score(pred: torch.Tensor, target: torch.Tensor, threshold: float) -> dict[str, np.ndarray]:
    """Per-window :data:`METRICS` of :func:`identifier.metrics.summary` (true edge:
    ``w > threshold``): (B, n, n) prediction and target -> metric -> (B,) float64 values."""
    out = metrics.summary(pred, target, threshold=threshold, names=METRICS)
    return {k: v.double().numpy() for k, v in out.items()}


def write_csv(result: ProtocolResult, path: Path) -> None:
    """Every row of ``result`` as CSV, atomically."""
    cols = [*result.key_names, "method", "count"]
    cols += [c for k in METRICS for c in (k, f"{k}_std")]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    writer.writeheader()
    for row in result.rows:
        writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    write_text(path, buf.getvalue())


def write_text(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    data = text.encode()
    atomic_write(path, lambda fh: fh.write(data))
