"""Motion statistics: finite differences, the acceleration regressions, the local regression."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from identifier import metrics
from identifier.motion import (
    acceleration_regression,
    finite_differences,
    standardize_positions,
    velocity_regression,
)
from identifier.motion_local import local_regression


def consensus_trajectory(
    adj: np.ndarray, steps: int, rng: np.random.Generator, *, kp: float = 1.0, noise: float = 1.0
) -> np.ndarray:
    """Second-order consensus ``a = −k_p (L + 0.5 I) e − 2 v + noise`` (Euler, Δ = 0.04 s).

    Returns (n, steps, 2) positions.
    """
    n, dt = adj.shape[0], 0.04
    lap = np.diag(adj.sum(1)) - adj + 0.5 * np.eye(n)
    x = rng.normal(size=(n, 2))
    v = np.zeros((n, 2))
    out = []
    for _ in range(steps):
        out.append(x.copy())
        a = -kp * lap @ x - 2.0 * v + noise * rng.normal(size=(n, 2))
        v = v + dt * a
        x = x + dt * v
    return np.stack(out, axis=1)


def test_finite_differences_are_exact_on_a_parabola() -> None:
    t = torch.arange(7, dtype=torch.float64)
    x = torch.stack((3.0 * t * t, -t), dim=-1).expand(1, 2, 7, 2)  # acc (6, 0), vel (6t−3, −1)
    pos, vel, acc = finite_differences(x)
    assert pos.shape == vel.shape == acc.shape == (1, 2, 5, 2)
    assert torch.equal(acc[..., 0], torch.full_like(acc[..., 0], 6.0))
    assert torch.equal(acc[..., 1], torch.zeros_like(acc[..., 1]))
    assert torch.equal(vel[0, 0, :, 0], 6.0 * t[1:-1] - 3.0)


def test_finite_differences_need_three_frames() -> None:
    with pytest.raises(ValueError, match=r"needs d >= 3 frames, got d = 2"):
        finite_differences(torch.zeros(1, 3, 2, 2))


def test_acceleration_regression_recovers_the_consensus_law() -> None:
    """Coefficient of j in i's acceleration is k_p Δ² w_ij (Δ = 0.04 s); its t-statistic ranks
    the true edges first."""
    rng = np.random.default_rng(0)
    n = 8
    adj = np.triu((rng.random((n, n)) < 0.4).astype(float), 1)
    adj = adj + adj.T
    x = torch.from_numpy(consensus_trajectory(adj, 40000, rng))[None]
    reg = acceleration_regression(x)
    off = ~torch.eye(n, dtype=torch.bool)
    expected = 1.0 * 0.04**2 * torch.from_numpy(adj)
    assert torch.allclose(reg.coef[0][off], expected[off], atol=0.25 * 0.04**2)
    scores = (reg.tstat + reg.tstat.transpose(1, 2)) * off
    assert float(metrics.auroc(scores, torch.from_numpy(adj)[None])) == 1.0


@pytest.mark.parametrize("fit", [acceleration_regression, velocity_regression])
def test_regression_tstats_are_unit_free(fit) -> None:
    """Scaling the positions scales every coefficient alike: the t-statistics do not change."""
    x = torch.randn(2, 6, 40, 2, dtype=torch.float64).cumsum(2)
    a, b = fit(x), fit(1234.5 * x)
    assert torch.allclose(a.tstat, b.tstat, rtol=1e-8, atol=1e-8)
    assert torch.allclose(a.coef, b.coef, rtol=1e-8, atol=1e-12)


def test_standardize_positions_is_scale_and_translation_free() -> None:
    x = torch.randn(3, 5, 9, 2, dtype=torch.float64)
    z = standardize_positions(x)
    assert torch.allclose(standardize_positions(0.01 * x + 7.0), z, atol=1e-12)
    assert torch.allclose(z.pow(2).mean(dim=(1, 2, 3)), torch.ones(3, dtype=torch.float64))
    assert torch.equal(standardize_positions(torch.ones(1, 3, 4, 2)), torch.zeros(1, 3, 4, 2))


def test_local_regression_singles_out_the_interacting_neighbour() -> None:
    """Robot 0 is pulled by robot 1 only (a spring), robots 2 and 3 move freely nearby: with
    the linear messages alone, the t-statistic of Δx_01 dwarfs those of Δx_02 and Δx_03."""
    rng = np.random.default_rng(1)
    steps = 400
    x = np.zeros((4, steps, 2))
    v = np.zeros((4, 2))
    x[:, 0] = rng.normal(size=(4, 2))
    for t in range(1, steps):
        a = 0.3 * rng.normal(size=(4, 2))
        a[0] += 2.0 * (x[1, t - 1] - x[0, t - 1])
        v = v + 0.05 * a
        x[:, t] = x[:, t - 1] + 0.05 * v
    pos, vel, acc = finite_differences(torch.from_numpy(x)[None])
    nbr = torch.tensor([[[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]])
    tstat, r2 = local_regression(pos, vel, acc, nbr, None, torch.ones(1), 1e-6)
    assert bool(((r2 > 0) & (r2 <= 1)).all())
    assert tstat.shape == (1, 4, 3, 2)  # the linear messages Δx, Δv
    dx_t = tstat[0, 0, :, 0].abs()
    assert dx_t[0] > 10.0 * dx_t[1:].max()
