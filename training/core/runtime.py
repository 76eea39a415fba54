"""Run-time plumbing resolved once per run: device, generators, run directory, atomic writes."""

from __future__ import annotations

import fcntl
import os
import shutil
import signal
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np
import torch

from identifier.checkpoint import write_atomically

MIN_FREE_BYTES = 64 * 2**20
"""A run refuses to start with less free disk than this in its run directory."""
RUN_FILES = ("config.json", "checkpoint.pt", "metrics.jsonl", "recording.rrd")
"""Files whose presence makes a directory a run directory (a new run never replaces them)."""


class RunDirError(RuntimeError):
    """A run directory that cannot be used: unwritable, a full disk, in use by a trainer."""


class Interrupted(Exception):
    """A run stopped by SIGINT or SIGTERM at an update boundary, after checkpointing there.

    Attributes:
        signum: the signal received.
        step: the updates done (the checkpoint's step).
        run_dir: the run directory, to ``--resume``.
    """

    def __init__(self, signum: int, step: int, run_dir: Path) -> None:
        self.signum, self.step, self.run_dir = signum, step, run_dir
        name = signal.Signals(signum).name
        super().__init__(
            f"{name}: stopped after update {step}, checkpoint saved; "
            f"continue with --resume {run_dir}"
        )


class SignalInterrupt(KeyboardInterrupt):
    """SIGINT or SIGTERM ending a job at once (``signum`` says which)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def raise_interrupt(signum: int, frame: object) -> None:
    """A signal handler that unwinds like Ctrl-C: files closed, child servers stopped."""
    raise SignalInterrupt(signum)


class StopSignals:
    """While active, SIGINT and SIGTERM ask the training loop to stop at the next update.

    The first signal only sets `requested`; the loop checkpoints at the end of the update
    in progress and raises `Interrupted`. A second signal raises `SignalInterrupt` at
    once (the last checkpoint stands). Outside the main thread it does nothing.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.requested: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: object) -> None:
        if self.requested is not None:
            raise SignalInterrupt(signum)
        self.requested = signum

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


def resolve_device(device: str) -> torch.device:
    """Turn ``auto | cpu | cuda`` into a `torch.device`, once, at start-up.

    Raises:
        ValueError: for an unknown name, or ``cuda`` on a machine without CUDA.
    """
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cpu":
        return torch.device("cpu")
    if device == "cuda":
        if not torch.cuda.is_available():
            raise ValueError("device='cuda' was requested but torch.cuda.is_available() is False")
        return torch.device("cuda")
    raise ValueError(f"device must be 'auto', 'cpu' or 'cuda', got {device!r}")


def episode_rng(seed: int, episode: int) -> np.random.Generator:
    """The generator that randomises training episode ``episode`` of a run seeded ``seed``.

    A pure function of (seed, episode), so a resumed run redraws exactly the same
    episodes as an uninterrupted one.
    """
    return np.random.default_rng(np.random.SeedSequence([seed, 0, episode]))


def model_generator(seed: int) -> torch.Generator:
    """The torch generator that initialises the model's parameters."""
    gen = torch.Generator()
    gen.manual_seed(int(np.random.SeedSequence([seed, 1]).generate_state(1)[0]))
    return gen


def prepare_run_dir(path: Path) -> Path:
    """Create the run directory and prove now, not after an hour, that it can be written.

    Raises:
        RunDirError: if the directory cannot be created or written, or the disk is full.
    """
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-") as probe:
            probe.write(b"x" * 4096)
            probe.flush()
            os.fsync(probe.fileno())
    except OSError as exc:
        raise RunDirError(f"run directory {str(path)!r} is not writable: {exc}") from exc
    free = shutil.disk_usage(path).free
    if free < MIN_FREE_BYTES:
        raise RunDirError(
            f"run directory {str(path)!r} has only {free / 2**20:.1f} MiB free; "
            f"need at least {MIN_FREE_BYTES / 2**20:.0f} MiB"
        )
    return path


def run_files(path: Path) -> list[str]:
    """The `RUN_FILES` present in ``path`` (empty: no run lives there)."""
    return [name for name in RUN_FILES if (path / name).exists()]


def new_run_dir(
    run_root: str, name: str | None, default: str, *, say: bool = True
) -> tuple[Path, str | None]:
    """The directory of a new (not resumed) run; an earlier run's directory is never reused.

    Args:
        run_root: the folder holding run directories.
        name: the run name asked for (``--name``), or None for ``default``.
        default: the default name (e.g. ``flocking-seed0``).
        say: print the fresh name chosen on stderr (only one process of a group says it).

    Returns:
        the run directory and, when the default directory already held a run, the fresh
        name chosen instead (``default-2``, ``default-3``, ...), else None.

    Raises:
        FileExistsError: if ``--name`` names a directory that holds a run.
    """
    root = Path(run_root)
    wanted = root / (name or default)
    held = run_files(wanted)
    if not held:
        return wanted, None
    if name is not None:
        raise FileExistsError(
            f"run directory {str(wanted)!r} already holds a run ({', '.join(held)}); "
            f"pass --resume {wanted} to continue it, or --name OTHER for a new run "
            "(nothing is deleted; remove the directory yourself to start over)"
        )
    suffix = 2
    while run_files(root / f"{default}-{suffix}"):
        suffix += 1
    fresh = f"{default}-{suffix}"
    if say:
        print(
            f"{wanted} holds an earlier run; this run writes {root / fresh} "
            f"(--resume {wanted} continues the earlier one)",
            file=sys.stderr,
        )
    return root / fresh, fresh


class RunLock:
    """An exclusive lock on a run (or dataset) directory, held while one process writes it.

    ``flock`` on the directory itself, so nothing is written into it: the kernel drops the
    lock when the process dies (SIGKILL included), so a crashed run never leaves a stale
    lock, and a second trainer (or recorder) on the same directory is refused instead of
    interleaving its metrics or chunks with the first one's.
    """

    def __init__(self, directory: Path) -> None:
        self.path = Path(directory)
        self._fd: int | None = None

    def __enter__(self) -> RunLock:
        try:
            fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY)
        except OSError as exc:
            raise RunDirError(f"cannot lock {str(self.path)!r}: {exc}") from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise RunDirError(
                f"directory {str(self.path)!r} is in use by another trainer or recorder (it "
                "holds the directory's lock); wait for it to end, or stop it, first"
            ) from None
        self._fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor releases the lock
            self._fd = None


def atomic_write(path: Path, write: Callable[[IO[bytes]], object]) -> None:
    """Write a file so that a crash leaves either the old file or the new one, never half.

    ``write`` receives a binary file object in the same directory; it is fsynced, given
    the umask's permissions and renamed over ``path`` (`identifier.checkpoint.write_atomically`).
    """
    write_atomically(path, write)
