"""`swarmgraph train-offline`: minibatch training of the identifier from recorded datasets.

Every update is `training.step.train_step` (the same one online training uses) on one
minibatch of same-n windows. The minibatch order of epoch e is a pure function of
(seed, e), so ``--resume`` recomputes the epoch in progress, skips the batches already
done and continues bit for bit as an uninterrupted run. Under ``torchrun
--nproc_per_node N`` each process takes a disjoint shard of every minibatch and the
gradients are averaged (`training.distributed`); only rank 0 writes files.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from identifier import GraphIdentifier, metrics

from . import distributed as ddp
from .checkpointing import CHECKPOINT_NAME, Progress, load_training_state, save_training_state
from .config import OfflineConfig, to_dict
from .dataset import BatchRef, Dataset, open_dataset
from .heldout import WindowBatch, evaluate
from .metrics_log import MetricsLog
from .resume import resumed_config
from .runtime import (
    Interrupted,
    RunLock,
    StopSignals,
    atomic_write,
    model_generator,
    new_run_dir,
    prepare_run_dir,
)
from .step import train_step
from .validation import check_offline, check_offline_data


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


def parameter_digest(model: torch.nn.Module) -> str:
    """SHA-256 of every parameter's bytes, in ``state_dict`` order (replica comparison)."""
    h = hashlib.sha256()
    for name, tensor in model.state_dict().items():
        h.update(name.encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()


def heldout_split(cfg: OfflineConfig, data: list[Dataset]) -> list[dict[int, set[int]]]:
    """Per dataset, chunk -> held-out window indices (empty when ``heldout`` is given)."""
    split: list[dict[int, set[int]]] = []
    for di, ds in enumerate(data):
        chosen: dict[int, set[int]] = {}
        if cfg.heldout is None and cfg.heldout_fraction > 0:
            for ci, info in enumerate(ds.chunks):
                rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 4, di, ci]))
                k = round(cfg.heldout_fraction * info.n_windows)
                chosen[ci] = {int(i) for i in rng.permutation(info.n_windows)[:k]}
        split.append(chosen)
    return split


def heldout_batches(
    cfg: OfflineConfig, data: list[Dataset], split: list[dict[int, set[int]]]
) -> list[WindowBatch]:
    """The held-out windows, at most ``heldout_max_windows``, one `WindowBatch` per n."""
    sources: list[tuple[Dataset, dict[int, set[int]] | None]]
    if cfg.heldout is not None:
        sources = [(open_dataset(cfg.heldout), None)]
    else:
        sources = list(zip(data, split, strict=True))
    by_n: dict[int, tuple[list[np.ndarray], list[np.ndarray]]] = {}
    left = cfg.heldout_max_windows
    for ds, chosen in sources:
        for ci, info in enumerate(ds.chunks):
            idx = list(range(info.n_windows)) if chosen is None else sorted(chosen.get(ci, ()))
            idx = idx[:left]
            if not idx:
                continue
            states, adj = ds.take(BatchRef(0, ci, tuple(idx)))
            group = by_n.setdefault(info.n_robots, ([], []))
            group[0].append(states)
            group[1].append(adj)
            left -= len(idx)
    return [
        WindowBatch(torch.from_numpy(np.concatenate(s)), torch.from_numpy(np.concatenate(a)))
        for _, (s, a) in sorted(by_n.items())
    ]


def epoch_plan(
    cfg: OfflineConfig,
    data: list[Dataset],
    split: list[dict[int, set[int]]],
    epoch: int,
    world_size: int,
) -> list[BatchRef]:
    """The minibatches of ``epoch`` in order: a pure function of (seed, epoch, data).

    Minibatches smaller than the number of processes are dropped, so every process
    gets at least one window of every step.
    """
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 3, epoch]))
    refs: list[BatchRef] = []
    for di, ds in enumerate(data):
        refs += ds.plan(cfg.batch_size, rng, dataset=di, exclude=split[di])
    order = rng.permutation(len(refs))
    return [refs[i] for i in order if len(refs[i].indices) >= world_size]


def _build_model(cfg: OfflineConfig, device: torch.device) -> GraphIdentifier:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(model_generator(cfg.seed).initial_seed()))
        model = GraphIdentifier(cfg.identifier)
    return model.to(device)


def train_offline(cfg: OfflineConfig) -> OfflineResult:
    """Run offline training as configured; see the module docstring.

    Raises:
        ValueError: for a bad config value or an unreadable dataset.
    """
    world = ddp.init_world(cfg.device)
    try:
        result = _train(cfg, world)
    except BaseException:
        ddp.close_world(world, failed=True)
        raise
    ddp.close_world(world)
    return result


def _train(cfg: OfflineConfig, world: ddp.World) -> OfflineResult:
    with contextlib.ExitStack() as lock:  # the run directory's lock (rank 0), signal handlers
        return _train_locked(cfg, world, lock)


def _train_locked(
    cfg: OfflineConfig, world: ddp.World, lock: contextlib.ExitStack
) -> OfflineResult:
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

    model = _build_model(cfg, world.device)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    progress = Progress()
    if cfg.resume is not None and (run_dir / CHECKPOINT_NAME).is_file():
        progress, _, _ = load_training_state(run_dir, model, optimizer, config=cfg)
    ddp.broadcast_parameters(model, world)
    heldout = heldout_batches(cfg, data, split) if world.is_main else []
    log = None
    if world.is_main:
        log = MetricsLog(run_dir / "metrics.jsonl", resume_step=progress.step)
    plan_len = len(epoch_plan(cfg, data, split, 0, world.size))
    if plan_len == 0:
        raise ValueError(f"datasets {cfg.datasets!r} give no minibatch of >= {world.size} windows")

    def save() -> None:
        if log is not None:
            log.sync()  # the rows the checkpoint covers are on disk before it is
        if world.is_main:
            save_training_state(
                run_dir, model, optimizer, progress, config=to_dict(cfg), solver_state=None
            )

    logged = log.logged(progress.step, "eval") if log is not None else None
    last_eval: dict[str, float] = logged or {}
    eval_step = progress.step if logged is not None else -1  # a finished run is not re-evaluated
    start_step = progress.step

    def run_eval() -> None:
        nonlocal last_eval, eval_step
        if world.is_main and heldout and log is not None:
            last_eval = evaluate(model, heldout, threshold=cfg.threshold)
            log.write(progress.step, "eval", last_eval)
        eval_step = progress.step

    bar = tqdm(total=cfg.steps, initial=progress.step, disable=not (cfg.progress and world.is_main))
    started, windows = time.perf_counter(), 0
    plan, plan_epoch = [], -1
    stop = lock.enter_context(StopSignals())  # SIGINT/SIGTERM: checkpoint after this step
    try:
        while progress.step < cfg.steps:
            epoch, position = divmod(progress.step, plan_len)
            if epoch != plan_epoch:
                plan, plan_epoch = epoch_plan(cfg, data, split, epoch, world.size), epoch
            ref = plan[position]
            total = len(ref.indices)
            mine = BatchRef(ref.dataset, ref.chunk, ref.indices[world.rank :: world.size])
            states_np, adj_np = data[ref.dataset].take(mine)
            states = torch.from_numpy(states_np).to(world.device)
            target = torch.from_numpy(adj_np).to(world.device)
            weight = len(mine.indices) / total
            hook = ddp.gradient_allreduce(model, weight, world) if world.size > 1 else None
            out = train_step(
                model, optimizer, states, target, grad_clip=cfg.grad_clip, after_backward=hook
            )
            mae = float(metrics.mae(out.adj_hat, target).mean())
            asked = float(stop.requested is not None)  # every process stops after the same step
            loss, mae, asked = ddp.allreduce_sum([out.loss * weight, mae * weight, asked], world)
            progress = Progress(progress.step + 1, epoch, position + 1)
            windows += total
            if log is not None:
                row = {"loss": loss, "mae": mae, "n_robots": float(states.shape[1])}
                row["alpha"] = float(out.alpha.mean())
                row["solver_iterations"] = float(out.iterations.float().mean())
                log.write(progress.step, "train", row)
            bar.update(1)
            bar.set_postfix(loss=f"{loss:.3g}", epoch=epoch)
            if cfg.eval_every and progress.step % cfg.eval_every == 0:
                run_eval()
            if cfg.checkpoint_every and progress.step % cfg.checkpoint_every == 0:
                save()
            if asked:
                save()
                bar.close()
                raise Interrupted(stop.requested or signal.SIGTERM, progress.step, run_dir)
        rate = windows / max(time.perf_counter() - started, 1e-9)
        if eval_step != progress.step:
            run_eval()
        if progress.step != start_step:
            save()
    finally:
        bar.close()
        if log is not None:
            log.close()
    history = log.rows if log is not None else []
    return OfflineResult(run_dir, progress.step, last_eval, rate, model, world.rank, history)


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


def main(args: Sequence[str] | None = None) -> None:
    """``python -m training.offline``: parse an `OfflineConfig` and train."""
    import tyro

    torch.set_num_threads(1)
    cfg = tyro.cli(OfflineConfig, args=args, description=__doc__)
    result = train_offline(cfg)
    if result.rank == 0:
        print(summary(result))


if __name__ == "__main__":  # pragma: no cover
    main()


__all__ = ["OfflineResult", "parameter_digest", "summary", "train_offline"]
