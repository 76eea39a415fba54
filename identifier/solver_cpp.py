"""Opt-in C++ backend for the no-grad iterations of Algorithm 1 (``solve_graph(compiled="cpp")``).

The kernel (``identifier/csrc/solver_dense.cpp``, loaded from the source tree) runs the whole
no-grad loop for each item of a batch: per iteration one pass over the upper triangle of
``neg = −2Y`` (each pair is computed once and added to both degrees, so half of the n×n array is
read; four rows per sweep, so each degree entry is updated once per four pairs), then the O(n)
dual update, momentum and relative-change stopping test of
:func:`identifier.solver_kernels.update`. It is single-threaded; the pair loop is vectorised
(``#pragma omp simd``) and has an AVX2 variant (intrinsics, chosen at run time).

It is compiled with :func:`torch.utils.cpp_extension.load_inline` on first use (tens of seconds;
torch caches the build on disk, keyed by the source, so later processes only load it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from identifier import solver_kernels as K

__all__ = ["available", "load", "run_dense"]

SOURCE = Path(__file__).parent / "csrc" / "solver_dense.cpp"
_MODULE: list[Any] = []
_ERROR: list[BaseException] = []


def load() -> Any:
    """The compiled extension module (built on the first call, then cached in-process).

    Raises:
        RuntimeError: when the build fails (no C++ compiler / ninja, or a compile error); the
            message carries the original error. A failure is remembered (no retry).
    """
    if _MODULE:
        return _MODULE[0]
    if _ERROR:
        raise RuntimeError(f"the C++ solver backend is unavailable: {_ERROR[0]!r}") from _ERROR[0]
    from torch.utils.cpp_extension import load_inline

    try:
        mod = load_inline(
            name="identifier_solver_dense",
            cpp_sources=[SOURCE.read_text()],
            functions=["run_dense"],
            extra_cflags=["-O3", "-fopenmp-simd"],
            verbose=False,
        )
    except Exception as exc:  # toolchain missing or compile error
        _ERROR.append(exc)
        raise RuntimeError(f"building the C++ solver backend failed: {exc!r}") from exc
    _MODULE.append(mod)
    return mod


def available() -> bool:
    """Whether the extension builds (or is built) here; builds it if needed."""
    try:
        load()
    except RuntimeError:
        return False
    return True


@torch.no_grad()
def run_dense(
    neg: torch.Tensor, inv2b: torch.Tensor, alpha: torch.Tensor, lip: torch.Tensor,
    tol2: torch.Tensor, iterations: int, st: K.Loop,
) -> K.Loop:  # fmt: skip
    """Up to ``iterations`` no-grad iterations with per-item stopping, like the eager loop.

    Args:
        neg: (B, n, n) ``−2Y`` (the diagonal is never read).
        inv2b, alpha, lip, tol2: (B, 1) 1/(2β), α, L = (n−1)/β, tol².
        iterations: iteration cap for this call.
        st: loop variables (not modified; a new :class:`~identifier.solver_kernels.Loop` is
            returned).
    """
    mod = load()
    dtype = neg.dtype
    out = K.Loop(*(t.detach().contiguous().clone() for t in st))
    scalars = [t.detach().to(dtype).contiguous() for t in (inv2b, alpha, lip, tol2)]
    mod.run_dense(neg.contiguous(), *scalars, int(iterations), *out)
    return out
