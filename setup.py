"""Package build: everything is declared in pyproject.toml except the native solver library.

``identifier/_native*.so`` (the kernels of ``identifier/csrc``, called through ctypes) is built
as an ordinary extension module, so ``pip install`` / ``make install`` compile it once at
install time. It needs only a C++17 compiler and the Python headers (no torch at build time).
``optional=True``: without a compiler the install still succeeds and the solvers fall back to
their torch loops with one warning (identifier/native.py).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from setuptools import Extension, setup

HERE = Path(__file__).resolve().parent
spec = importlib.util.spec_from_file_location("native_build", HERE / "identifier/native_build.py")
assert spec is not None and spec.loader is not None
nb = importlib.util.module_from_spec(spec)
spec.loader.exec_module(nb)  # standard library only: no torch in the build environment

setup(
    ext_modules=[
        Extension(
            "identifier._native",
            sources=[f"identifier/csrc/{name}" for name in nb.SOURCES],
            depends=[f"identifier/csrc/{name}" for name in nb.HEADERS],
            extra_compile_args=nb.compile_args(HERE / "identifier" / "csrc"),
            language="c++",
            optional=True,
        )
    ]
)
