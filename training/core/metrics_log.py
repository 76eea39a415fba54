"""The run's metrics file: one JSON object a line, ``{"step", "split", ...values}``."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import IO

from training.core.runtime import atomic_write


def read_rows(path: Path) -> list[dict]:
    """Every complete row of a metrics file (a torn last line from a crash is skipped)."""
    rows = []
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict):
            rows.append(row)
    return rows


def _step(row: dict) -> float:
    """A row's step (inf for a row without an int step: it is dropped on resume)."""
    step = row.get("step")
    return step if isinstance(step, int) and not isinstance(step, bool) else math.inf


class MetricsLog:
    """Append-only JSONL metrics, cut on resume to the checkpoint's step.

    Lines written after the last checkpoint are dropped when a run resumes, so a
    resumed run's file equals an uninterrupted run's file. The cut is atomic: the kept
    rows go to a temporary file (fsynced) that replaces the old file, so a crash during
    the rewrite leaves the old file whole; only then is the file opened for appending.
    """

    def __init__(self, path: Path, *, resume_step: int = 0) -> None:
        self.path = path
        self.rows: list[dict] = []
        if path.exists() or path.is_symlink():  # a planted link is replaced, never followed
            rows = read_rows(path) if path.is_file() and not path.is_symlink() else []
            kept = [r for r in rows if _step(r) <= resume_step]

            def write(handle: IO[bytes]) -> None:
                for row in kept:
                    handle.write((json.dumps(row) + "\n").encode())

            atomic_write(path, write)
            self.rows = kept
        self._handle = path.open("a")

    def logged(self, step: int, split: str) -> dict[str, float] | None:
        """The values of the ``split`` row at ``step`` already in the file, if there is one."""
        for row in reversed(self.rows):
            if row.get("step") == step and row.get("split") == split:
                return {k: v for k, v in row.items() if k not in ("step", "split")}
        return None

    def write(self, step: int, split: str, values: dict[str, float]) -> None:
        """Append one row and flush it."""
        row = {"step": step, "split": split, **values}
        self.rows.append(row)
        self._handle.write(json.dumps(row) + "\n")
        self._handle.flush()

    def sync(self) -> None:
        """Flush and fsync the rows written so far (before a checkpoint that covers them)."""
        self._handle.flush()
        os.fsync(self._handle.fileno())

    def close(self) -> None:
        """Close the file."""
        self._handle.close()
