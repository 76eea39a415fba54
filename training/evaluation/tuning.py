"""Tune every baseline's free parameter on a validation split of the same protocol.

A baseline is only as strong as its free parameter: the Kalofolias degree, the paper
baseline's (α, β), the threshold radius and the regressions' ridges are each chosen on windows
drawn from the same protocol with another seed (a reduced copy of the protocol), maximising the
protocol's headline metric (AUROC for the formation-type protocols, F1@|E| for the flocking
ones); the test windows are never seen. Parameter-free baselines need no tuning.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch

from identifier import metrics
from training.evaluation.config import EvaluateConfig
from training.evaluation.methods import baseline_methods, default_params, feasible_degree
from training.evaluation.protocols import Cell

VALIDATION_SEED_OFFSET = 7919
"""Added to the protocol seed for the validation split (a prime: no overlap with test draws)."""

HEADLINE = {"flocking": "f1_at_k", "flocking-outages": "f1_at_k"}
"""The metric a protocol's baselines are tuned on (others: AUROC)."""

GRIDS: dict[str, dict[str, tuple[Any, ...]]] = {
    "paper_baseline": {"alpha": (0.01, 0.1, 1.0), "beta": (1e-5, 1e-4, 1e-3)},
    "kalofolias": {"avg_degree": (2.0, 5.0, 10.0, 20.0)},
    "distance_threshold": {"radius": (0.25, 0.5, 0.8, 1.2, 2.0, 4.0)},
    "partial_correlation": {"ridge": (1e-4, 1e-3, 1e-2, 1e-1)},
    "var1_least_squares": {"ridge": (0.0, 1e-4, 1e-2)},
    "acceleration_regression": {"ridge": (1e-8, 1e-6, 1e-4, 1e-2), "signed": (True, False)},
    "acceleration_regression_first_order": {
        "ridge": (1e-8, 1e-6, 1e-4, 1e-2),
        "signed": (True, False),
    },
    "reciprocal_regression": {"ridge": (1e-10, 1e-8, 1e-6, 1e-4), "signed": (True, False)},
    "reciprocal_regression_first_order": {
        "ridge": (1e-10, 1e-8, 1e-6, 1e-4),
        "signed": (True, False),
    },
    "attractive_regression": {"ridge": (1e-10, 1e-8, 1e-6, 1e-4)},
    "attractive_regression_first_order": {"ridge": (1e-10, 1e-8, 1e-6, 1e-4)},
    "equal_gain_posterior": {"ridge": (1e-10, 1e-6)},
    "equal_gain_posterior_first_order": {"ridge": (1e-10, 1e-6)},
    "spectral_precision_thresholded": {"threshold": (0.3, 0.5, 0.7)},
}
"""The values tried for each baseline's free parameters (the full product)."""


def validation_config(protocol: str, cfg: EvaluateConfig) -> EvaluateConfig:
    """A reduced copy of the protocol with another seed: the validation split."""
    seed = cfg.seed + VALIDATION_SEED_OFFSET
    reduced: dict[str, dict[str, Any]] = {
        "formation": {"graphs": 2, "n_values": (20, 50)},
        "size": {"graphs": 2, "size_n_values": (20, 50)},
        "physical": {
            "physical_episodes": 1,
            "physical_windows": tuple(w for w in cfg.physical_windows if w <= 2000)[-2:]
            or cfg.physical_windows[:1],
            "physical_strides": (1,),
        },
        "flocking": {"flocking_episodes": 1},
        "flocking-outages": {"outage_episodes": 1},
    }
    changes: dict[str, Any] = {"seed": seed, **reduced[protocol]}
    return dataclasses.replace(cfg, **changes)


def _score(
    method: Callable[[torch.Tensor], torch.Tensor], cells: list[Cell], metric: str, threshold: float
) -> float:
    values = []
    for cell in cells:
        pred = method(cell.states)
        out = metrics.summary(pred, cell.target, threshold=threshold, names=(metric,))
        v = out[metric].double().numpy()
        values.extend(v[np.isfinite(v)].tolist())
    return float(np.mean(values)) if values else -math.inf


def _combinations(grid: dict[str, tuple[Any, ...]]) -> Iterator[dict[str, Any]]:
    keys = list(grid)
    for values in itertools.product(*(grid[k] for k in keys)):
        yield dict(zip(keys, values, strict=True))


def tune(
    protocol: str, cfg: EvaluateConfig, cells: list[Cell], threshold: float
) -> tuple[dict[str, dict[str, Any]], dict[str, float]]:
    """Choose each baseline's parameters on the validation ``cells``.

    Returns:
        the chosen parameters per baseline (for
        :func:`training.evaluation.methods.baseline_methods`) and each chosen setting's
        validation score.
    """
    metric = HEADLINE.get(protocol, "auroc")
    chosen: dict[str, dict[str, Any]] = {}
    scores: dict[str, float] = {}
    defaults = default_params(protocol)
    smallest = min(c.target.shape[-1] for c in cells)
    for name, grid in GRIDS.items():
        best, best_score = defaults[name], -math.inf
        for combo in _combinations(grid):
            if (
                name == "kalofolias"
                and feasible_degree(combo["avg_degree"], smallest) < combo["avg_degree"]
            ):
                continue  # capped, it would be a degree the validation teams cannot take
            method = baseline_methods(protocol, cfg.iterations, {name: combo})[name]
            value = _score(method, cells, metric, threshold)
            if value > best_score + 1e-12:
                best, best_score = combo, value
        chosen[name], scores[name] = best, best_score
    return chosen, scores


def describe(params: dict[str, dict[str, Any]]) -> str:
    """One line per tuned baseline: ``name: key=value, …``."""

    def value(v: Any) -> str:
        return f"{v:g}" if isinstance(v, float) else str(v)

    return "; ".join(
        f"{name}: " + ", ".join(f"{k}={value(v)}" for k, v in combo.items())
        for name, combo in params.items()
    )
