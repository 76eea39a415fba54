"""`swarmgraph train-motion`: train the motion-aware identifier on the seeded training mix.

Windows come from :class:`training.mixture.WindowMixture` (physical formation, flocking with
persistent link outages, the paper's Gaussian sampler); every update is one batch of one source
through :func:`training.step.train_step` with the relative paper loss (each graph's loss divided
by its edge count, so every graph counts alike) plus the pair-logit ranking term. The checkpoint
(atomic, every ``checkpoint_every`` updates and at the end) carries the run's provenance:
seed, command line, commit and a description of the data, all written by this code.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import save_checkpoint
from identifier.motion_encoder import MotionEncoder

from .mixture import MixtureConfig, WindowMixture
from .provenance import provenance
from .runtime import model_generator
from .step import train_step

__all__ = ["MotionTrainConfig", "data_description", "summary", "train_motion"]


@dataclass(frozen=True)
class MotionTrainConfig:
    """`swarmgraph train-motion`: the motion-aware identifier on the training mix."""

    steps: int = 3000
    """Optimiser updates (one batch each)."""
    batch_size: int = 4
    """Windows per update (one source, one robot count and one length per batch)."""
    lr: float = 3e-3
    """Adam learning rate."""
    lr_final_fraction: float = 0.1
    """Cosine-decay the learning rate to this fraction of ``lr`` by the last update."""
    grad_clip: float = 10.0
    """Global gradient-norm clip (0 disables)."""
    aux_weight: float = 3.0
    """Weight of the pair-logit ranking term (binary cross-entropy against the target)."""
    seed: int = 0
    """The one seed: model initialisation and every window of the mix."""
    init: str | None = None
    """Start from this checkpoint's weights (same architecture)."""
    out: str = "checkpoints/motion.pt"
    """Checkpoint written every ``checkpoint_every`` updates and at the end."""
    checkpoint_every: int = 250
    """Checkpoint period, in updates."""
    log_every: int = 50
    """Progress line period, in updates (also appended to ``<out>.log.jsonl``)."""
    warm_batches: int = 30
    """Batches of the mix whose pair features set the pair network's feature scale and fit its
    linear read-out before the first update (0: start from zero read-out weights)."""
    progress: bool = True
    """Show a progress bar."""
    mixture: MixtureConfig = field(default_factory=MixtureConfig)
    """The training windows."""
    identifier: IdentifierConfig = field(default_factory=IdentifierConfig.motion_aware)
    """The identifier (the motion-aware preset)."""

    def lr_at(self, step: int) -> float:
        """Learning rate of update ``step`` (0-based), cosine from ``lr`` to the final fraction."""
        progress = min(step / max(self.steps - 1, 1), 1.0)
        cosine = 0.5 * (1 + math.cos(math.pi * progress))
        return self.lr * (self.lr_final_fraction + (1 - self.lr_final_fraction) * cosine)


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
        f"{w[2]:.0%} flocking with persistent outages (FlockingEnv, n in "
        f"{list(cfg.flocking_robots)}, {cfg.flocking_episodes} pooled episodes per n, "
        f"{cfg.flocking_outages} of the pairs down, windows {cfg.flocking_window} frames at "
        f"strides {list(cfg.flocking_strides)}); "
        f"{w[3]:.0%} Gaussian sampler (n {cfg.gaussian_robots}, p {cfg.gaussian_p}, "
        f"{cfg.gaussian_samples} samples, σ = {cfg.gaussian_sigma}); pools refreshed one "
        f"episode per source every {cfg.refresh_every} updates"
    )


def _check(cfg: MotionTrainConfig) -> None:
    if isinstance(cfg.warm_batches, bool) or not isinstance(cfg.warm_batches, int):
        raise ValueError(f"warm_batches must be an int >= 0, got {cfg.warm_batches!r}")
    if cfg.warm_batches < 0:
        raise ValueError(f"warm_batches must be an int >= 0, got {cfg.warm_batches!r}")
    for name in ("steps", "batch_size", "checkpoint_every", "log_every"):
        value = getattr(cfg, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    for name in ("lr", "lr_final_fraction", "grad_clip", "aux_weight"):
        value = getattr(cfg, name)
        if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be a finite float >= 0, got {value!r}")
    if cfg.identifier.encoder != "motion":
        raise ValueError(
            f"identifier.encoder must be 'motion' for train-motion, got {cfg.identifier.encoder!r}"
        )


def _model(cfg: MotionTrainConfig) -> GraphIdentifier:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(int(model_generator(cfg.seed).initial_seed()))
        model = GraphIdentifier(cfg.identifier)
    if cfg.init is not None:
        model.load_state_dict(GraphIdentifier.from_checkpoint(cfg.init).state_dict())
    return model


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
        f = encoder.features(torch.from_numpy(states).float())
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


def train_motion(cfg: MotionTrainConfig) -> GraphIdentifier:
    """Train as configured, write ``cfg.out`` and return the model."""
    _check(cfg)
    # Provenance first: the commit and command that this process's code came from.
    meta = provenance(seed=cfg.seed, data=data_description(cfg.mixture))
    model = _model(cfg)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    mixture = WindowMixture(
        cfg.mixture, np.random.default_rng(np.random.SeedSequence([cfg.seed, 9]))
    )
    if cfg.warm_batches and cfg.init is None:
        warm_start(model, mixture, cfg.warm_batches, cfg.batch_size)
    log_path = Path(f"{cfg.out}.log.jsonl")
    log_path.parent.mkdir(parents=True, exist_ok=True)
    history: dict[str, list[float]] = {}
    start = time.perf_counter()
    with log_path.open("w") as log, tqdm(total=cfg.steps, disable=not cfg.progress) as bar:
        for step in range(cfg.steps):
            for group in optimizer.param_groups:
                group["lr"] = cfg.lr_at(step)
            source, states, target = mixture.sample(cfg.batch_size)
            x, y = torch.from_numpy(states).float(), torch.from_numpy(target).float()
            edges = (y > 0).sum(dim=(1, 2)) / 2
            out = train_step(
                model, optimizer, x, y, grad_clip=cfg.grad_clip,
                item_weights=1.0 / edges.clamp_min(1.0), aux_weight=cfg.aux_weight,
            )  # fmt: skip
            history.setdefault(source, []).append(out.loss)
            bar.update(1)
            if (step + 1) % cfg.log_every == 0:
                row = {k: float(np.mean(v[-cfg.log_every :])) for k, v in history.items()}
                row.update(step=step + 1, seconds=time.perf_counter() - start)
                log.write(json.dumps(row) + "\n")
                log.flush()
                bar.set_postfix({k: f"{v:.3g}" for k, v in row.items() if k in history})
            if (step + 1) % cfg.checkpoint_every == 0:
                _save(model, cfg, step + 1, meta)
    _save(model, cfg, cfg.steps, meta)
    return model.eval()


def summary(cfg: MotionTrainConfig) -> str:
    """The lines `swarmgraph train-motion` prints when it ends."""
    return f"checkpoint: {cfg.out}\ntraining log: {cfg.out}.log.jsonl"
