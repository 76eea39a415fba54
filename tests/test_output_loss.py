"""The output cross-entropy of ``train_step`` (``output_weight``) and its train-motion field."""

from __future__ import annotations

import copy
import dataclasses

import pytest
import torch
from torch.nn import functional as F

from identifier import GraphIdentifier, IdentifierConfig
from training.core.step import train_step
from training.motion.config import MotionTrainConfig, check_motion


def _batch() -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(4)
    x = torch.randn(2, 6, 20, 2, generator=g, dtype=torch.float64).cumsum(2)
    w = torch.rand(2, 6, 6, generator=g, dtype=torch.float64)
    w = torch.triu(w * (w > 0.5), 1)
    return x, (w + w.transpose(1, 2)).float()  # graded weights in [0, 1] as soft labels


def _model() -> GraphIdentifier:
    torch.manual_seed(0)
    cfg = IdentifierConfig.motion_aware().replace(solver={"iterations": 20})
    return GraphIdentifier(cfg)


def _bce_of_probabilities(adj: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean over the off-diagonal pairs of each window, then over windows, in the
    probability form (a different formula from the logit form the step uses)."""
    n = adj.shape[-1]
    off = ~torch.eye(n, dtype=torch.bool)
    p = adj.double().clamp(1e-6, 1 - 1e-6)
    per_pair = F.binary_cross_entropy(p, target.double(), reduction="none")
    return torch.stack([b[off].mean() for b in per_pair]).mean()


@pytest.mark.parametrize("weight", [0.5, 2.0])
def test_adds_the_weighted_cross_entropy_of_the_output(weight: float) -> None:
    x, y = _batch()
    model = _model()
    twin = copy.deepcopy(model)
    with torch.no_grad():
        adj = model.eval()(x)
    plain = train_step(model, torch.optim.SGD(model.parameters(), lr=0.0), x, y)
    extra = train_step(twin, torch.optim.SGD(twin.parameters(), lr=0.0), x, y, output_weight=weight)
    expected = weight * _bce_of_probabilities(adj, y).item()
    assert extra.loss - plain.loss == pytest.approx(expected, rel=1e-4)


def test_moves_the_calibration_where_the_paper_loss_alone_does_not() -> None:
    x, y = _batch()
    grads = []
    for weight in (0.0, 1.0):
        model = _model()
        train_step(model, torch.optim.SGD(model.parameters(), lr=0.0), x, y, output_weight=weight)
        cal = model.pairwise
        assert cal is not None and cal.out.weight.grad is not None
        grads.append(cal.out.weight.grad.clone())
    assert not torch.allclose(grads[0], grads[1])


@pytest.mark.parametrize("value", [-1.0, float("nan"), float("inf")])
def test_train_motion_refuses_a_bad_output_weight(value: float) -> None:
    cfg = dataclasses.replace(MotionTrainConfig(), output_weight=value)
    with pytest.raises(ValueError, match=r"output_weight must be a finite float >= 0"):
        check_motion(cfg)
