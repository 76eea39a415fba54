"""`swarmgraph train`: identify the interaction graph online, against a live env, into Rerun.

:func:`train_online` opens (or resumes) the run directory, builds the seeded model, the
held-out set and the Rerun logger, and runs the :class:`training.online.loop.TrainingLoop`.
Every random draw is a pure function of (seed, episode index), so ``--resume`` continues
exactly as an uninterrupted run would.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from training.core.checkpointing import CHECKPOINT_NAME, Progress, load_training_state
from training.core.config import to_dict
from training.core.metrics_log import MetricsLog
from training.core.model import parameter_average, seeded_model
from training.core.provenance import provenance
from training.core.resume import resumed_config
from training.core.runtime import (
    RunLock,
    atomic_write,
    new_run_dir,
    prepare_run_dir,
    resolve_device,
)
from training.online.config import OnlineConfig, check_online
from training.online.heldout import build_heldout
from training.online.loop import Model, TrainingLoop, data_description

__all__ = ["TrainResult", "main", "summary", "train_online"]


@dataclass
class TrainResult:
    """What a finished run leaves behind.

    Attributes:
        run_dir: the run directory.
        step: updates done.
        final_eval: the last held-out metrics.
        recording: the ``.rrd`` file written (None for other sinks).
        history: every metrics row of the run.
        seconds: wall time of the training loop (every update and checkpoint) without its
            held-out evaluations (``loop``) and of the evaluations (``eval``); ``loop_cpu`` and
            ``eval_cpu`` the same in process CPU time.
    """

    run_dir: Path
    step: int
    final_eval: dict[str, float]
    recording: Path | None
    history: list[dict] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)


def _open_logger(cfg: OnlineConfig, run_dir: Path, start_step: int) -> Any:
    from training.viewer import RerunLogger

    spec = cfg.rerun
    if spec == "save" and start_step > 0:  # keep the first part of a resumed run's recording
        spec = f"save:{run_dir / f'recording-from-{start_step}.rrd'}"
    return RerunLogger.from_spec(
        spec,
        run_dir=run_dir,
        recording_id=cfg.run_name,
        edge_threshold=cfg.evaluation.threshold,
    )


def train_online(cfg: OnlineConfig, *, logger: Any = None) -> TrainResult:
    """Run online training as configured; see the module docstring.

    Args:
        cfg: the run configuration.
        logger: an injected `training.viewer.RerunLogger` (tests); by default one is opened
            from ``cfg.rerun``.
    """
    check_online(cfg)
    device = resolve_device(cfg.device)
    if cfg.resume is not None:
        run_dir = Path(cfg.resume)
    else:
        run_dir, fresh = new_run_dir(cfg.run_root, cfg.name, cfg.run_name)
        if fresh is not None:
            cfg = dataclasses.replace(cfg, name=fresh)
    prepare_run_dir(run_dir)
    with RunLock(run_dir):  # one trainer per run directory
        if cfg.resume is not None:
            cfg = resumed_config(cfg, run_dir)
            check_online(cfg)
        return _train(cfg, run_dir, device, logger)


def _restore(cfg: OnlineConfig, run_dir: Path, model: Model) -> tuple[Progress, Any]:
    """The loop's starting point: step 0, or the run's checkpoint (and warm start) on resume."""
    if cfg.resume is not None and (run_dir / CHECKPOINT_NAME).is_file():
        progress, solver_state, _ = load_training_state(
            run_dir, model.net, model.optimizer, model.average, config=cfg
        )
        return progress, solver_state
    if cfg.resume is not None:
        print(f"{run_dir}: no checkpoint yet; the run restarts from step 0", file=sys.stderr)
    return Progress(), None


def _train(cfg: OnlineConfig, run_dir: Path, device: torch.device, logger: Any) -> TrainResult:
    # Provenance first: the commit and command that this process's code came from.
    meta = provenance(seed=cfg.seed, data=data_description(cfg))
    net = seeded_model(cfg.identifier, cfg.seed, device=device)
    # fused: one kernel for the whole Adam step over all parameters (CPU's default is a Python
    # loop of seven tensor ops per parameter, 29 parameters); the same update up to rounding
    # (about 1e-7 relative per step, tests/test_update_parts.py).
    optimizer = torch.optim.Adam(net.parameters(), lr=cfg.lr, fused=True)
    model = Model(net, optimizer, parameter_average(net) if cfg.ema_decay > 0 else None)
    progress, solver_state = _restore(cfg, run_dir, model)
    text = json.dumps(to_dict(cfg), indent=2).encode()
    atomic_write(run_dir / "config.json", lambda f: f.write(text))
    log = MetricsLog(run_dir / "metrics.jsonl", resume_step=progress.step)
    heldout = build_heldout(cfg.env, cfg.evaluation, seed=cfg.seed, length=cfg.window,
                            target=cfg.target, max_cycles=cfg.episodes.max_cycles)  # fmt: skip
    own_logger = logger is None
    logger = logger if logger is not None else _open_logger(cfg, run_dir, progress.step)
    logger.log_config(to_dict(cfg))
    loop = TrainingLoop(cfg, model, heldout, logger, log, run_dir, progress, solver_state,
                        provenance=meta)  # fmt: skip
    logged = log.logged(progress.step, "eval")  # resuming a finished run: its last eval row
    if logged is not None:
        loop.last_eval = {**logged, "step": progress.step}
    try:
        loop.run()
    finally:
        if own_logger:
            logger.close()
        log.close()
    recording = getattr(logger, "path", None)
    return TrainResult(run_dir, loop.progress.step, loop.last_eval, recording, log.rows,
                       loop.seconds)  # fmt: skip


def summary(result: TrainResult) -> str:
    """The lines `swarmgraph train` prints when it ends."""
    ev = result.final_eval
    lines = [
        f"run directory: {result.run_dir}",
        f"updates: {result.step}",
        "held-out: "
        + ", ".join(
            f"{k}={ev[k]:.4g}" for k in ("f1", "f1_at_k", "auroc", "mae", "l1_sum", "l1_sum_empty")
        ),
    ]
    if result.recording is not None:
        lines.append(f"open the recording: .venv/bin/rerun {result.recording}")
    return "\n".join(lines)


def main(cfg: OnlineConfig) -> str:
    """`swarmgraph train`: run and return the lines to print."""
    return summary(train_online(cfg))
