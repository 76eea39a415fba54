"""The equal-gain posterior: its log-odds against the written-out likelihood, what the shared
gain buys on short windows, invariances and degenerate windows."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from identifier import metrics
from identifier.motion_attractive import attractive_regression
from identifier.motion_equal_gain import equal_gain_fit, equal_gain_posterior
from identifier.motion_reciprocal import reciprocal_fit
from tests.test_motion import consensus_trajectory
from tests.test_reciprocal import stacked_design


def _graph(n: int, p: float, rng: np.random.Generator) -> np.ndarray:
    adj = np.triu((rng.random((n, n)) < p).astype(float), 1)
    return adj + adj.T


def _profiled_rss(x: torch.Tensor, coef: torch.Tensor) -> float:
    """Residual sum of squares of the written-out joint design (:func:`stacked_design`) at the
    pair and own coefficients ``coef`` (n, n), the own velocities and intercepts refitted."""
    design, ys, pairs = stacked_design(x, first_order=False)
    theta = torch.stack([coef[a, b] for a, b in pairs])
    rest = design[:, len(pairs) :]
    resid = ys - design[:, : len(pairs)] @ theta
    nuisance = torch.linalg.lstsq(rest, resid.unsqueeze(-1)).solution.squeeze(-1)
    return float((resid - rest @ nuisance).pow(2).sum())


def test_log_odds_are_the_likelihood_ratio_of_the_written_out_design() -> None:
    """At the mean-field fixed point, each pair's log-odds is the prior odds plus the change of
    the written-out Gaussian log-likelihood (over the pooled variance) when that pair alone
    goes from 0 to the window's gain, every other pair at gain × its probability and the own
    coefficients fixed. Checks the matrix-free quadratic form and the pair curvatures."""
    rng = np.random.default_rng(3)
    adj = _graph(6, 0.5, rng)
    x = torch.from_numpy(consensus_trajectory(adj, 150, rng))[None]
    fit, _, sys = reciprocal_fit(x, ridge=0.0)
    start = attractive_regression(x)
    out = equal_gain_fit(fit.coef, sys, start.coef, start.tstat, sweeps=3000)
    again = equal_gain_fit(fit.coef, sys, start.coef, start.tstat, sweeps=3001)
    assert torch.allclose(out.logit, again.logit, rtol=1e-9, atol=1e-9)  # a fixed point
    gain, q = float(out.gain[0]), out.prob[0]
    top = float(fit.coef[0][~torch.eye(6, dtype=torch.bool)].abs().max())
    assert 1e-3 * top < gain < 2 * top and 1 / 30 < float(out.rate[0]) < 29 / 30  # not clamped
    # the own coefficients the fixed point holds: optimal given the pairs at gain x q
    design, ys, pairs = stacked_design(x, first_order=False)
    own_cols = [c for c, (a, b) in enumerate(pairs) if a == b]
    pair_part = sum(design[:, c] * gain * float(q[a, b]) for c, (a, b) in enumerate(pairs)
                    if a != b)  # fmt: skip
    keep = own_cols + list(range(len(pairs), design.shape[1]))
    sol = torch.linalg.lstsq(design[:, keep], (ys - pair_part).unsqueeze(-1)).solution
    coef = gain * q.clone()
    for k, c in enumerate(own_cols):
        a = pairs[c][0]
        coef[a, a] = sol[k, 0]
    sigma2 = float(sys.sigma2[0])
    rate = float(out.rate[0])
    for i, j in [(0, 1), (1, 3), (2, 4), (0, 4)]:
        on, off = coef.clone(), coef.clone()
        on[i, j] = on[j, i] = gain
        off[i, j] = off[j, i] = 0.0
        want = np.log(rate / (1 - rate)) - (_profiled_rss(x, on) - _profiled_rss(x, off)) / (
            2 * sigma2
        )
        assert float(out.logit[0, i, j]) == pytest.approx(want, rel=1e-6, abs=1e-6)
    assert torch.equal(out.logit, out.logit.transpose(1, 2))
    assert float(out.logit.diagonal(dim1=1, dim2=2).abs().max()) == 0.0


def test_the_shared_gain_helps_short_windows() -> None:
    """On a law with one gain on every edge, short windows: the posterior ranks the graph
    better than the attractive fit it starts from (mean AUROC over 6 graphs)."""
    rng = np.random.default_rng(11)
    n, scores = 12, {"attractive": [], "equal gain": []}
    for _ in range(6):
        adj = _graph(n, 0.3, rng)
        x = torch.from_numpy(consensus_trajectory(adj, 120, rng))[None]
        truth = torch.from_numpy(adj)[None]
        scores["attractive"].append(float(metrics.auroc(attractive_regression(x).coef, truth)))
        scores["equal gain"].append(float(metrics.auroc(equal_gain_posterior(x).logit, truth)))
    # measured: attractive 0.775, equal gain 0.833 (120 steps, this seed)
    assert np.mean(scores["equal gain"]) > np.mean(scores["attractive"]) + 0.05, scores


def _spring_network(adj: np.ndarray, frames: int, rng: np.random.Generator) -> np.ndarray:
    """(n, frames, 2) noise-free positions of ``ẍ = −L x`` (leapfrog, every 10th of 0.01 s)."""
    lap = np.diag(adj.sum(1)) - adj
    x, v = rng.normal(0, 0.5, (len(adj), 2)), rng.normal(0, 0.5, (len(adj), 2))
    out = []
    for step in range(frames * 10):
        if step % 10 == 0:
            out.append(x.copy())
        v = v - 0.005 * lap @ x
        x = x + 0.01 * v
        v = v - 0.005 * lap @ x
    return np.stack(out, axis=1)


def test_noise_free_spring_networks_rank_perfectly() -> None:
    """Noise-free windows make every positive coefficient's t-statistic huge: started from
    σ(t − 2) alone the fit began (and stayed) near the full graph, AUROC 0.89-0.99 on these
    four networks; the start scaled by the coefficient over the gain ranks them perfectly."""
    rng = np.random.default_rng(7)
    for _ in range(4):
        adj = _graph(16, 0.5, rng)
        x = torch.from_numpy(_spring_network(adj, 49, rng))[None]
        auc = float(metrics.auroc(equal_gain_posterior(x).logit, torch.from_numpy(adj)[None]))
        assert auc == 1.0


@pytest.mark.parametrize("first_order", [False, True])
def test_posterior_is_unit_free_and_permutation_equivariant(first_order: bool) -> None:
    gen = torch.Generator().manual_seed(5)
    x = torch.randn(2, 7, 30, 2, generator=gen, dtype=torch.float64).cumsum(2)
    base = equal_gain_posterior(x, first_order=first_order)
    scaled = equal_gain_posterior(250.0 * x - 3.0, first_order=first_order)
    assert torch.allclose(scaled.logit, base.logit, rtol=1e-6, atol=1e-6)
    assert torch.allclose(scaled.rate, base.rate, rtol=1e-6)
    perm = torch.randperm(7, generator=gen)
    permuted = equal_gain_posterior(x[:, perm], first_order=first_order)
    assert torch.allclose(permuted.logit, base.logit[:, perm][:, :, perm], rtol=1e-6, atol=1e-6)
    assert bool(((base.prob >= 0) & (base.prob <= 1)).all())


def test_degenerate_windows_give_finite_log_odds() -> None:
    """Noise-free straight runs (no acceleration at all: the likelihood is flat along the
    edges) and a window where nothing moves give finite log-odds, not an error or inf."""
    t = torch.arange(20, dtype=torch.float64).view(1, 1, 20, 1)
    gen = torch.Generator().manual_seed(0)
    start = torch.randn(1, 6, 1, 2, generator=gen, dtype=torch.float64)
    vel = torch.randn(1, 6, 1, 2, generator=gen, dtype=torch.float64)
    straight = start + vel * t
    still = start.expand(1, 6, 20, 2).clone()
    for x in (straight, still):
        for first_order in (False, True):
            out = equal_gain_posterior(x, first_order=first_order)
            assert bool(torch.isfinite(out.logit).all()) and bool(torch.isfinite(out.gain).all())


def test_equal_gain_fit_refuses_bad_settings() -> None:
    x = torch.randn(1, 4, 12, 2, dtype=torch.float64).cumsum(2)
    fit, _, sys = reciprocal_fit(x)
    with pytest.raises(ValueError, match=r"sweeps must be an int >= 1, got 0"):
        equal_gain_fit(fit.coef, sys, fit.coef, fit.tstat, sweeps=0)
    with pytest.raises(ValueError, match=r"damping must be in \(0, 1\], got 1.5"):
        equal_gain_fit(fit.coef, sys, fit.coef, fit.tstat, damping=1.5)
