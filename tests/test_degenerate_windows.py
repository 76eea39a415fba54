"""Windows without pair evidence keep every statistic and the model finite.

Seed 1 of `swarmgraph train-motion` died at update 2439 on such a window: a noise-free formation
transient (n = 5, 75 frames) in which every robot decays onto its slot in one common mode, so
each acceleration is exactly its own velocity's multiple. The reciprocal regression's variance
floor was taken from the targets after the own velocity was partialled out (0 there), its
t-statistics reached 4e146 and turned into inf when cast to float32.
"""

from __future__ import annotations

import math

import pytest
import torch

from identifier import GraphIdentifier, IdentifierConfig
from identifier import motion_encoder as encoder_module
from identifier.motion import Regression, finite_differences, standardize_positions
from identifier.motion_attractive import attractive_regression
from identifier.motion_local import MessageBasis, local_regression, nearest
from identifier.motion_reciprocal import _systems, reciprocal_regression


def one_mode_window(n: int = 5, frames: int = 75, seed: int = 0) -> torch.Tensor:
    """(1, n, frames, 2) float64: x_i(t) = c_i + a_i r^t, every robot in one decaying mode
    (displacements halve every 8 frames), so acceleration = const × own velocity exactly."""
    g = torch.Generator().manual_seed(seed)
    slots = torch.randn(n, 1, 2, generator=g, dtype=torch.float64) * 2.0
    offsets = torch.randn(n, 1, 2, generator=g, dtype=torch.float64)
    decay = 0.5 ** (torch.arange(frames, dtype=torch.float64) / 8.0)
    return (slots + offsets * decay.view(1, -1, 1)).unsqueeze(0)


@pytest.mark.parametrize("fit", [reciprocal_regression, attractive_regression])
def test_a_one_mode_window_carries_no_pair_evidence(fit) -> None:  # type: ignore[no-untyped-def]
    """No pair term explains anything the own velocity did not: finite, small t-statistics.
    40 seeded windows: in two of them (seeds 10 and 33) the partialled targets round below 0,
    which gave 4e146 before the floor was taken from the raw targets."""
    x = torch.cat([one_mode_window(seed=s) for s in range(40)])
    _, _, partialled, raw, _, _ = _systems(x, first_order=False)
    assert float((partialled.sum(-1) / raw.sum(-1)).max()) < 1e-12  # truly one mode each
    tstat = fit(x).tstat
    assert bool(torch.isfinite(tstat).all())
    assert float(tstat.abs().max()) < 5.0


def test_the_motion_model_stays_finite_on_a_one_mode_window() -> None:
    """Features, adjacency and logits of the preset are finite on the window, in float32 as
    in training (float64 positions given, the learned parts cast)."""
    torch.manual_seed(0)
    model = GraphIdentifier(IdentifierConfig.motion_aware()).eval()
    # seeds whose *standardised* windows round the partialled squares below 0 (the encoder
    # standardises first, so these differ from the raw windows' 10 and 33)
    x = torch.cat([one_mode_window(seed=s) for s in (8, 24, 35)])
    with torch.no_grad():
        feats = model.encoder.features(x.float(), exact=x)
        out = model.identify(x)
    assert bool(torch.isfinite(feats).all())
    assert bool(torch.isfinite(out.adj).all())
    assert out.logits is not None and bool(torch.isfinite(out.logits).all())


def test_a_tstat_beyond_float32_range_gives_finite_features(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Statistics are squashed in float64 and cast after, so a float64 t-statistic of 1e100
    (finite) is a feature of about log(1e100) = 230, not inf."""
    real = encoder_module.acceleration_regression

    def huge(x: torch.Tensor, *, ridge: float) -> Regression:
        fit = real(x, ridge=ridge)
        return Regression(fit.coef, fit.tstat * 1e100, fit.residual_rms, fit.r2)

    monkeypatch.setattr(encoder_module, "acceleration_regression", huge)
    torch.manual_seed(0)
    model = GraphIdentifier(IdentifierConfig.motion_aware()).eval()
    x = one_mode_window()
    with torch.no_grad():
        feats = model.encoder.features(x.float(), exact=x)
    assert bool(torch.isfinite(feats).all())
    assert float(feats.abs().max()) > math.log(1e90)  # the huge statistic did reach a feature


def test_a_robot_that_never_moves_leaves_the_local_regression_gradient_finite() -> None:
    """Seed 2 of train-motion died of this: in a noise-free transient two of five robots sat on
    their slots (acceleration exactly 0), the learned local regression's R² divided by a
    clamped 0, and its gradient (1/tiny, times the upstream one) overflowed float32 into
    inf × 0 = NaN, which Adam spread to every weight."""
    torch.manual_seed(0)
    basis = MessageBasis(1, 16)
    g = torch.Generator().manual_seed(3)
    x = torch.cumsum(torch.randn(1, 5, 60, 2, generator=g), dim=2)
    x[:, 1] = x[:, 1, :1]  # robot 1 never moves
    pos, vel, acc = finite_differences(standardize_positions(x))
    nbr = nearest((pos.unsqueeze(2) - pos.unsqueeze(1)).norm(dim=-1).mean(-1), 4)
    _, r2 = local_regression(pos, vel, acc, nbr, basis, torch.ones(1), 1e-3)
    assert float(r2[0, 1].detach()) == 1.0  # nothing to explain, as before
    # 10 × (1/tiny = 8.5e37) overflows float32, as the pair network's upstream gradient did
    (10.0 * r2.sum()).backward()
    grads = [p.grad for p in basis.parameters()]
    assert all(gr is not None and bool(torch.isfinite(gr).all()) for gr in grads)
