"""The motion encoder's weight head: a learned per-pair term inside the pairwise calibration."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from identifier import GraphIdentifier, IdentifierConfig
from identifier.config_parts import CalibrationConfig


def _config(weight_head: bool) -> IdentifierConfig:
    base = IdentifierConfig.motion_aware()
    motion = dataclasses.replace(base.encoder.motion, weight_head=weight_head)
    return dataclasses.replace(base, encoder=dataclasses.replace(base.encoder, motion=motion))


def _pair(seed: int = 0) -> tuple[GraphIdentifier, GraphIdentifier]:
    """A model without the head and one with it, sharing every other (perturbed) weight."""
    torch.manual_seed(seed)
    plain = GraphIdentifier(_config(False)).double().eval()
    with torch.no_grad():  # off the zero-initialised start, so every block matters
        for p in plain.parameters():
            p.add_(0.05 * torch.randn_like(p))
    headed = GraphIdentifier(_config(True)).double().eval()
    missing = headed.load_state_dict(plain.state_dict(), strict=False).missing_keys
    assert sorted(missing) == ["encoder.weight_head.bias", "encoder.weight_head.weight"]
    return plain, headed


def _windows(bsz: int, n: int, d: int, seed: int = 1) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(bsz, n, d, 2, generator=g, dtype=torch.float64).cumsum(2)


def test_starts_as_the_model_without_it() -> None:
    plain, headed = _pair()
    x = _windows(2, 9, 40)
    with torch.no_grad():
        a, b = plain(x), headed(x)
    # the native pair calibration and the module form differ only in tanh's last ulps
    assert torch.allclose(a, b, atol=1e-10)


def test_the_term_moves_weights_up_or_down_by_pair() -> None:
    plain, headed = _pair()
    x = _windows(2, 9, 40)
    head = headed.encoder.weight_head
    assert head is not None
    with torch.no_grad():
        head.weight.normal_(0.0, 1.0, generator=torch.Generator().manual_seed(5))
        a, b = plain(x), headed(x)
    off = ~torch.eye(9, dtype=torch.bool).expand(2, 9, 9)
    ratio = (b / a)[off]
    assert (ratio > 1.01).any() and (ratio < 0.99).any()  # a per-pair term, either sign
    assert torch.allclose(b, b.transpose(1, 2))
    assert (b[off] > 0).all() and (b[off] < 1).all() and (b.diagonal(dim1=1, dim2=2) == 0).all()


def test_permutation_equivariant_and_unit_free() -> None:
    _, headed = _pair()
    head = headed.encoder.weight_head
    assert head is not None
    with torch.no_grad():
        head.weight.normal_(0.0, 1.0, generator=torch.Generator().manual_seed(6))
    x = _windows(2, 10, 30)
    perm = torch.randperm(10, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        a, b, c = headed(x), headed(x[:, perm]), headed(7.5 * x)
    assert torch.allclose(b, a[:, perm][:, :, perm], atol=1e-9)
    assert torch.allclose(c, a, atol=1e-6)  # every input of r_ij is unit-free


def test_the_l1_loss_trains_it() -> None:
    _, headed = _pair()
    head = headed.encoder.weight_head
    assert head is not None
    x = _windows(2, 8, 30)
    target = (torch.rand(2, 8, 8, generator=torch.Generator().manual_seed(2)) > 0.5).double()
    target = torch.triu(target, 1) + torch.triu(target, 1).transpose(1, 2)
    headed.train()
    (headed(x) - target).abs().sum().backward()
    assert head.weight.grad is not None and head.weight.grad.abs().sum() > 0
    assert head.bias.grad is not None and head.bias.grad.abs() > 0


def test_needs_the_pairwise_calibration() -> None:
    rule = r"encoder\.motion\.weight_head must be False unless calibration\.kind='pairwise'"
    with pytest.raises(ValueError, match=rule):
        dataclasses.replace(_config(True), calibration=CalibrationConfig(kind="monotone"))
