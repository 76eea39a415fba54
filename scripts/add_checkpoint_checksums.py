"""Add the load-time checksum to checkpoints written before checksums existed.

.venv/bin/python scripts/add_checkpoint_checksums.py checkpoints/*.pt

Every entry is kept as it is (the script checks that each tensor reloads equal); the file
is rewritten atomically with ``checksum`` added. Files that already carry one are skipped.
"""

from __future__ import annotations

import sys
from pathlib import Path

import torch

from identifier.checkpoint import checksum, load_checkpoint
from training.core.runtime import atomic_write


def add_checksum(path: Path) -> bool:
    """Rewrite ``path`` with a checksum; False if it already had one."""
    data = load_checkpoint(path)  # validates the format and the weights
    if "checksum" in data:
        return False
    data["checksum"] = checksum(data)
    atomic_write(path, lambda handle: torch.save(data, handle))
    again = load_checkpoint(path)
    for key, value in data["model"].items():
        if not torch.equal(again["model"][key], value):
            raise AssertionError(f"{path}: {key} changed on rewrite")
    return True


def main(paths: list[str]) -> None:
    """Add checksums to every file in ``paths`` and say which were rewritten."""
    for name in paths:
        done = add_checksum(Path(name))
        print(f"{name}: {'checksum added' if done else 'already has a checksum'}")


if __name__ == "__main__":
    main(sys.argv[1:])
