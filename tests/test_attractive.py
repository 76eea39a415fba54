"""Attractive reciprocal regressions: the constrained fit against a bounded least squares, and
what the sign constraint buys on short windows."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.optimize import lsq_linear

from identifier import metrics
from identifier.motion_attractive import attractive_regression
from identifier.motion_reciprocal import reciprocal_fit, reciprocal_regression
from tests.test_motion import consensus_trajectory
from tests.test_reciprocal import stacked_design


def _bounded_least_squares(x: torch.Tensor, first_order: bool) -> torch.Tensor:
    """The stacked joint design solved by scipy's bounded-variable least squares, with the
    off-diagonal pair coefficients >= 0 and every other column free. Returns coef (n, n)."""
    design, ys, pairs = stacked_design(x, first_order)
    lower = np.full(design.shape[1], -np.inf)
    for c, (a, b) in enumerate(pairs):
        if a != b:
            lower[c] = 0.0
    sol = lsq_linear(design.numpy(), ys.numpy(), bounds=(lower, np.inf), method="bvls",
                     tol=1e-14).x  # fmt: skip
    n = x.shape[1]
    coef = torch.zeros(n, n, dtype=x.dtype)
    for c, (a, b) in enumerate(pairs):
        coef[a, b] = coef[b, a] = float(sol[c])
    return coef


@pytest.mark.parametrize("first_order", [False, True])
def test_constrained_fit_equals_the_bounded_stacked_least_squares(first_order: bool) -> None:
    """ADMM on the joint normal equations reaches the bounded least squares of the
    written-out design; some constraints are active (else the test would not test them)."""
    gen = torch.Generator().manual_seed(4)
    x = torch.randn(1, 5, 16, 2, generator=gen, dtype=torch.float64).cumsum(2)
    fit = attractive_regression(x, ridge=1e-12, first_order=first_order, iterations=20000,
                                tol=1e-13)  # fmt: skip
    truth = _bounded_least_squares(x, first_order)
    off = ~torch.eye(5, dtype=torch.bool)
    assert int((truth[off] == 0).sum()) >= 2  # active constraints
    assert int((truth[off] > 0).sum()) >= 2  # and free pair coefficients
    assert torch.allclose(fit.coef[0], truth, rtol=1e-5, atol=1e-7)
    assert torch.equal(fit.coef, fit.coef.transpose(1, 2))
    assert bool((fit.coef[0][off] >= 0).all()) and bool((fit.tstat[0][off] >= 0).all())


def test_the_sign_constraint_helps_short_consensus_windows() -> None:
    """On an attractive law, short windows: the constrained fit ranks the graph clearly better
    than the unconstrained reciprocal regression it starts from (mean AUROC over 6 graphs)."""
    rng = np.random.default_rng(11)
    n, scores = 12, {"free": [], "attractive": []}
    for _ in range(6):
        adj = np.triu((rng.random((n, n)) < 0.3).astype(float), 1)
        adj = adj + adj.T
        x = torch.from_numpy(consensus_trajectory(adj, 200, rng))[None]
        truth = torch.from_numpy(adj)[None]
        scores["free"].append(float(metrics.auroc(reciprocal_regression(x).tstat, truth)))
        scores["attractive"].append(float(metrics.auroc(attractive_regression(x).coef, truth)))
    # measured: free 0.704, attractive 0.848 (200 steps, this seed)
    assert np.mean(scores["attractive"]) > np.mean(scores["free"]) + 0.08, scores


def test_attractive_regression_is_unit_free_and_permutation_equivariant() -> None:
    x = torch.randn(2, 7, 30, 2, dtype=torch.float64).cumsum(2)
    base = attractive_regression(x)
    scaled = attractive_regression(321.0 * x + 5.0)
    assert torch.allclose(scaled.tstat, base.tstat, rtol=1e-5, atol=1e-8)
    perm = torch.randperm(7, generator=torch.Generator().manual_seed(0))
    moved = attractive_regression(x[:, perm])
    assert torch.allclose(moved.coef, base.coef[:, perm][:, :, perm], rtol=1e-6, atol=1e-10)


def test_attractive_regression_refuses_bad_input() -> None:
    x = torch.randn(1, 3, 9, 2, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"iterations must be an int >= 1, got 0"):
        attractive_regression(x, iterations=0)
    with pytest.raises(ValueError, match=r"tol must be > 0, got 0.0"):
        attractive_regression(x, tol=0.0)
    with pytest.raises(ValueError, match=r"ridge must be >= 0, got -1"):
        attractive_regression(x, ridge=-1.0)
    with pytest.raises(ValueError, match=r"needs d >= 3 frames, got d = 2"):
        attractive_regression(torch.zeros(1, 3, 2, 2))


def _standard_errors(x: torch.Tensor, first_order: bool = False) -> torch.Tensor:
    """(B, n, n) standard errors of the unconstrained reciprocal coefficients of ``x``."""
    return reciprocal_fit(x, first_order=first_order)[1]


def _drifting_flock(rng: np.random.Generator, n: int = 12, frames: int = 60) -> torch.Tensor:
    """(1, n, frames, 2) a group moving together at 1 m/s with small consensus deviations:
    the positions' Gram matrix is nearly rank one (cond ≈ 6e10), the window
    projected gradient could not solve within any practical cap (5000 steps: 6 standard
    errors from the optimum)."""
    adj = np.triu((rng.random((n, n)) < 0.3).astype(float), 1)
    wiggle = 1e-3 * consensus_trajectory(adj + adj.T, frames, rng)
    drift = np.linspace(0.0, 1.0, frames)[None, :, None] * np.array([0.8, 0.6])
    return torch.from_numpy(drift + wiggle + rng.normal(size=(n, 1, 2)))[None]


@pytest.mark.parametrize("window", ["consensus", "drifting flock"])
@pytest.mark.parametrize("first_order", [False, True])
def test_default_settings_converge_on_their_own(window: str, first_order: bool) -> None:
    """At the default cap and tolerance the fit stops on its own (a 50x larger cap gives the
    same bits) and lies within 1e-2 standard errors of the fit converged to 1e-9 — on a short
    consensus window and on a drifting group, whose near-singular Gram matrix kept projected
    gradient at its 5000-step cap (Gram condition ≈ 1e10 on flocking windows). The bound is in
    standard errors, the unit of the t-statistics the encoder reads and of the solver's
    tolerance; the projected-gradient version of this test asked for 1e-5 of the largest
    coefficient, which the default tolerance does not give (measured on the consensus window:
    3.5e-6 against 1.5e-7) and which says nothing about the features."""
    rng = np.random.default_rng(3)
    if window == "consensus":
        n = 12
        adj = np.triu((rng.random((n, n)) < 0.3).astype(float), 1)
        x = torch.from_numpy(consensus_trajectory(adj + adj.T, 200, rng))[None]
    else:
        x = _drifting_flock(rng)
    default = attractive_regression(x, first_order=first_order).coef
    longer = attractive_regression(x, first_order=first_order, iterations=100_000).coef
    assert torch.equal(default, longer)
    converged = attractive_regression(x, first_order=first_order, iterations=100_000,
                                      tol=1e-9).coef  # fmt: skip
    se = _standard_errors(x, first_order)
    assert float(((default - converged) / se).abs().max()) <= 1e-2


def test_a_window_fit_does_not_depend_on_its_batch() -> None:
    """Each window stops on its own tolerance and balances its own penalty: fitted in a batch
    with a slow drifting group, a consensus window gets the fit it gets alone."""
    rng = np.random.default_rng(5)
    n = 12
    adj = np.triu((rng.random((n, n)) < 0.3).astype(float), 1)
    quick = torch.from_numpy(consensus_trajectory(adj + adj.T, 60, rng))[None]
    slow = _drifting_flock(rng, n=n, frames=60)
    both = attractive_regression(torch.cat([quick, slow])).coef
    alone = attractive_regression(quick).coef
    assert torch.allclose(both[:1], alone, rtol=1e-9, atol=1e-12 * float(alone.abs().max()))
