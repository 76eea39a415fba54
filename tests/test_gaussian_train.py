"""training.gaussian (the formation-sampler training) and train_step's item weights."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

import envs
from identifier import GraphIdentifier, IdentifierConfig, metrics
from training.core.step import train_step
from training.gaussian import GaussianTrainConfig, train_gaussian

SMALL = IdentifierConfig.formation().replace(
    encoder={"pre_layers": (2, 8, 4), "post_layers": None},
    solver={"iterations": 80, "grad_iterations": 10},
)


def _cfg(tmp_path: Path, **kw: object) -> GaussianTrainConfig:
    base = GaussianTrainConfig(
        steps=3, batch_size=2, n_range=(8, 12), samples=400, out=str(tmp_path / "f.pt"),
        identifier=SMALL,
    )  # fmt: skip
    return dataclasses.replace(base, **kw)  # type: ignore[arg-type]


def _relative_l1(model: GraphIdentifier, seed: int) -> float:
    rng = np.random.default_rng(seed)
    adjs = [envs.erdos_renyi(12, p, rng) for p in (0.15, 0.3, 0.45)]
    xs = [envs.sample_formation_signals(a, 2000, sigma=0.1, rng=rng) for a in adjs]
    states = torch.from_numpy(np.stack(xs)).float()
    target = torch.from_numpy(np.stack(adjs)).float()
    with torch.no_grad():
        pred = model.eval()(states)
    return float(metrics.l1_sum(pred, target).sum() / metrics.l1_sum(0 * target, target).sum())


def test_same_seed_same_checkpoint(tmp_path: Path) -> None:
    a = train_gaussian(_cfg(tmp_path / "a"))
    b = train_gaussian(_cfg(tmp_path / "b"))
    c = train_gaussian(_cfg(tmp_path / "c", seed=1))
    for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        torch.testing.assert_close(pa, pb, rtol=0, atol=0, msg=name)
    assert any(
        not torch.equal(pa, pc)
        for pa, pc in zip(a.state_dict().values(), c.state_dict().values(), strict=True)
    )
    loaded = GraphIdentifier.from_checkpoint(tmp_path / "a" / "f.pt")
    assert loaded.config == SMALL


def test_training_lowers_the_relative_l1_on_fresh_graphs(tmp_path: Path) -> None:
    torch.manual_seed(0)
    untrained = train_gaussian(_cfg(tmp_path / "u", steps=0))
    trained = train_gaussian(_cfg(tmp_path / "t", steps=40))
    before, after = _relative_l1(untrained, seed=9), _relative_l1(trained, seed=9)
    assert after < 0.6 * before
    assert after < 1.0  # better than the empty graph on graphs it never saw


def test_item_weights_scale_the_loss_and_are_checked() -> None:
    rng = np.random.default_rng(0)
    adjs = [envs.erdos_renyi(8, 0.3, rng) for _ in range(2)]
    xs = [envs.sample_formation_signals(a, 300, sigma=0.1, rng=rng) for a in adjs]
    states = torch.from_numpy(np.stack(xs)).float()
    target = torch.from_numpy(np.stack(adjs)).float()
    losses = []
    for weights in (None, torch.tensor([2.0, 2.0])):
        torch.manual_seed(0)
        model = GraphIdentifier(SMALL)
        opt = torch.optim.SGD(model.parameters(), lr=0.0)
        out = train_step(model, opt, states, target, item_weights=weights)
        losses.append(out.loss)
    assert losses[1] == pytest.approx(2 * losses[0], rel=1e-5)
    model = GraphIdentifier(SMALL)
    with pytest.raises(ValueError, match=r"item_weights must have shape \(2,\), got \(3,\)"):
        train_step(model, torch.optim.SGD(model.parameters(), lr=0.0), states, target,
                   item_weights=torch.ones(3))  # fmt: skip
