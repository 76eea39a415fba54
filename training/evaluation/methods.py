"""The methods every protocol scores: the learned identifiers and every baseline.

A method maps (B, n, d, s) float64 trajectories to (B, n, n) edge scores or weights.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from identifier import GraphIdentifier, baselines

__all__ = [
    "PAPER_BASELINE",
    "Method",
    "baseline_methods",
    "default_params",
    "feasible_degree",
    "identifier_method",
]

Method = Callable[[torch.Tensor], torch.Tensor]
"""(B, n, d, s) float64 trajectories -> (B, n, n) edge scores / weights."""


def identifier_method(model: GraphIdentifier, iterations: int, chunk: int = 4) -> Method:
    """The identifier as a method, solver capped at ``iterations`` (a view of ``model`` sharing
    its parameters; ``model`` itself is not changed), run ``chunk`` windows at a time (bounds
    memory at d = 10⁴)."""
    view = model.with_solver(iterations=iterations).eval()

    @torch.no_grad()
    def run(states: torch.Tensor) -> torch.Tensor:
        parts = [view(states[k : k + chunk]) for k in range(0, states.shape[0], chunk)]
        return torch.cat(parts).double()

    return run


def _empty(states: torch.Tensor) -> torch.Tensor:
    return states.new_zeros(states.shape[0], states.shape[1], states.shape[1])


PAPER_BASELINE = {"flocking": (0.1, 1e-5), "flocking-outages": (0.1, 1e-5)}
"""The paper's fixed (α, β) per protocol (formation: 0.2, 1e-4)."""


def default_params(protocol: str) -> dict[str, dict[str, Any]]:
    """Each baseline's free parameters before tuning: the paper's values and our defaults."""
    alpha, beta = PAPER_BASELINE.get(protocol, (0.2, 1e-4))
    return {
        "paper_baseline": {"alpha": alpha, "beta": beta},
        "kalofolias": {"avg_degree": 5.0},
        "distance_threshold": {"radius": 1.2},
        "partial_correlation": {"ridge": 1e-3},
        "var1_least_squares": {"ridge": 1e-3},
        "acceleration_regression": {"ridge": 1e-6, "signed": True},
        "acceleration_regression_first_order": {"ridge": 1e-6, "signed": True},
        "reciprocal_regression": {"ridge": 1e-10, "signed": True},
        "reciprocal_regression_first_order": {"ridge": 1e-10, "signed": True},
        "attractive_regression": {"ridge": 1e-10},
        "attractive_regression_first_order": {"ridge": 1e-10},
        "equal_gain_posterior": {"ridge": 1e-10},
        "equal_gain_posterior_first_order": {"ridge": 1e-10},
        "spectral_precision_thresholded": {"threshold": 0.5},
    }


def feasible_degree(avg_degree: float, n: int) -> float:
    """Kalofolias' target average degree capped at n − 2, the largest it accepts for n robots
    (a degree tuned on larger validation teams then still applies to the smallest cells)."""
    return min(float(avg_degree), float(n - 2))


def baseline_methods(
    protocol: str, iterations: int, params: dict[str, dict[str, Any]] | None = None
) -> dict[str, Method]:
    """Every baseline of ``identifier.baselines`` with its parameters (``params`` overrides
    :func:`default_params`), and the empty graph (the reference every method must beat)."""
    prm = {**default_params(protocol), **(params or {})}
    pb, kal, thr = prm["paper_baseline"], prm["kalofolias"], prm["distance_threshold"]
    acc, acc1 = prm["acceleration_regression"], prm["acceleration_regression_first_order"]
    return {
        "paper_baseline": lambda x: baselines.paper_baseline(x, **pb, iterations=iterations),
        "kalofolias": lambda x: baselines.kalofolias(
            x, avg_degree=feasible_degree(kal["avg_degree"], x.shape[1]), iterations=iterations
        ),
        "distance_threshold": lambda x: baselines.distance_threshold(x, **thr),
        "neg_mean_distance": baselines.neg_mean_distance,
        "partial_correlation": lambda x: baselines.partial_correlation(
            x, **prm["partial_correlation"]
        ),
        "partial_correlation_centred": baselines.partial_correlation_centred,
        "var1_least_squares": lambda x: baselines.var1_least_squares(
            x, **prm["var1_least_squares"]
        ),
        "acceleration_regression": lambda x: baselines.acceleration_regression(x, **acc),
        "acceleration_regression_first_order": lambda x: baselines.acceleration_regression(
            x, **acc1, first_order=True
        ),
        "reciprocal_regression": lambda x: baselines.reciprocal_regression(
            x.double(), **prm["reciprocal_regression"]
        ),
        "reciprocal_regression_first_order": lambda x: baselines.reciprocal_regression(
            x.double(), **prm["reciprocal_regression_first_order"], first_order=True
        ),
        "attractive_regression": lambda x: baselines.attractive_regression(
            x.double(), **prm["attractive_regression"]
        ),
        "attractive_regression_first_order": lambda x: baselines.attractive_regression(
            x.double(), **prm["attractive_regression_first_order"], first_order=True
        ),
        "equal_gain_posterior": lambda x: baselines.equal_gain_posterior(
            x.double(), **prm["equal_gain_posterior"]
        ),
        "equal_gain_posterior_first_order": lambda x: baselines.equal_gain_posterior(
            x.double(), **prm["equal_gain_posterior_first_order"], first_order=True
        ),
        "spectral_precision": baselines.spectral_precision,
        "spectral_precision_thresholded": lambda x: baselines.spectral_precision(
            x, **prm["spectral_precision_thresholded"]
        ),
        "empty": _empty,
    }
