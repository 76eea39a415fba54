"""The motion-aware identifier: graph properties, equivariance, unit-free ranking, gradients."""

from __future__ import annotations

import dataclasses
import re

import pytest
import torch

from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import save_checkpoint
from identifier.motion import standardize_positions
from identifier.motion_attractive import attractive_regression
from identifier.motion_config import MotionConfig
from identifier.motion_encoder import pair_feature_count
from identifier.motion_equal_gain import equal_gain_posterior


def _model(**motion: object) -> GraphIdentifier:
    torch.manual_seed(0)
    cfg = IdentifierConfig.motion_aware()
    if motion:
        cfg = cfg.replace(encoder={"motion": MotionConfig(**motion)})  # type: ignore[arg-type]
    model = GraphIdentifier(cfg).double().eval()
    with torch.no_grad():  # leave the zero-initialised start: every block then matters
        for p in model.parameters():
            p.add_(0.05 * torch.randn_like(p))
    return model


def _windows(bsz: int, n: int, d: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(bsz, n, d, 2, generator=g, dtype=torch.float64).cumsum(2)


def test_output_is_a_graph() -> None:
    adj = _model()(_windows(2, 9, 30))
    assert adj.shape == (2, 9, 9)
    assert torch.isfinite(adj).all() and (adj >= 0).all()
    assert torch.allclose(adj, adj.transpose(1, 2))
    assert (torch.diagonal(adj, dim1=1, dim2=2) == 0).all()


@pytest.mark.parametrize(("n", "d"), [(2, 12), (3, 3), (70, 8)])
def test_any_team_size_and_short_windows(n: int, d: int) -> None:
    """Two robots, three frames, or more robots than local candidates: still a graph."""
    adj = _model()(_windows(1, n, d))
    assert adj.shape == (1, n, n) and torch.isfinite(adj).all()
    assert torch.allclose(adj, adj.transpose(1, 2))


def test_permutation_equivariant() -> None:
    model, x = _model(), _windows(2, 10, 25)
    perm = torch.randperm(10, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        a, b = model(x), model(x[:, perm])
    assert torch.allclose(b, a[:, perm][:, :, perm], atol=1e-9)


@pytest.mark.parametrize("scale", [1e-3, 1e3])
def test_ranking_does_not_depend_on_units(scale: float) -> None:
    """Positions in mm or km give the same identified graph (so the same ranking)."""
    model, x = _model(), _windows(2, 12, 40)
    with torch.no_grad():
        a, b = model(x), model(scale * x + 5.0)
    assert torch.allclose(a, b, rtol=1e-6, atol=1e-9)
    i, j = torch.triu_indices(12, 12, 1)
    assert torch.equal(torch.argsort(a[:, i, j]), torch.argsort(b[:, i, j]))


def test_batch_of_one_matches_the_batch() -> None:
    model, x = _model(), _windows(3, 7, 20)
    with torch.no_grad():
        full = model(x)
        single = model(x[1:2])
    assert torch.allclose(full[1:2], single, atol=1e-10)


def test_gradients_reach_every_learned_part() -> None:
    model = _model().train()
    out = model.identify(_windows(2, 8, 30))
    (out.adj.sum() + out.logits.sum()).backward()
    enc = model.encoder
    parts = {
        "message basis": enc.basis.net[0].weight,
        "pair network": enc.pairs.embed[0].weight,
        "pair rounds": enc.pairs.rounds[0][0].weight,
        "alpha head": enc.head_alpha[0].weight,
        "calibration": model.pairwise.slope,
    }
    for name, p in parts.items():
        assert p.grad is not None and float(p.grad.abs().sum()) > 0, name


@pytest.mark.parametrize(
    ("states", "message"),
    [
        (torch.zeros(1, 4, 2, 2), "at least 3 frames for the motion encoder, got d = 2"),
        (
            torch.full((1, 4, 5, 2), float("nan")),
            "states must be finite, got a tensor containing nan",
        ),
    ],
)
def test_rejects_bad_windows(states: torch.Tensor, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        _model()(states.double())


def test_checkpoint_round_trip(tmp_path) -> None:
    model = _model(neighbours=5, basis=1)
    path = save_checkpoint(tmp_path / "m.pt", model)
    back = GraphIdentifier.from_checkpoint(path).double().eval()
    assert back.config == model.config
    x = _windows(1, 8, 20)
    with torch.no_grad():
        assert torch.allclose(back(x), model(x))


def test_with_solver_is_a_view_that_leaves_the_model_alone() -> None:
    model = _model()
    view = model.with_solver(iterations=7)
    assert view.config.solver.iterations == 7
    assert model.config.solver.iterations == IdentifierConfig.motion_aware().solver.iterations
    assert view.encoder is model.encoder


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"neighbours": 0}, "motion.neighbours must be an int >= 1, got 0"),
        ({"basis": -1}, "motion.basis must be an int >= 0, got -1"),
        ({"local_ridge": 0.0}, "motion.local_ridge must be a finite float > 0, got 0.0"),
        ({"use_global": 1}, "motion.use_global must be a bool, got 1"),
        ({"global_ridge": 0.0}, "motion.global_ridge must be a finite float > 0, got 0.0"),
        ({"reciprocal": "yes"}, "motion.reciprocal must be a bool, got 'yes'"),
        (
            {"use_global": False, "prior_weight": 0.0, "reciprocal": True},
            "motion.reciprocal = True needs use_global = True",
        ),
        ({"attractive": 1}, "motion.attractive must be a bool, got 1"),
        ({"equal_gain": 1}, "motion.equal_gain must be a bool, got 1"),
        ({"equal_gain": True}, "motion.equal_gain = True needs attractive = True"),
        (
            {"attractive": True, "equal_gain_prior": True},
            "motion.equal_gain_prior = True does nothing with equal_gain = False",
        ),
        (
            {"precision_min_ratio": -1.0},
            "motion.precision_min_ratio must be a finite float >= 0, got -1.0",
        ),
        (
            {"use_global": False, "prior_weight": 0.0, "attractive": True},
            "motion.attractive = True needs use_global = True",
        ),
        ({"use_local": False}, "motion.basis = 1 does nothing with use_local = False"),
        ({"use_global": False}, "motion.prior_weight = 1.0 does nothing with use_global = False"),
        (
            {"use_global": False, "use_local": False, "use_precision": False,
             "use_distance": False, "basis": 0, "prior_weight": 0.0},
            "at least one of use_global, use_local, use_precision, use_distance",
        ),
    ],
)  # fmt: skip
def test_motion_config_validates(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        MotionConfig(**kwargs)


def test_the_precision_gate_zeroes_only_the_precision_channel_of_short_windows() -> None:
    """``precision_min_ratio``: on a window with fewer than ratio × n frames the spectral
    precision channel is zero and every other channel is unchanged; on a long enough window
    the features are those of the ungated model, bit for bit."""
    preset = IdentifierConfig.motion_aware()
    gated_cfg = dataclasses.replace(preset.encoder.motion, precision_min_ratio=10.0)
    plain_cfg = dataclasses.replace(preset.encoder.motion, precision_min_ratio=0.0)
    torch.manual_seed(0)
    plain = GraphIdentifier(preset.replace(encoder={"motion": plain_cfg})).eval()
    gated = GraphIdentifier(preset.replace(encoder={"motion": gated_cfg})).eval()
    gated.load_state_dict(plain.state_dict())
    n = 10  # (6 robots' random walks have an all-zero precision score: nothing to gate)
    long = _windows(1, n, 10 * n)
    assert torch.equal(gated.encoder.features(long.float(), exact=long),
                       plain.encoder.features(long.float(), exact=long))  # fmt: skip
    short = _windows(1, n, 10 * n - 1)
    a = plain.encoder.features(short.float(), exact=short)
    b = gated.encoder.features(short.float(), exact=short)
    changed = [c for c in range(a.shape[-1]) if not torch.equal(a[..., c], b[..., c])]
    assert len(changed) == 1, changed
    assert bool((b[..., changed[0]] == 0).all()) and bool((a[..., changed[0]] != 0).any())


@pytest.mark.parametrize("reciprocal", [True, False])
@pytest.mark.parametrize("equal_gain_prior", [True, False])
def test_prior_is_the_chosen_fixed_statistic(reciprocal: bool, equal_gain_prior: bool) -> None:
    """The motion preset's fixed prior is slog of the attractive regression's t (or, with
    ``equal_gain_prior``, of the equal-gain acceleration log-odds), computed in float64 from
    the caller's positions even when the model runs in float32, and found in its channel with
    or without the reciprocal block before it."""
    preset = IdentifierConfig.motion_aware()
    motion = preset.encoder.motion
    assert motion.reciprocal and motion.attractive and not motion.equal_gain
    motion = dataclasses.replace(
        motion,
        reciprocal=reciprocal,
        equal_gain=equal_gain_prior,
        equal_gain_prior=equal_gain_prior,
    )
    model = GraphIdentifier(preset.replace(encoder={"motion": motion})).eval()
    x = _windows(2, 7, 60)
    enc = model.encoder
    feats = enc.features(x.float(), exact=x)
    z = standardize_positions(x)
    if equal_gain_prior:
        stat = equal_gain_posterior(z, ridge=1e-10).logit
    else:
        stat = attractive_regression(z, ridge=1e-10).tstat
    want = (torch.sign(stat) * torch.log1p(stat.abs())).float() * (1 - torch.eye(7))
    assert torch.allclose(enc.prior(feats), want, rtol=1e-5, atol=1e-5)
    assert feats.shape[-1] == pair_feature_count(model.config.encoder.motion)
