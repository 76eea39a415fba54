"""The native pairwise calibration (pairs i < j, identifier/pair_calibration.py) is the module
form φ(w, y) of PairwiseCalibration: same values, same gradients, same fall-backs."""

from __future__ import annotations

import pytest
import torch

from identifier import native
from identifier.model import PairwiseCalibration
from identifier.pair_calibration import calibrate_upper, native_ready

pytestmark = pytest.mark.skipif(not native.available(), reason="native kernels unavailable")


def _calibration(dtype: torch.dtype, seed: int = 0) -> PairwiseCalibration:
    torch.manual_seed(seed)
    cal = PairwiseCalibration().to(dtype)
    with torch.no_grad():  # away from the zero-initialised last layer, so every term matters
        for p in cal.parameters():
            p.add_(0.5 * torch.randn(p.shape, dtype=dtype))
    return cal


def _params(cal: PairwiseCalibration) -> tuple[torch.Tensor, ...]:
    a, b = cal.net[0], cal.net[2]
    return (a.weight, a.bias, b.weight, b.bias, cal.out.weight, cal.out.bias, cal.slope, cal.bias)


def _inputs(bsz: int, n: int, dtype: torch.dtype, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Symmetric w >= 0 (some exact zeros, as the solver's cut edges) and y > 0, zero
    diagonals; y spans several decades (squared metres)."""
    gen = torch.Generator().manual_seed(seed)
    off = 1 - torch.eye(n, dtype=dtype)
    w = torch.rand(bsz, n, n, generator=gen, dtype=dtype)
    w = torch.where(w < 0.3, 0.0, w)
    y = torch.exp(4 * torch.randn(bsz, n, n, generator=gen, dtype=dtype))
    return (torch.triu(w, 1) + torch.triu(w, 1).mT) * off, (torch.triu(y, 1) + torch.triu(y, 1).mT)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize(("bsz", "n"), [(1, 2), (4, 10), (3, 37)])
def test_native_equals_the_module_form(dtype: torch.dtype, bsz: int, n: int) -> None:
    cal = _calibration(dtype, seed=n)
    w, y = _inputs(bsz, n, dtype, seed=bsz * n)
    w.requires_grad_(True)
    y.requires_grad_(True)
    assert native_ready(w, y, 16)
    up = {"atol": 1e-6, "rtol": 1e-5} if dtype == torch.float32 else {"atol": 1e-13, "rtol": 1e-12}
    g = torch.randn(bsz, n, n, generator=torch.Generator().manual_seed(1), dtype=dtype)
    results = []
    for form in (cal.forward, cal.full):
        cal.zero_grad()
        w.grad = y.grad = None
        out = form(w, y)
        (out * g).sum().backward()
        # A consumer of a symmetric input sees each pair's two entries summed.
        grads = [
            w.grad + w.grad.mT,
            y.grad + y.grad.mT,
            *(p.grad.clone() for p in cal.parameters()),
        ]
        results.append((out.detach(), grads))
    (nat, nat_grads), (ref, ref_grads) = results
    assert torch.equal(nat, nat.mT) and (nat.diagonal(dim1=1, dim2=2) == 0).all()
    torch.testing.assert_close(nat, ref, **up)
    for a, b in zip(nat_grads, ref_grads, strict=True):
        scale = b.abs().max().clamp_min(1.0)
        torch.testing.assert_close(a / scale, b / scale, **up)


def test_native_gradients_match_finite_differences() -> None:
    cal = _calibration(torch.float64, seed=3)
    w0, y0 = _inputs(2, 5, torch.float64, seed=4)
    w0 = w0 + 0.05 * (1 - torch.eye(5, dtype=torch.float64))  # off the clamp's kink at w = 0

    def fn(a: torch.Tensor, b: torch.Tensor, *params: torch.Tensor) -> torch.Tensor:
        return calibrate_upper((a + a.mT) / 2, (b + b.mT) / 2, cal.eps, params)

    inputs = (w0.requires_grad_(True), y0.requires_grad_(True), *_params(cal))
    assert torch.autograd.gradcheck(fn, inputs, eps=1e-6, atol=1e-6)


def test_other_inputs_take_the_module_form() -> None:
    cal = _calibration(torch.float32)
    w, y = _inputs(2, 6, torch.float32, seed=0)
    lopsided = y.clone()
    lopsided[0, 1, 2] += 1.0
    assert not native_ready(w, lopsided, 16)
    assert torch.equal(cal(w, lopsided), cal.full(w, lopsided))
    assert not native_ready(w[0], y[0], 16)  # unbatched
    assert torch.equal(cal(w[0], y[0]), cal.full(w[0], y[0]))
    assert not native_ready(w.half(), y.half(), 16)
    assert not native_ready(w, y, 65)  # wider than the kernel's buffers


def test_nan_input_stays_nan() -> None:
    cal = _calibration(torch.float32)
    w, y = _inputs(1, 4, torch.float32, seed=2)
    w[0, 1, 2] = w[0, 2, 1] = float("nan")
    out = cal(w, y)
    assert out[0, 1, 2].isnan() and out[0, 2, 1].isnan()
    assert torch.isfinite(out[0, 0, 1]) and out[0, 0, 0] == 0
