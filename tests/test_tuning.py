"""Baseline tuning on a validation split (training.tuning) and the tuned baselines' use."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from identifier import baselines
from training.evaluation.config import EvaluateConfig
from training.evaluation.methods import baseline_methods, feasible_degree
from training.evaluation.protocols import Cell
from training.evaluation.tuning import GRIDS, _combinations, _score, tune
from training.windows import gaussian_batch


def _cells(seed: int, n: int) -> list[Cell]:
    rng = np.random.default_rng(seed)
    x, adj = gaussian_batch(rng, n, (0.2, 0.3), samples=300, sigma=0.1)
    return [Cell({"n": n}, torch.from_numpy(x), torch.from_numpy(adj))]


def test_a_degree_tuned_on_large_teams_applies_to_small_ones() -> None:
    """The formation validation split has n >= 20; a degree of 10 chosen there must still run
    (capped at n - 2) on the n = 10 test cells, where it used to stop the whole evaluation."""
    (cell,) = _cells(0, 10)
    method = baseline_methods("formation", 200, {"kalofolias": {"avg_degree": 10.0}})
    got = method["kalofolias"](cell.states)
    want = baselines.kalofolias(cell.states, avg_degree=8.0, iterations=200)
    assert torch.equal(got, want)
    assert feasible_degree(5.0, 10) == 5.0
    with pytest.raises(ValueError, match="avg_degree"):
        baselines.kalofolias(cell.states, avg_degree=10.0, iterations=200)


def test_tune_picks_the_best_validation_setting_of_every_baseline() -> None:
    cells = _cells(1, 14)
    chosen, scores = tune("formation", EvaluateConfig(iterations=200), cells, threshold=0.1)
    assert set(chosen) == set(GRIDS)
    for name, grid in GRIDS.items():
        tried = []
        for combo in _combinations(grid):
            if name == "kalofolias" and combo["avg_degree"] > 14 - 2:
                continue
            method = baseline_methods("formation", 200, {name: combo})[name]
            tried.append(_score(method, cells, "auroc", 0.1))
        assert scores[name] == pytest.approx(max(tried), abs=1e-12), name
        assert chosen[name] in list(_combinations(grid)), name
