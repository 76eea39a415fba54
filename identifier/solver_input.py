"""Input checks of :func:`identifier.solve_graph` and the choice of its back-end.

The distance check is one pass: on the native path it also writes the solver's ``neg = −2Y``
(``identifier/csrc/pairwise.cpp``, ``dense_stats``); elsewhere three torch reductions.
"""

from __future__ import annotations

import numbers
from typing import Literal

import torch

from identifier import native
from identifier.edges import as_batched, check_finite, check_square

__all__ = ["METHODS", "Method", "resolve_method", "validate"]

Method = Literal["auto", "cpp", "eager", "compile"]
METHODS: tuple[str, ...] = ("auto", "cpp", "eager", "compile")
"""Back-ends of :func:`solve_graph` (module docstring)."""


def _real_dtype(t: torch.Tensor) -> bool:
    return not (t.is_complex() or t.dtype == torch.bool)


def _check_param(
    x: float | torch.Tensor, name: str, batch: int, like: torch.Tensor
) -> torch.Tensor:
    if isinstance(x, bool) or (isinstance(x, torch.Tensor) and not _real_dtype(x)):
        raise ValueError(f"{name} must be a real number or tensor, got {x!r}")
    if not isinstance(x, torch.Tensor | numbers.Real):
        raise ValueError(f"{name} must be a real number or tensor, got {x!r}")
    t = torch.as_tensor(x, dtype=like.dtype, device=like.device)
    if t.dim() == 0:
        t = t.expand(batch)
    if t.shape != (batch,):
        raise ValueError(f"{name} must be a scalar or have shape ({batch},), got {tuple(t.shape)}")
    if bool((torch.isfinite(t) & (t > 0)).all()):  # one sync for the common, valid case
        return t
    check_finite(t, name)
    raise ValueError(f"{name} must be > 0, got {t.detach().min().item()}")


def _dist_stats(d: torch.Tensor, neg: torch.Tensor | None) -> tuple[float, float, float, float]:
    """(non-finite count, min, max |d|, max |d − dᵀ|) of (B, n, n) ``d`` in one pass; with
    ``neg`` (native path only) also writes ``−(d + dᵀ)`` with ``−inf`` on the diagonal."""
    if neg is not None:
        out = torch.empty(4, dtype=torch.float64)
        bsz, n = d.shape[0], d.shape[-1]
        native.call("dense_stats", d.dtype, d, bsz, n, neg, out)
        bad, low, scale, asym = out.tolist()
        return bad, low, scale, asym
    bad = float((~torch.isfinite(d)).sum())
    if bad:
        return bad, 0.0, 0.0, 0.0
    asym = (d - d.transpose(1, 2)).abs().amax()
    low, scale, asym = torch.stack([d.min(), d.abs().amax(), asym]).tolist()
    return 0.0, low, scale, asym


def validate(
    dist: torch.Tensor, alpha: float | torch.Tensor, beta: float | torch.Tensor, native_path: bool
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, bool, torch.Tensor | None]:
    """Checked (B, n, n) dist, (B,) α and β, whether a batch axis was added, and (native path)
    the solver's ``neg = −2Y`` written by the same pass that checked ``dist``."""
    if not isinstance(dist, torch.Tensor):
        raise ValueError(f"dist must be a torch.Tensor, got {type(dist).__name__}")
    if dist.dtype not in (torch.float32, torch.float64):
        raise ValueError(f"dist must be float32 or float64, got {dist.dtype}")
    dist3, squeeze = as_batched(dist, "dist")
    check_square(dist3, "dist")
    n = dist3.shape[-1]
    if n < 2:
        raise ValueError(f"dist must describe at least 2 nodes, got n = {n}")
    d = dist3.detach()
    neg = None
    if native_path:
        d = d.contiguous()
        neg = torch.empty_like(d)
    bad, low, scale, asym = _dist_stats(d, neg)
    if bad:
        check_finite(dist3, "dist")
    if low < 0:
        raise ValueError(f"dist must be non-negative (squared distances), got minimum {low}")
    if asym > 16 * torch.finfo(dist3.dtype).eps * max(scale, 1e-30):
        raise ValueError(f"dist must be symmetric, got max |dist - distᵀ| = {asym}")
    a = _check_param(alpha, "alpha", dist3.shape[0], dist3)
    b = _check_param(beta, "beta", dist3.shape[0], dist3)
    return dist3, a, b, squeeze, neg


def resolve_method(method: str, device: torch.device) -> str:
    """The back-end to run for ``method`` on ``device`` (``"auto"`` resolved)."""
    if not isinstance(method, str) or method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if method == "auto":
        return "cpp" if device.type == "cpu" and native.available() else "eager"
    if method == "cpp":
        if device.type != "cpu":
            raise ValueError(f"method='cpp' runs on CPU tensors, got a tensor on {device}")
        native.require()
    return method
