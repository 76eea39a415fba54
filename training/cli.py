"""The `swarmgraph` console script: the table of jobs, one subcommand each (:data:`JOBS`).

argv is parsed here and nowhere else; library code takes config objects. A job starts in its
``training/<job>/run.py`` (``main(cfg) -> str``), beside its ``config.py``.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import torch
import tyro

from training.core.runtime import Interrupted, RunDirError, raise_interrupt
from training.evaluation.config import EvaluateConfig
from training.gaussian.config import GaussianTrainConfig
from training.monitor.config import MonitorConfig
from training.motion.config import MotionTrainConfig
from training.offline.config import OfflineConfig
from training.online.config import OnlineConfig
from training.record.config import RecordConfig

__all__ = ["JOBS", "SUBCOMMANDS", "Job", "entry", "main", "parse"]


@dataclass(frozen=True)
class Job:
    """One ``swarmgraph`` subcommand: its config (every field a flag) and where it starts.

    Attributes:
        config: the job's frozen config dataclass (``training/<job>/config.py``).
        run: ``"module:function"`` taking the parsed config and returning the lines to print
            (``training/<job>/run.py``; imported only when the job runs).
    """

    config: type
    run: str

    def start(self, cfg: object) -> str:
        """Import the runner and run ``cfg``; the lines to print."""
        module, _, name = self.run.partition(":")
        return str(getattr(importlib.import_module(module), name)(cfg))


JOBS: dict[str, Job] = {
    "train": Job(OnlineConfig, "training.online.run:main"),
    "record": Job(RecordConfig, "training.record.run:main"),
    "train-offline": Job(OfflineConfig, "training.offline.run:main"),
    "train-gaussian": Job(GaussianTrainConfig, "training.gaussian.run:main"),
    "train-motion": Job(MotionTrainConfig, "training.motion.run:main"),
    "evaluate": Job(EvaluateConfig, "training.evaluation.run:main"),
    "monitor": Job(MonitorConfig, "training.monitor.run:main"),
}
"""Every job of the project, by subcommand name: where each one starts."""

SUBCOMMANDS: dict[str, Callable[..., Any]] = {name: job.config for name, job in JOBS.items()}
"""Subcommand name -> its frozen config dataclass (each field is a flag)."""


def parse(args: Sequence[str] | None = None) -> object:
    """Parse ``args`` (default: sys.argv) into one subcommand's config object."""
    return tyro.extras.subcommand_cli_from_dict(
        SUBCOMMANDS,
        prog="swarmgraph",
        description="Identify the interaction graph of a robot team from its trajectories.",
        args=args,
    )


def main(args: Sequence[str] | None = None) -> None:
    """Parse the command line and run the chosen job.

    A refused input ends in one line on stderr and exit status 2 (``SWARMGRAPH_TRACEBACK=1``
    shows the traceback); SIGINT or SIGTERM in one line and status 130 or 143 (training
    checkpoints at the interrupt; see `training.core.runtime.Interrupted`).
    """
    cfg = parse(args)
    torch.set_num_threads(1)  # small models: one thread is much faster on 2 cores
    signal.signal(signal.SIGTERM, raise_interrupt)
    try:
        _run(cfg)
    except Interrupted as exc:
        print(f"swarmgraph: interrupted by {exc}", file=sys.stderr)
        sys.exit(128 + exc.signum)
    except KeyboardInterrupt as exc:  # Ctrl-C outside the training loop, or a second one
        signum = getattr(exc, "signum", signal.SIGINT)
        name = signal.Signals(signum).name
        print(
            f"swarmgraph: interrupted by {name} (nothing saved at the interrupt)", file=sys.stderr
        )
        sys.exit(128 + signum)
    except (ValueError, OSError, RunDirError) as exc:
        if os.environ.get("SWARMGRAPH_TRACEBACK"):
            raise
        print(f"swarmgraph: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except FloatingPointError as exc:  # a diverged run: deterministic, so a resume repeats it
        if os.environ.get("SWARMGRAPH_TRACEBACK"):
            raise
        print(
            f"swarmgraph: stopped: {exc}; the last checkpoint stands, but a resume repeats "
            "the same updates: lower --lr or change --seed for a new run",
            file=sys.stderr,
        )
        sys.exit(1)


def entry() -> None:
    """The ``swarmgraph`` console script and ``python -m training.cli``: :func:`main`, then
    the exit. If a Rerun stream could not be closed (a ``connect`` viewer that stopped
    answering), Rerun's own shutdown would wait for it forever: the process then ends with
    ``os._exit`` and the same status, after flushing stdout and stderr (every file of the run
    is closed by then; checkpoints are written atomically)."""
    code = 1
    try:
        main()
        code = 0
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        raise
    except BaseException:
        if _streams_stuck():
            traceback.print_exc()
        raise
    finally:
        if _streams_stuck():
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)


def _streams_stuck() -> bool:
    """:func:`training.viewer.sinks.streams_stuck`, without importing Rerun for it: a process
    that never opened a stream has none stuck."""
    sinks = sys.modules.get("training.viewer.sinks")
    return sinks is not None and bool(sinks.streams_stuck())


def _run(cfg: object) -> None:
    job = next((j for j in JOBS.values() if type(cfg) is j.config), None)
    if job is None:  # pragma: no cover
        raise AssertionError(f"no job for {type(cfg).__name__}")
    text = job.start(cfg)
    if text:  # train-offline prints on rank 0 only
        print(text)


if __name__ == "__main__":  # pragma: no cover
    entry()
