"""The run's metrics file: one JSON object a line, ``{"step", "split", ...values}``."""

from __future__ import annotations

import json
import math
from pathlib import Path


class MetricsLog:
    """Append-only JSONL metrics, truncated on resume to the checkpoint's step.

    Lines written after the last checkpoint are dropped when a run resumes, so a
    resumed run's file equals an uninterrupted run's file.
    """

    def __init__(self, path: Path, *, resume_step: int = 0) -> None:
        self.path = path
        self.rows: list[dict] = []
        if resume_step > 0 and path.exists():
            for line in path.read_text().splitlines():
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:  # a torn last line from a crash
                    continue
                if row.get("step", math.inf) <= resume_step:
                    self.rows.append(row)
        self._handle = path.open("w")
        for row in self.rows:
            self._handle.write(json.dumps(row) + "\n")
        self._handle.flush()

    def write(self, step: int, split: str, values: dict[str, float]) -> None:
        """Append one row and flush it."""
        row = {"step": step, "split": split, **values}
        self.rows.append(row)
        self._handle.write(json.dumps(row) + "\n")
        self._handle.flush()

    def close(self) -> None:
        """Close the file."""
        self._handle.close()
