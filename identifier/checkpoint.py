"""Atomic, weights-only checkpoints of a GraphIdentifier (config + state_dict + extras)."""

from __future__ import annotations

import dataclasses
import os
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

import torch

FORMAT = "swarmgraph-checkpoint"
FORMAT_VERSION = 1


def _package_version() -> str:
    try:
        return metadata.version("swarmgraph")
    except metadata.PackageNotFoundError:
        return "unknown"


def save_checkpoint(path: str | os.PathLike[str], model: torch.nn.Module, **extra: Any) -> Path:
    """Write ``{"format", "format_version", "package_version", "identifier_config", "model",
    **extra}`` atomically (temp file in the same directory, fsync, ``os.replace``).

    Args:
        path: destination file.
        model: a GraphIdentifier (needs a ``config`` dataclass attribute).
        **extra: additional entries (optimiser state, step counters...); must be loadable with
            ``torch.load(weights_only=True)`` (tensors, numbers, strings, containers).

    Returns:
        The path written.
    """
    path = Path(path)
    reserved = {"format", "format_version", "package_version", "identifier_config", "model"}
    clash = reserved & set(extra)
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            torch.save(payload, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Load and validate a checkpoint written by :func:`save_checkpoint` (weights only).

    Raises:
        ValueError: the file is not a swarmgraph checkpoint, has another format version, or is
            truncated/corrupt.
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
    return ckpt
