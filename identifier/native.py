"""ctypes bindings of the native solver library (``identifier/csrc``, built at install time).

:func:`library` loads ``identifier/_native*.so``, which ``pip install`` / ``make install`` build
with the package (see ``setup.py`` and :mod:`identifier.native_build`). When the file is
missing or was built from other sources, it is rebuilt once (a few seconds with a C++
compiler) next to this module, or under ``$XDG_CACHE_HOME/swarmgraph`` when the package folder
is read-only. Where no compiler exists the solvers fall back to their torch loops with one
``RuntimeWarning``. ``SWARMGRAPH_NATIVE=0`` disables the library (the torch loops only).

The wrappers take CPU tensors of one float dtype (float32 or float64), contiguous, and pass
their data pointers; shapes are documented per function in :mod:`identifier.solver_native`.
"""

from __future__ import annotations

import ctypes
import os
import threading
import warnings
from pathlib import Path
from typing import Any

import torch

from identifier import native_build as nb

__all__ = ["available", "call", "library", "require"]

_LOCK = threading.Lock()
_STATE: dict[str, object] = {}
_SUFFIX = {torch.float32: "f32", torch.float64: "f64"}


def _locations() -> list[Path]:
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "swarmgraph"
    return [nb.HERE / nb.library_name(), cache / f"{nb.source_hash()}{nb.library_name()}"]


def _load() -> ctypes.CDLL:
    want = nb.source_hash() if (nb.CSRC / nb.SOURCES[0]).is_file() else None
    places = _locations()
    for path in places:  # an up-to-date build (or any build, when the sources are not shipped)
        if path.is_file() and (want is None or nb.embedded_hash(path) == want):
            return ctypes.CDLL(str(path))
    if want is None:
        raise RuntimeError(f"no native library at {places[0]} and no sources to build it")
    errors = []
    for path in places:
        try:
            return ctypes.CDLL(str(nb.build(path)))
        except (OSError, RuntimeError) as exc:  # read-only folder, no compiler, compile error
            errors.append(f"{path}: {exc}")
    raise RuntimeError("building the native solver library failed:\n" + "\n".join(errors))


def library() -> ctypes.CDLL | None:
    """The loaded library, or None (with one warning per process) when it cannot be had."""
    with _LOCK:
        if "lib" not in _STATE:
            lib, err = None, None
            if os.environ.get("SWARMGRAPH_NATIVE", "1") == "0":
                err = "disabled by SWARMGRAPH_NATIVE=0"
            else:
                try:
                    lib = _load()
                except (OSError, RuntimeError) as exc:
                    err = str(exc)
            _STATE["lib"], _STATE["error"] = lib, err
            if lib is None and err is not None and not err.startswith("disabled"):
                warnings.warn(
                    f"identifier: the native solver kernels are unavailable ({err.splitlines()[0]})"
                    "; the solvers use their (slower) torch loops",
                    RuntimeWarning,
                    stacklevel=3,
                )
        return _STATE["lib"]  # type: ignore[return-value]


def available() -> bool:
    """Whether the native kernels can be used in this process."""
    return library() is not None


def require() -> ctypes.CDLL:
    """The library, or ``RuntimeError`` saying why it is unavailable (``method='cpp'``)."""
    lib = library()
    if lib is None:
        raise RuntimeError(f"the native solver kernels are unavailable: {_STATE['error']}")
    return lib


_FUNCS: dict[str, Any] = {}  # ctypes function pointers, argtypes fixed at their first call


def _kind(x: object, real: type) -> type:
    if isinstance(x, torch.Tensor) or x is None:
        return ctypes.c_void_p
    return real if isinstance(x, float) else ctypes.c_int64


def _value(x: object) -> object:
    if isinstance(x, torch.Tensor):
        if not (x.is_cpu and x.is_contiguous()):
            raise ValueError("native kernels take contiguous CPU tensors")
        return x.data_ptr()
    return x


def call(name: str, dtype: torch.dtype | None, *args: object) -> int:
    """Call ``sg_<name>[_f32|_f64]``: tensors as data pointers (None: a null pointer), Python
    ints and bools as int64, Python floats as the dtype's C type; returns the int64 result.

    A function's argument types are fixed from its first call (ctypes then converts in C).
    """
    key = name if dtype is None else f"{name}_{_SUFFIX[dtype]}"
    fn = _FUNCS.get(key)
    if fn is None:
        fn = getattr(require(), f"sg_{key}")
        real = ctypes.c_double if dtype == torch.float64 else ctypes.c_float
        fn.argtypes = [_kind(a, real) for a in args]
        fn.restype = ctypes.c_int64
        _FUNCS[key] = fn
    return int(fn(*(_value(a) for a in args)) or 0)
