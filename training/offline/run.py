"""`swarmgraph train-offline`: minibatch training of the identifier from recorded datasets.

Every update is :func:`training.core.step.train_step` (the same one online training uses) on
one minibatch of same-n windows. The minibatch order of epoch e is a pure function of
(seed, e) (:mod:`training.offline.plan`), so ``--resume`` recomputes the epoch in progress,
skips the batches already done and continues bit for bit as an uninterrupted run. Under
``torchrun --nproc_per_node N`` each process takes a disjoint shard of every minibatch and the
gradients are averaged (:mod:`training.core.distributed`); only rank 0 writes files.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from identifier import GraphIdentifier, metrics
from training.core import distributed as ddp
from training.core.checkpointing import (
    CHECKPOINT_NAME,
    Progress,
    load_training_state,
    save_training_state,
)
from training.core.config import to_dict
from training.core.dataset import BatchRef, Dataset, open_dataset
from training.core.heldout import WindowBatch, evaluate
from training.core.metrics_log import MetricsLog
from training.core.model import seeded_model
from training.core.provenance import provenance
from training.core.resume import resumed_config
from training.core.runtime import (
    Interrupted,
    RunLock,
    StopSignals,
    atomic_write,
    new_run_dir,
    prepare_run_dir,
)
from training.core.step import train_step
from training.offline.config import OfflineConfig, check_offline, check_offline_data
from training.offline.plan import epoch_plan, heldout_batches, heldout_split

__all__ = ["OfflineResult", "main", "summary", "train_offline"]


@dataclass
class OfflineResult:
    """What a finished offline run leaves behind (on every process)."""

    run_dir: Path
    step: int
    final_eval: dict[str, float]
    windows_per_s: float
    model: GraphIdentifier
    rank: int = 0
    history: list[dict] = field(default_factory=list)


def train_offline(cfg: OfflineConfig) -> OfflineResult:
    """Run offline training as configured; see the module docstring.

    Raises:
        ValueError: for a bad config value or an unreadable dataset.
    """
    world = ddp.init_world(cfg.device)
    try:
        with contextlib.ExitStack() as lock:  # the run directory's lock (rank 0), signals
            cfg, run_dir, data, split = _open(cfg, world, lock)
            run = _start(cfg, world, run_dir, data, split)
            result = run.loop(lock.enter_context(StopSignals()))
    except BaseException:
        ddp.close_world(world, failed=True)
        raise
    ddp.close_world(world)
    return result


def _open(
    cfg: OfflineConfig, world: ddp.World, lock: contextlib.ExitStack
) -> tuple[OfflineConfig, Path, list[Dataset], list[dict[int, set[int]]]]:
    """The run directory (rank 0 locks it and writes ``config.json``), datasets and split."""
    if cfg.resume is not None:
        run_dir = Path(cfg.resume)
        cfg = resumed_config(cfg, run_dir)
    else:
        run_dir, fresh = new_run_dir(cfg.run_root, cfg.name, cfg.run_name, say=world.is_main)
        if fresh is not None:
            cfg = dataclasses.replace(cfg, name=fresh)
    check_offline(cfg)
    cache = int(cfg.cache_mb * 2**20)
    data = [open_dataset(p, cache_bytes=cache) for p in cfg.datasets]
    check_offline_data(cfg, data)
    split = heldout_split(cfg, data)
    ddp.barrier(world)  # every process chose the run directory before rank 0 writes to it
    if world.is_main:
        prepare_run_dir(run_dir)
        lock.enter_context(RunLock(run_dir))  # one trainer per run directory
        text = json.dumps(to_dict(cfg), indent=2).encode()
        atomic_write(run_dir / "config.json", lambda f: f.write(text))
    ddp.barrier(world)
    return cfg, run_dir, data, split


def _start(
    cfg: OfflineConfig,
    world: ddp.World,
    run_dir: Path,
    data: list[Dataset],
    split: list[dict[int, set[int]]],
) -> _Run:
    """The seeded (or resumed) model on every process, rank 0's held-out set and log."""
    meta = provenance(seed=cfg.seed, data=data_description(cfg, data))  # before any work
    model = seeded_model(cfg.identifier, cfg.seed, device=world.device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    progress = Progress()
    if cfg.resume is not None and (run_dir / CHECKPOINT_NAME).is_file():
        progress, _, _ = load_training_state(run_dir, model, optimizer, config=cfg)
    ddp.broadcast_parameters(model, world)
    heldout = heldout_batches(cfg, data, split) if world.is_main else []
    log = (
        MetricsLog(run_dir / "metrics.jsonl", resume_step=progress.step) if world.is_main else None
    )
    plan_len = len(epoch_plan(cfg, data, split, 0, world.size))
    if plan_len == 0:
        raise ValueError(f"datasets {cfg.datasets!r} give no minibatch of >= {world.size} windows")
    logged = log.logged(progress.step, "eval") if log is not None else None
    run = _Run(cfg, world, run_dir, data, split, model, optimizer, progress, heldout, log)
    run.plan_len, run.last_eval = plan_len, logged or {}
    run.eval_step = progress.step if logged is not None else -1  # a finished run: no re-eval
    run.provenance = meta
    return run


@dataclass
class _Run:
    """One offline run's state between minibatches."""

    cfg: OfflineConfig
    world: ddp.World
    run_dir: Path
    data: list[Dataset]
    split: list[dict[int, set[int]]]
    model: GraphIdentifier
    optimizer: torch.optim.Optimizer
    progress: Progress
    heldout: list[WindowBatch]
    log: MetricsLog | None
    plan_len: int = 0
    last_eval: dict[str, float] = field(default_factory=dict)
    eval_step: int = -1
    provenance: dict[str, Any] = field(default_factory=dict)

    def loop(self, stop: StopSignals) -> OfflineResult:
        """Train to ``cfg.steps``; a SIGINT/SIGTERM checkpoints after the step in progress."""
        cfg, world, start_step = self.cfg, self.world, self.progress.step
        bar = tqdm(
            total=cfg.steps, initial=start_step, disable=not (cfg.progress and world.is_main)
        )
        started, windows = time.perf_counter(), 0
        plan: list[BatchRef] = []
        plan_epoch = -1
        try:
            while self.progress.step < cfg.steps:
                epoch, position = divmod(self.progress.step, self.plan_len)
                if epoch != plan_epoch:
                    plan, plan_epoch = (
                        epoch_plan(cfg, self.data, self.split, epoch, world.size),
                        epoch,
                    )
                loss, asked, total = self._update(plan[position], epoch, position, stop)
                windows += total
                bar.update(1)
                bar.set_postfix(loss=f"{loss:.3g}", epoch=epoch)
                self._periodic(asked, stop, bar)
            rate = windows / max(time.perf_counter() - started, 1e-9)
            if self.eval_step != self.progress.step:
                self.evaluate()
            if self.progress.step != start_step:
                self.save()
        finally:
            bar.close()
            if self.log is not None:
                self.log.close()
        history = self.log.rows if self.log is not None else []
        return OfflineResult(self.run_dir, self.progress.step, self.last_eval, rate, self.model,
                             world.rank, history)  # fmt: skip

    def _update(
        self, ref: BatchRef, epoch: int, position: int, stop: StopSignals
    ) -> tuple[float, float, int]:
        """One minibatch (this process's shard); returns (loss, stop asked, windows)."""
        world, total = self.world, len(ref.indices)
        mine = BatchRef(ref.dataset, ref.chunk, ref.indices[world.rank :: world.size])
        states_np, adj_np = self.data[ref.dataset].take(mine)
        states = torch.from_numpy(states_np).to(world.device)
        target = torch.from_numpy(adj_np).to(world.device)
        weight = len(mine.indices) / total
        hook = ddp.gradient_allreduce(self.model, weight, world) if world.size > 1 else None
        out = train_step(self.model, self.optimizer, states, target,
                         grad_clip=self.cfg.grad_clip, after_backward=hook)  # fmt: skip
        mae = float(metrics.mae(out.adj_hat, target).mean())
        asked = float(stop.requested is not None)  # every process stops after the same step
        loss, mae, asked = ddp.allreduce_sum([out.loss * weight, mae * weight, asked], world)
        self.progress = Progress(self.progress.step + 1, epoch, position + 1)
        if self.log is not None:
            row = {"loss": loss, "mae": mae, "n_robots": float(states.shape[1])}
            row["alpha"] = float(out.alpha.mean())
            row["solver_iterations"] = float(out.iterations.float().mean())
            self.log.write(self.progress.step, "train", row)
        return loss, asked, total

    def _periodic(self, asked: float, stop: StopSignals, bar: tqdm) -> None:
        """Evaluate and checkpoint when due; after a signal, checkpoint and stop."""
        step, cfg = self.progress.step, self.cfg
        if cfg.eval_every and step % cfg.eval_every == 0:
            self.evaluate()
        if cfg.checkpoint_every and step % cfg.checkpoint_every == 0:
            self.save()
        if asked:
            self.save()
            bar.close()
            raise Interrupted(stop.requested or signal.SIGTERM, step, self.run_dir)

    def save(self) -> None:
        """Checkpoint (rank 0), after the rows it covers are on disk."""
        if self.log is not None:
            self.log.sync()
        if self.world.is_main:
            save_training_state(self.run_dir, self.model, self.optimizer, self.progress,
                                config=to_dict(self.cfg), solver_state=None,
                                provenance=self.provenance)  # fmt: skip

    def evaluate(self) -> None:
        """Held-out metrics (rank 0), logged."""
        if self.world.is_main and self.heldout and self.log is not None:
            self.last_eval = evaluate(self.model, self.heldout, threshold=self.cfg.threshold)
            self.log.write(self.progress.step, "eval", self.last_eval)
        self.eval_step = self.progress.step


def data_description(cfg: OfflineConfig, data: list[Dataset]) -> str:
    """The training data in words, generated from the datasets (checkpoint provenance)."""
    parts = []
    for path, ds in zip(cfg.datasets, data, strict=True):
        counts: dict[int, int] = {}
        for chunk in ds.chunks:
            counts[chunk.n_robots] = counts.get(chunk.n_robots, 0) + chunk.n_windows
        per_n = ", ".join(f"n={n}: {c}" for n, c in sorted(counts.items()))
        source, seed = ds.metadata.get("source", "?"), ds.metadata.get("seed", "?")
        parts.append(f"{path} ({source}, seed {seed}, {len(ds)} windows of d = "
                     f"{ds.window_length}; {per_n})")  # fmt: skip
    held = cfg.heldout or f"{cfg.heldout_fraction:g} of every chunk"
    return (f"recorded datasets {'; '.join(parts)}; held out: {held}; minibatches of "
            f"{cfg.batch_size} same-n windows")  # fmt: skip


def summary(result: OfflineResult) -> str:
    """The lines `swarmgraph train-offline` prints when it ends."""
    lines = [
        f"run directory: {result.run_dir}",
        f"updates: {result.step} ({result.windows_per_s:.1f} windows/s)",
    ]
    if result.final_eval:
        ev = result.final_eval
        keys = ("f1", "f1_at_k", "auroc", "mae", "l1_sum", "l1_sum_empty")
        lines.append("held-out: " + ", ".join(f"{k}={ev[k]:.4g}" for k in keys if k in ev))
    return "\n".join(lines)


def main(cfg: OfflineConfig) -> str:
    """`swarmgraph train-offline`: run; the lines to print (none on ranks other than 0)."""
    result = train_offline(cfg)
    return summary(result) if result.rank == 0 else ""
