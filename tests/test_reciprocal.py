"""Reciprocal regressions: the fast joint solve against brute force, and what symmetry buys."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import torch

from identifier import baselines, metrics
from identifier.motion import acceleration_regression, finite_differences
from identifier.motion_reciprocal import reciprocal_regression
from tests.test_motion import consensus_trajectory


def stacked_design(
    x: torch.Tensor, first_order: bool
) -> tuple[torch.Tensor, torch.Tensor, list[tuple[int, int]]]:
    """The joint least squares written out for one window x (1, n, d, s): one stacked design
    over every robot's equation, columns = the n(n + 1)/2 unique coefficients (``pairs``, in
    this order), each robot's own velocity and its per-axis intercepts. Returns (design,
    targets, pairs)."""
    if first_order:
        pos, target, vel = x[0, :, :-1], x[0, :, 1:] - x[0, :, :-1], None
    else:
        pos, vel, target = (a[0] for a in finite_differences(x))
    n, t, s = pos.shape
    pairs = [(i, j) for i in range(n) for j in range(i, n)]
    own = 1 if vel is None else 2
    cols = len(pairs) + n * (own - 1) + n * s
    design = torch.zeros(n * t * s, cols, dtype=x.dtype)
    ys = torch.zeros(n * t * s, dtype=x.dtype)
    for i in range(n):
        rows = slice(i * t * s, (i + 1) * t * s)
        ys[rows] = target[i].T.reshape(-1)  # axis-major samples
        for c, (a, b) in enumerate(pairs):
            if i in (a, b):
                design[rows, c] = pos[b if a == i else a].T.reshape(-1)
        base = len(pairs)
        if vel is not None:
            design[rows, base + i] = vel[i].T.reshape(-1)
            base += n
        for axis in range(s):
            design[i * t * s + axis * t : i * t * s + (axis + 1) * t, base + i * s + axis] = 1.0
    return design, ys, pairs


def _brute_force(x: torch.Tensor, first_order: bool) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`stacked_design` solved by lstsq. Returns coef (n, n) and t-statistics (n, n)."""
    design, ys, pairs = stacked_design(x, first_order)
    n, cols = x.shape[1], design.shape[1]
    sol = torch.linalg.lstsq(design, ys.unsqueeze(-1)).solution.squeeze(-1)
    rss = (ys - design @ sol).pow(2).sum()
    cov = torch.linalg.inv(design.T @ design) * rss / (design.shape[0] - cols)
    se = torch.diagonal(cov).sqrt()
    coef, tstat = torch.zeros(n, n, dtype=x.dtype), torch.zeros(n, n, dtype=x.dtype)
    for c, (a, b) in enumerate(pairs):
        coef[a, b] = coef[b, a] = sol[c]
        tstat[a, b] = tstat[b, a] = sol[c] / se[c]
    return coef, tstat


@pytest.mark.parametrize("first_order", [False, True])
def test_fast_solve_equals_the_stacked_least_squares(first_order: bool) -> None:
    """Lyapunov + Woodbury give the stacked design's least squares and t-statistics."""
    gen = torch.Generator().manual_seed(3)
    x = torch.randn(1, 5, 14, 2, generator=gen, dtype=torch.float64).cumsum(2)
    fast = reciprocal_regression(x, ridge=0.0, first_order=first_order)
    coef, tstat = _brute_force(x, first_order)
    assert torch.allclose(fast.coef[0], coef, rtol=1e-7, atol=1e-9)
    assert torch.allclose(fast.tstat[0], tstat, rtol=1e-6, atol=1e-6)
    assert torch.equal(fast.coef, fast.coef.transpose(1, 2))
    assert bool(((fast.r2 >= 0) & (fast.r2 <= 1)).all())


def test_reciprocity_halves_the_error_of_short_windows() -> None:
    """On a symmetric consensus law, short windows: solving the equations jointly estimates
    the pair coefficients with a clearly smaller error than each robot's own equation."""
    rng = np.random.default_rng(5)
    n, errors = 10, {"rows": [], "joint": []}
    for _ in range(6):
        adj = np.triu((rng.random((n, n)) < 0.4).astype(float), 1)
        adj = adj + adj.T
        x = torch.from_numpy(consensus_trajectory(adj, 40, rng))[None]
        truth = 0.04**2 * torch.from_numpy(adj)
        off = ~torch.eye(n, dtype=torch.bool)
        for key, coef in (
            ("rows", acceleration_regression(x, ridge=1e-10).coef),
            ("joint", reciprocal_regression(x).coef),
        ):
            errors[key].append(float((coef[0] - truth)[off].pow(2).mean()))
    assert np.mean(errors["joint"]) < 0.7 * np.mean(errors["rows"]), errors


def test_reciprocal_regression_is_unit_free_and_permutation_equivariant() -> None:
    x = torch.randn(2, 7, 30, 2, dtype=torch.float64).cumsum(2)
    base = reciprocal_regression(x)
    assert torch.allclose(reciprocal_regression(321.0 * x + 5.0).tstat, base.tstat, rtol=1e-6)
    perm = torch.randperm(7, generator=torch.Generator().manual_seed(0))
    moved = reciprocal_regression(x[:, perm])
    assert torch.allclose(moved.coef, base.coef[:, perm][:, :, perm], rtol=1e-8, atol=1e-12)


def test_noise_free_windows_keep_finite_ordered_tstats() -> None:
    """An exactly linear, noise-free law: the residual variance is floored, not 0."""
    n = 4
    adj = torch.tensor(
        [[0, 1, 0, 1], [1, 0, 1, 0], [0, 1, 0, 0], [1, 0, 0, 0]], dtype=torch.float64
    )
    lap = torch.diag(adj.sum(1)) - adj
    x = torch.zeros(n, 30, 2, dtype=torch.float64)
    x[:, 0] = torch.randn(n, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    x[:, 1] = x[:, 0]
    for t in range(1, 29):
        x[:, t + 1] = 2 * x[:, t] - x[:, t - 1] - 0.01 * lap @ x[:, t]
    reg = reciprocal_regression(x[None])
    assert bool(torch.isfinite(reg.tstat).all())
    assert float(metrics.auroc(reg.coef * (1 - torch.eye(n)), adj[None])) == 1.0


def test_reciprocal_regression_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match=r"needs d >= 3 frames, got d = 2"):
        reciprocal_regression(torch.zeros(1, 3, 2, 2))
    with pytest.raises(ValueError, match=r"ridge must be >= 0, got -1"):
        reciprocal_regression(torch.randn(1, 3, 9, 2), ridge=-1.0)
    with pytest.raises(ValueError, match=r"n >= 2, got \(3, 9, 2\)"):
        reciprocal_regression(torch.randn(3, 9, 2))


@pytest.mark.parametrize(
    "baseline",
    [
        baselines.reciprocal_regression,
        baselines.attractive_regression,
        baselines.equal_gain_posterior,
    ],
)
def test_joint_baselines_rank_the_consensus_graph(baseline: Callable[..., torch.Tensor]) -> None:
    """The joint regressions (unconstrained, attractive, equal-gain) as baselines: symmetric,
    non-negative, zero-diagonal scores that rank a consensus graph perfectly."""
    rng = np.random.default_rng(2)
    n = 8
    adj = np.triu((rng.random((n, n)) < 0.4).astype(float), 1)
    adj = adj + adj.T
    x = torch.from_numpy(consensus_trajectory(adj, 4000, rng))
    scores = baseline(x)
    assert scores.shape == (n, n) and torch.equal(scores, scores.T)
    assert bool((scores >= 0).all()) and float(scores.diagonal().abs().max()) == 0.0
    assert float(metrics.auroc(scores, torch.from_numpy(adj))) == 1.0
