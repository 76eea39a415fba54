"""The fast parts of one update (clipping, parameter average, Adam) equal the plain ones bit
for bit, so a faster `swarmgraph train` is the same training."""

from __future__ import annotations

import pytest
import torch

from identifier import IdentifierConfig
from training.core.model import parameter_average, seeded_model, update_average
from training.core.step import clip_grad_norm


def _model_with_grads(seed: int, scale: float) -> torch.nn.Module:
    model = seeded_model(IdentifierConfig.flocking(), seed)
    gen = torch.Generator().manual_seed(seed + 1)
    for p in model.parameters():
        p.grad = scale * torch.randn(p.shape, generator=gen)
    return model


@pytest.mark.parametrize("scale", [1e-3, 1.0, 30.0])  # norms well below, near and above 10
def test_clip_grad_norm_equals_torch_bit_for_bit(scale: float) -> None:
    ours, theirs = _model_with_grads(0, scale), _model_with_grads(0, scale)
    theirs.pairwise.slope.grad = None  # a parameter without a gradient is skipped by both
    ours.pairwise.slope.grad = None
    norm = clip_grad_norm(list(ours.parameters()), 10.0)
    ref = torch.nn.utils.clip_grad_norm_(theirs.parameters(), 10.0)
    assert torch.equal(norm, ref)
    for a, b in zip(ours.parameters(), theirs.parameters(), strict=True):
        assert (a.grad is None) == (b.grad is None)
        if a.grad is not None:
            assert torch.equal(a.grad, b.grad)
    after = torch.linalg.vector_norm(
        torch.cat([p.grad.flatten() for p in ours.parameters() if p.grad is not None])
    )
    assert after <= 10.0 * (1 + 1e-5)
    if float(ref) < 10.0:  # below the limit nothing changes
        fresh = _model_with_grads(0, scale)
        fresh.pairwise.slope.grad = None
        for a, b in zip(ours.parameters(), fresh.parameters(), strict=True):
            if a.grad is not None:
                assert torch.equal(a.grad, b.grad)


def test_clip_grad_norm_without_gradients_is_zero_and_harmless() -> None:
    model = seeded_model(IdentifierConfig.flocking(), 0)
    assert float(clip_grad_norm(list(model.parameters()), 1.0)) == 0.0
    assert all(p.grad is None for p in model.parameters())


def test_update_average_equals_the_per_parameter_lerp() -> None:
    model = _model_with_grads(3, 1.0)
    average, ref = parameter_average(model), parameter_average(model)
    gen = torch.Generator().manual_seed(7)
    for _ in range(3):
        with torch.no_grad():
            for p in model.parameters():
                p.add_(torch.randn(p.shape, generator=gen))
        update_average(average, model, 0.99)
        with torch.no_grad():
            for pa, p in zip(ref.parameters(), model.parameters(), strict=True):
                pa.lerp_(p, 1.0 - 0.99)
    for a, b in zip(average.parameters(), ref.parameters(), strict=True):
        assert torch.equal(a, b)
        assert not a.requires_grad
    pairs = zip(average.parameters(), model.parameters(), strict=True)
    assert any(not torch.equal(a, p) for a, p in pairs)  # an average, not a copy


def test_update_average_refuses_another_architecture() -> None:
    model = seeded_model(IdentifierConfig.flocking(), 0)
    other = seeded_model(IdentifierConfig(), 0)  # the monotone calibration: other parameters
    with pytest.raises(ValueError, match="parameters"):
        update_average(parameter_average(other), model, 0.99)


def _adam_run(**options: bool) -> list[torch.Tensor]:
    model = seeded_model(IdentifierConfig.flocking(), 0)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3, **options)
    gen = torch.Generator().manual_seed(1)
    for step in range(50):
        for group in opt.param_groups:
            group["lr"] = 3e-3 * (1 - step / 100)
        for p in model.parameters():
            p.grad = torch.randn(p.shape, generator=gen)
        opt.step()
    return [p.detach().clone() for p in model.parameters()]


def test_fused_adam_is_the_single_tensor_loop_up_to_rounding() -> None:
    """`swarmgraph train` builds Adam with fused=True: after 50 steps of lr 3e-3 (each moving a
    parameter by about lr) its parameters sit within float32 rounding of the default loop's."""
    fused, single = _adam_run(fused=True), _adam_run(foreach=False)
    start = list(seeded_model(IdentifierConfig.flocking(), 0).parameters())
    for a, b, s in zip(fused, single, start, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=1e-5)
        assert (a - s).abs().max() > 1e-3  # each moved 100 times more than they differ


def test_train_step_puts_every_module_in_training_mode() -> None:
    """train_step skips nn.Module.train when every module already trains; a model with one
    submodule left in eval mode is still switched back as a whole."""
    from training.core.step import train_step

    model = seeded_model(IdentifierConfig.flocking(), 0)
    opt = torch.optim.SGD(model.parameters(), lr=0.0)
    gen = torch.Generator().manual_seed(0)
    states = torch.cumsum(0.05 * torch.randn(2, 6, 10, 2, generator=gen), dim=2)
    states = states + 2.0 * torch.rand(2, 6, 1, 2, generator=gen)
    target = torch.zeros(2, 6, 6)
    model.eval()
    model.encoder.train()  # mixed: the root and most modules in eval mode
    train_step(model, opt, states, target)
    assert all(m.training for m in model.modules())
    model.pairwise.eval()  # only a leaf in eval mode
    train_step(model, opt, states, target)
    assert all(m.training for m in model.modules())
