"""`swarmgraph train-motion`: train the motion-aware identifier on the seeded training mix.

Windows come from :class:`training.motion.mixture.WindowMixture` (physical formation, flocking
with persistent link outages, the paper's Gaussian sampler); every update is one batch of one
source through :func:`training.core.step.train_step` with the relative paper loss (each graph's
loss divided by its edge count, so every graph counts alike) plus the pair-logit ranking term.
The checkpoint (atomic, every ``checkpoint_every`` updates and at the end) carries the run's
provenance: seed, command line, commit and a description of the data, all written by this code.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from identifier import GraphIdentifier
from identifier.checkpoint import save_checkpoint
from identifier.motion_encoder import MotionEncoder
from training.core.model import seeded_model
from training.core.provenance import provenance
from training.core.runtime import atomic_write
from training.core.step import StepOutput, train_step
from training.motion.config import MotionTrainConfig, check_motion
from training.motion.mixture import MixtureConfig, WindowMixture

__all__ = [
    "data_description",
    "failed_update_path",
    "main",
    "replay_failed_update",
    "summary",
    "train_motion",
    "warm_start",
]


def data_description(cfg: MixtureConfig) -> str:
    """The training mix in words, generated from its config."""
    w = np.asarray(cfg.weights, dtype=float)
    w = w / w.sum()
    return (
        f"{w[0]:.0%} physical formation (FormationEnv, n in {list(cfg.physical_robots)}, "
        f"{cfg.physical_episodes} pooled episodes per n of {cfg.physical_steps} steps, "
        f"p {cfg.physical_p}, k_p {cfg.physical_stiffness}, k_d {cfg.physical_damping}, "
        f"noise {cfg.physical_noise} m/s², windows {cfg.physical_window} steps at strides "
        f"{list(cfg.physical_strides)}, formation errors); "
        f"{w[1]:.0%} noise-free formation transients (FormationEnv from the spawn onto the "
        f"slots, n in {list(cfg.transient_robots)}, {cfg.transient_episodes} pooled episodes "
        f"per n of {cfg.transient_steps} steps, stiffness {cfg.transient_stiffness}, damping "
        f"{cfg.transient_damping}, windows {cfg.transient_window} frames at strides "
        f"{list(cfg.transient_strides)}, formation errors); "
        f"{w[2]:.0%} flocking with persistent outages (FlockingEnv, n in "
        f"{list(cfg.flocking_robots)}, {cfg.flocking_episodes} pooled episodes per n, "
        f"{cfg.flocking_outages} of the pairs down, windows {cfg.flocking_window} frames at "
        f"strides {list(cfg.flocking_strides)}); "
        f"{w[3]:.0%} Gaussian sampler (n {cfg.gaussian_robots}, p {cfg.gaussian_p}, "
        f"{cfg.gaussian_samples} samples, σ = {cfg.gaussian_sigma}); pools refreshed one "
        f"episode per source every {cfg.refresh_every} updates"
    )


@torch.no_grad()
def warm_start(model: GraphIdentifier, mixture: WindowMixture, batches: int, size: int) -> float:
    """Fit the pair network's read-out on the pairs of ``batches`` batches of the mix (every
    pair i < j, the target weight as a soft label); returns the fitted cross-entropy."""
    encoder = model.encoder
    if not isinstance(encoder, MotionEncoder):
        raise ValueError("warm_start needs a motion-aware identifier")
    feats, labels, offsets = [], [], []
    for _ in range(batches):
        _, states, target = mixture.sample(size)
        raw = torch.from_numpy(states)  # float64: the fixed statistics see it as evaluation does
        f = encoder.features(raw.float(), exact=raw)
        n = f.shape[1]
        i, j = torch.triu_indices(n, n, 1)
        feats.append(f[:, i, j].reshape(-1, f.shape[-1]))
        offsets.append(encoder.prior(f)[:, i, j].reshape(-1))
        labels.append(torch.from_numpy(target).float()[:, i, j].reshape(-1).clamp(0.0, 1.0))
    return encoder.pairs.fit_linear_readout(
        torch.cat(feats), torch.cat(labels), offset=torch.cat(offsets)
    )


def _save(model: GraphIdentifier, cfg: MotionTrainConfig, step: int, meta: dict) -> None:
    config = json.loads(json.dumps(dataclasses.asdict(cfg), default=str))
    save_checkpoint(cfg.out, model, **meta, steps_done=step, train_config=config)


def failed_update_path(cfg: MotionTrainConfig) -> Path:
    """Where an update that raised leaves what replays it: ``<out>.failed_update.pt``."""
    return Path(f"{cfg.out}.failed_update.pt")


def _save_failure(
    cfg: MotionTrainConfig,
    model: GraphIdentifier,
    optimizer: torch.optim.Optimizer,
    update: int,
    source: str,
    batch: tuple[np.ndarray, np.ndarray],
) -> Path:
    """Write, atomically, the batch, the weights and the optimiser state an update failed on."""
    path = failed_update_path(cfg)
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "update": update, "source": source,
        "states": torch.from_numpy(batch[0]), "target": torch.from_numpy(batch[1]),
        "model": model.state_dict(), "optimizer": optimizer.state_dict(),
    }  # fmt: skip
    atomic_write(path, lambda f: torch.save(record, f))
    return path


def _update(
    model: GraphIdentifier,
    optimizer: torch.optim.Optimizer,
    cfg: MotionTrainConfig,
    step: int,
    source: str,
    batch: tuple[np.ndarray, np.ndarray],
    saved: int,
) -> float:
    """One update on the (B, n, d, s) states and (B, n, n) target of ``batch``; its loss.

    If it raises, the batch, the weights and the optimiser state it started from (a raising
    update applies nothing) go to :func:`failed_update_path`, so the failure replays exactly;
    the error names the update, the source, the shape, that file and the last checkpoint
    (``saved``: its update, 0 for none yet). ValueError and FloatingPointError are raised
    again with that text (the CLI prints their message); any other error gets it as a note.
    """
    states = batch[0]
    try:
        out = _batch_step(model, optimizer, cfg, batch)
    except Exception as err:
        path = _save_failure(cfg, model, optimizer, step + 1, source, batch)
        last = f"the checkpoint of update {saved} is {cfg.out}" if saved else "no checkpoint yet"
        text = (
            f"update {step + 1} failed on a {source} batch of shape {tuple(states.shape)} "
            f"(batch, weights and optimiser state saved to {path}, replayed by "
            f"training.motion.run.replay_failed_update; {last}): {err}"
        )
        if type(err) in (ValueError, FloatingPointError):
            raise type(err)(text) from err
        err.add_note(text)
        raise
    return out.loss


def replay_failed_update(cfg: MotionTrainConfig) -> float:
    """Run the update saved in :func:`failed_update_path` again, from the weights, Adam state
    and batch it failed on (e.g. under ``torch.autograd.set_detect_anomaly(True)``, to find the
    operation); returns its loss if it passes now, and raises what it raised otherwise."""
    record = torch.load(failed_update_path(cfg), weights_only=True)
    model = GraphIdentifier(cfg.identifier)
    model.load_state_dict(record["model"])
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    optimizer.load_state_dict(record["optimizer"])  # the update's own learning rate with it
    batch = (record["states"].numpy(), record["target"].numpy())
    out = _batch_step(model, optimizer, cfg, batch)
    return out.loss


def _batch_step(
    model: GraphIdentifier,
    optimizer: torch.optim.Optimizer,
    cfg: MotionTrainConfig,
    batch: tuple[np.ndarray, np.ndarray],
) -> StepOutput:
    """:func:`training.core.step.train_step` on one batch, each graph's loss over its edges."""
    x, y = torch.from_numpy(batch[0]), torch.from_numpy(batch[1]).float()
    edges = (y > 0).sum(dim=(1, 2)) / 2
    return train_step(
        model, optimizer, x, y, grad_clip=cfg.grad_clip,
        item_weights=1.0 / edges.clamp_min(1.0), aux_weight=cfg.aux_weight,
        output_weight=cfg.output_weight,
    )  # fmt: skip


def train_motion(cfg: MotionTrainConfig) -> GraphIdentifier:
    """Train as configured, write ``cfg.out`` and return the model."""
    check_motion(cfg)
    # Provenance first: the commit and command that this process's code came from.
    meta = provenance(seed=cfg.seed, data=data_description(cfg.mixture))
    model = seeded_model(cfg.identifier, cfg.seed, init=cfg.init)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    mixture = WindowMixture(
        cfg.mixture, np.random.default_rng(np.random.SeedSequence([cfg.seed, 9]))
    )
    if cfg.warm_batches and cfg.init is None:
        warm_start(model, mixture, cfg.warm_batches, cfg.batch_size)
    log_path = Path(f"{cfg.out}.log.jsonl")
    log_path.parent.mkdir(parents=True, exist_ok=True)
    failed_update_path(cfg).unlink(missing_ok=True)  # an earlier run's, like its log
    saved = 0
    history: dict[str, list[float]] = {}
    start = time.perf_counter()
    with log_path.open("w") as log, tqdm(total=cfg.steps, disable=not cfg.progress) as bar:
        for step in range(cfg.steps):
            for group in optimizer.param_groups:
                group["lr"] = cfg.lr_at(step)
            source, states, target = mixture.sample(cfg.batch_size)
            # float64 positions: the model casts them for its learned parts and keeps them for
            # its fixed statistics, exactly as at evaluation
            loss = _update(model, optimizer, cfg, step, source, (states, target), saved)
            history.setdefault(source, []).append(loss)
            bar.update(1)
            if (step + 1) % cfg.log_every == 0:
                row = {k: float(np.mean(v[-cfg.log_every :])) for k, v in history.items()}
                row.update(step=step + 1, seconds=time.perf_counter() - start)
                log.write(json.dumps(row) + "\n")
                log.flush()
                bar.set_postfix({k: f"{v:.3g}" for k, v in row.items() if k in history})
            if (step + 1) % cfg.checkpoint_every == 0:
                _save(model, cfg, step + 1, meta)
                saved = step + 1
    _save(model, cfg, cfg.steps, meta)
    return model.eval()


def summary(cfg: MotionTrainConfig) -> str:
    """The lines `swarmgraph train-motion` prints when it ends."""
    return f"checkpoint: {cfg.out}\ntraining log: {cfg.out}.log.jsonl"


def main(cfg: MotionTrainConfig) -> str:
    """`swarmgraph train-motion`: train; the lines to print."""
    train_motion(cfg)
    return summary(cfg)
