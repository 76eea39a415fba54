"""The `swarmgraph` console script: one entry point, one subcommand per job.

argv is parsed here and nowhere else; library code takes config objects.
"""

from __future__ import annotations

import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import Any

import torch
import tyro

from .config import EvaluateConfig, MonitorConfig, OfflineConfig, OnlineConfig, RecordConfig
from .motion_train import MotionTrainConfig
from .runtime import Interrupted, RunDirError, raise_interrupt

SUBCOMMANDS: dict[str, Callable[..., Any]] = {
    "train": OnlineConfig,
    "record": RecordConfig,
    "train-offline": OfflineConfig,
    "train-motion": MotionTrainConfig,
    "evaluate": EvaluateConfig,
    "monitor": MonitorConfig,
}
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
    checkpoints at the interrupt; see `training.runtime.Interrupted`).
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


def _run(cfg: object) -> None:
    if isinstance(cfg, OnlineConfig):
        from .online import summary, train_online

        print(summary(train_online(cfg)))
        return
    if isinstance(cfg, RecordConfig):
        from .record import record
        from .record import summary as record_summary

        print(record_summary(record(cfg)))
        return
    if isinstance(cfg, OfflineConfig):
        from .offline import summary as offline_summary
        from .offline import train_offline

        result = train_offline(cfg)
        if result.rank == 0:
            print(offline_summary(result))
        return
    if isinstance(cfg, MotionTrainConfig):
        from .motion_train import summary as motion_summary
        from .motion_train import train_motion

        train_motion(cfg)
        print(motion_summary(cfg))
        return
    if isinstance(cfg, EvaluateConfig):
        from .evaluate import run as run_evaluate
        from .evaluate import summary as evaluate_summary

        print(evaluate_summary(run_evaluate(cfg), cfg))
        return
    if isinstance(cfg, MonitorConfig):
        from .monitor_run import main as run_monitor_cli

        print(run_monitor_cli(cfg))
        return
    raise AssertionError(f"no runner for {type(cfg).__name__}")  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    main()
