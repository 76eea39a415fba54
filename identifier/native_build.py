"""Build recipe of the native solver library ``identifier/_native*.so`` (standard library only).

One recipe serves the package build (``setup.py``: ``pip install`` / ``make install`` compile it
as an extension module) and the run-time rebuild of :mod:`identifier.native` when the library
is missing or older than its sources. The library embeds a hash of its sources and flags
(``SGHASH:<hex>``) so a stale build is recognised without loading it.

``python identifier/native_build.py [--if-stale]`` builds it in place (next to this file).
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import sysconfig
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
CSRC = HERE / "csrc"
SOURCES = ("dense.cpp", "table.cpp", "knn_grid.cpp", "pairwise.cpp", "pair_calib.cpp", "module.cpp")
HEADERS = ("common.h", "dense_sweep.h")
FLAGS = ("-O3", "-std=c++17", "-fopenmp-simd", "-ffp-contract=off", "-fvisibility=hidden")
MARK = b"SGHASH:"

__all__ = ["FLAGS", "SOURCES", "build", "compile_args", "library_name", "source_hash"]


def source_hash(csrc: Path = CSRC) -> str:
    """Hex digest of the sources, headers and flags (16 characters)."""
    h = hashlib.sha256(" ".join(FLAGS).encode())
    for name in (*SOURCES, *HEADERS):
        h.update(name.encode())
        h.update((csrc / name).read_bytes())
    return h.hexdigest()[:16]


def compile_args(csrc: Path = CSRC) -> list[str]:
    """Compiler flags, including the embedded source hash."""
    return [*FLAGS, f'-DSG_SOURCE_HASH="{MARK.decode()}{source_hash(csrc)}"']


def library_name() -> str:
    """File name of the extension module for this interpreter (``_native.cpython-…so``)."""
    return "_native" + str(sysconfig.get_config_var("EXT_SUFFIX") or ".so")


def embedded_hash(path: Path) -> str | None:
    """The source hash a built library carries, read from its bytes (None if absent)."""
    data = path.read_bytes()
    at = data.find(MARK)
    if at < 0:
        return None
    return data[at + len(MARK) : at + len(MARK) + 16].decode("ascii", "replace")


def build(dest: Path, *, timeout: float = 300.0) -> Path:
    """Compile the library to ``dest`` (atomically: a temporary file, then a rename).

    Raises:
        RuntimeError: no C++ compiler found, or the compiler failed (its output in the message).
    """
    cxx = os.environ.get("CXX") or shutil.which("c++") or shutil.which("g++")
    if cxx is None:
        raise RuntimeError("no C++ compiler (set CXX, or install g++)")
    include = sysconfig.get_paths()["include"]
    dest.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".native-", suffix=".so", dir=dest.parent)
    os.close(fd)
    cmd = [*shlex.split(cxx), *compile_args(), "-shared", "-fPIC", f"-I{include}"]
    cmd += [str(CSRC / s) for s in SOURCES] + ["-o", tmp]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"{shlex.join(cmd)} failed:\n{proc.stderr[-4000:]}")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o755 & ~umask)  # mkstemp makes it 0600: readable by all, as a build is
        os.replace(tmp, dest)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return dest


if __name__ == "__main__":
    import sys

    target = HERE / library_name()
    if "--if-stale" in sys.argv[1:] and target.is_file() and embedded_hash(target) == source_hash():
        print(f"{target}: up to date")
    else:
        print(f"built {build(target)}")
