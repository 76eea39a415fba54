"""Atomic, weights-only, checksummed checkpoints of a GraphIdentifier (config, state, extras).

Every file carries ``checksum``: SHA-256 of a canonical encoding of everything else in it
(tensor dtypes, shapes and bytes; numbers; strings; containers), checked at load, so a
flipped bit anywhere in the data is refused rather than loaded as a weight of 1e37. Files
written before checksums existed load without one, but their model weights must be finite
and below `MAX_ABS_WEIGHT`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import tempfile
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from typing import IO, Any

import torch

FORMAT = "swarmgraph-checkpoint"
FORMAT_VERSION = 1
MAX_ABS_WEIGHT = 1e20
"""A model weight beyond this (or not finite) marks a corrupt file: float32 distances of such
features overflow anyway."""
_RESERVED = {"format", "format_version", "package_version", "identifier_config", "model"}


def _feed(h: Any, obj: Any) -> None:
    """Hash ``obj`` canonically into ``h`` (dict keys sorted, types tagged)."""
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous()
        h.update(f"T{t.dtype}{tuple(t.shape)}".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    elif isinstance(obj, dict):
        h.update(f"D{len(obj)}".encode())
        for key in sorted(obj, key=repr):
            _feed(h, key)
            _feed(h, obj[key])
    elif isinstance(obj, list | tuple):
        h.update(f"{type(obj).__name__[0]}{len(obj)}".encode())
        for item in obj:
            _feed(h, item)
    elif obj is None or isinstance(obj, bool | int | float | str | bytes):
        h.update(f"{type(obj).__name__}:{obj!r};".encode())
    else:
        raise TypeError(f"cannot checksum a {type(obj).__name__} in a checkpoint")


def checksum(payload: dict[str, Any]) -> str:
    """SHA-256 (hex) of every entry of ``payload`` but ``checksum`` itself."""
    h = hashlib.sha256()
    _feed(h, {k: v for k, v in payload.items() if k != "checksum"})
    return h.hexdigest()


def _check_weights(path: object, state: Any) -> None:
    if not isinstance(state, dict):
        raise ValueError(f"checkpoint {path}: the 'model' entry is not a state_dict")
    for name, value in state.items():
        if isinstance(value, torch.Tensor) and value.is_floating_point() and value.numel():
            top = float(value.detach().abs().max())
            if not (math.isfinite(top) and top <= MAX_ABS_WEIGHT):
                raise ValueError(
                    f"checkpoint {path} is corrupt: weight {name!r} reaches |w| = {top:.3g} "
                    f"(> {MAX_ABS_WEIGHT:g} or not finite)"
                )


def _package_version() -> str:
    try:
        return metadata.version("swarmgraph")
    except metadata.PackageNotFoundError:
        return "unknown"


def save_checkpoint(path: str | os.PathLike[str], model: torch.nn.Module, **extra: Any) -> Path:
    """Write ``{"format", "format_version", "package_version", "identifier_config", "model",
    **extra, "checksum"}`` atomically (temp file in the same directory, fsync, ``os.replace``).

    Args:
        path: destination file.
        model: a GraphIdentifier (needs a ``config`` dataclass attribute).
        **extra: additional entries (optimiser state, step counters...); must be loadable with
            ``torch.load(weights_only=True)`` (tensors, numbers, strings, containers).

    Returns:
        The path written.
    """
    path = Path(path)
    clash = (_RESERVED | {"checksum"}) & set(extra)
    if clash:
        raise ValueError(f"extra keys {sorted(clash)} are reserved by the checkpoint format")
    config = model.config
    payload = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "package_version": _package_version(),
        "identifier_config": dataclasses.asdict(config),  # type: ignore[call-overload]
        "model": model.state_dict(),
        **extra,
    }
    payload["checksum"] = checksum(payload)
    write_atomically(path, lambda fh: torch.save(payload, fh))
    return path


def current_umask() -> int:
    """The process umask (read from /proc on Linux; elsewhere set and restored at once)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_atomically(path: str | os.PathLike[str], write: Callable[[IO[bytes]], object]) -> None:
    """Write a file so that a crash leaves either the old file or the new one, never half.

    ``write`` receives a binary file object on a temp file in the same directory; it is
    fsynced, given the permissions a plain ``open`` would (0666 less the umask, not the
    temp file's 0600) and renamed over ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fchmod(fh.fileno(), 0o666 & ~current_umask())
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Load and validate a checkpoint written by :func:`save_checkpoint` (weights only).

    Raises:
        ValueError: the file is not a swarmgraph checkpoint, has another format version, is
            truncated/corrupt, fails its checksum, or holds non-finite or absurd weights.
    """
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as exc:  # truncated zip, pickle errors, ...
        raise ValueError(f"cannot read checkpoint {path}: truncated or corrupt ({exc})") from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        got = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise ValueError(f"{path} is not a {FORMAT!r} file (format = {got!r})")
    if ckpt.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{path} has format_version {ckpt.get('format_version')!r}; "
            f"this version reads {FORMAT_VERSION}"
        )
    for key in ("identifier_config", "model"):
        if key not in ckpt:
            raise ValueError(f"checkpoint {path} lacks the {key!r} entry")
    if "checksum" in ckpt:
        try:
            actual = checksum(ckpt)
        except TypeError as exc:
            raise ValueError(f"checkpoint {path} is corrupt: {exc}") from exc
        if actual != ckpt["checksum"]:
            raise ValueError(
                f"checkpoint {path} is corrupt: its checksum {str(ckpt['checksum'])[:12]}... "
                f"does not match its contents ({actual[:12]}...); refusing to load it"
            )
    _check_weights(path, ckpt["model"])
    return ckpt
