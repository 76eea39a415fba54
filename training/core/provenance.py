"""Where a checkpoint comes from, written by the code that makes it (never by hand)."""

from __future__ import annotations

import datetime
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def git_commit(root: Path = ROOT) -> str:
    """The checkout's commit (``+dirty`` if tracked files are modified), or ``unknown``."""
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, check=True, timeout=10,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return head + ("+dirty" if dirty else "")


def provenance(*, seed: int, data: str, argv: list[str] | None = None) -> dict[str, Any]:
    """The metadata every shipped checkpoint carries.

    Args:
        seed: the run's one seed.
        data: what the model was trained on, in words (generated from the run's config).
        argv: the command line (default: this process's).

    Returns:
        ``{"seed", "command", "commit", "data", "created"}`` (strings and an int).
    """
    args = sys.argv if argv is None else argv
    command = " ".join([Path(args[0]).name, *args[1:]]) if args else ""
    return {
        "seed": int(seed),
        "command": command,
        "commit": git_commit(),
        "data": data,
        "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    }
