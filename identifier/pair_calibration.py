"""The pairwise calibration φ(w, y) on the pairs i < j, in one native pass each way.

φ is applied to every pair alike and its inputs are symmetric, so its values on the upper
triangle are the whole (B, n, n) map. :class:`identifier.model.PairwiseCalibration` calls
:func:`calibrate_upper` for symmetric CPU float inputs when the native library is loaded
(``identifier/csrc/pair_calib.cpp``): half the pairs, and two calls instead of the dozen small
autograd nodes of the module form, which dominate at the n ≤ 50 of online training. The same
arithmetic as the module form, except its own tanh (float32: within a few ulp of torch's) and
its summation order of the parameter gradients. First-order gradients only.
"""

from __future__ import annotations

from typing import Any

import torch

from identifier import native

__all__ = ["calibrate_upper", "native_ready"]


def native_ready(w: torch.Tensor, y: torch.Tensor, hidden: int) -> bool:
    """Whether :func:`calibrate_upper` takes these inputs: symmetric (B, n, n) CPU float32 or
    float64 tensors of one dtype, a hidden width ≤ 64 and the native library loaded."""
    return (
        w.dim() == 3
        and w.shape == y.shape
        and w.device.type == "cpu"
        and y.device.type == "cpu"
        and w.dtype in (torch.float32, torch.float64)
        and y.dtype == w.dtype
        and 1 <= hidden <= 64
        and native.available()
        and torch.equal(w, w.mT)
        and torch.equal(y, y.mT)
    )


class _UpperCalibration(torch.autograd.Function):
    """σ(a·u + c + MLP(u, v)) on the pairs i < j; u = log(w + ε), v = log y."""

    @staticmethod
    def forward(ctx: Any, w: torch.Tensor, y: torch.Tensor, eps: float, *params: torch.Tensor):
        w, y = w.detach().contiguous(), y.detach().contiguous()
        params = tuple(p.detach().contiguous() for p in params)
        bsz, n, _ = w.shape
        hidden = params[0].shape[0]
        rows = bsz * (n * (n - 1) // 2)
        out = w.new_empty(bsz, n, n)
        uv, s = w.new_empty(rows, 2), w.new_empty(rows)
        h1, h2 = w.new_empty(rows, hidden), w.new_empty(rows, hidden)
        status = native.call("pair_calib", w.dtype, w, y, bsz, n, hidden, float(eps), *params,
                             out, uv, h1, h2, s)  # fmt: skip
        if status != 0:
            raise RuntimeError(f"native pair calibration failed (status {status})")
        ctx.save_for_backward(w, y, uv, h1, h2, s, *params)
        ctx.eps = float(eps)
        return out

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx: Any, grad: torch.Tensor):
        w, y, uv, h1, h2, s, *params = ctx.saved_tensors
        bsz, n, _ = w.shape
        hidden = params[0].shape[0]
        gw = torch.empty_like(w) if ctx.needs_input_grad[0] else None
        gy = torch.empty_like(y) if ctx.needs_input_grad[1] else None
        gparams = [torch.empty_like(p) for p in params]
        status = native.call("pair_calib_back", w.dtype, w, y, grad.contiguous(), bsz, n, hidden,
                             ctx.eps, *params, uv, h1, h2, s, gw, gy, *gparams)  # fmt: skip
        if status != 0:
            raise RuntimeError(f"native pair calibration failed (status {status})")
        needed = ctx.needs_input_grad[3:]
        return (gw, gy, None, *(g if k else None for g, k in zip(gparams, needed, strict=True)))


def calibrate_upper(
    w: torch.Tensor, y: torch.Tensor, eps: float, params: tuple[torch.Tensor, ...]
) -> torch.Tensor:
    """φ(w, y) on symmetric (B, n, n) inputs, evaluated on the pairs i < j and mirrored.

    Args:
        w: (B, n, n) symmetric solver weights (≥ 0), CPU float32/64.
        y: (B, n, n) symmetric feature distances (> 0 off the diagonal), same dtype.
        eps: the ε of ``log(w + ε)``.
        params: (W₁ (h, 2), b₁ (h,), W₂ (h, h), b₂ (h,), W₃ (1, h), b₃ (1,), a (), c ()) of
            :class:`identifier.model.PairwiseCalibration`, same dtype.

    Returns:
        (B, n, n) weights in (0, 1) off the diagonal, 0 on it; symmetric.
    """
    return _UpperCalibration.apply(w, y, eps, *params)
