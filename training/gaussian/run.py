"""`swarmgraph train-gaussian`: the identifier on the paper's formation sampler, in memory.

Windows are the paper's Gaussian sampler (ER graphs, ``x ~ N(0, L⁺ + σI)``,
:func:`training.windows.gaussian_batch`); two recipes, both through
:func:`training.core.step.train_step`:

* ``paper``: the authors' recipe — one graph (n = 50, p = 0.2) for every update, one solver
  iteration per update with the dual warm-started across updates (truncated backprop of
  depth 1), Adam lr 1e-3; evaluation then runs the full K iterations from a cold start.
* ``ours``: a fresh graph batch per update, n and p drawn per update from ranges, the
  model's own solver settings (K iterations, last few with gradient).

Run: ``swarmgraph train-gaussian --recipe ours --out checkpoints/formation.pt``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import torch

from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import save_checkpoint
from training.core.config import to_dict
from training.core.model import seeded_model
from training.core.provenance import provenance
from training.core.step import train_step
from training.gaussian.config import GaussianTrainConfig, check_gaussian
from training.windows import gaussian_batch

__all__ = ["data_description", "main", "train_gaussian"]


def _batch(
    rng: np.random.Generator, n: int, ps: list[float], samples: int, sigma: float
) -> tuple[torch.Tensor, torch.Tensor]:
    xs, adjs = gaussian_batch(rng, n, ps, samples, sigma)
    return torch.from_numpy(xs).float(), torch.from_numpy(adjs).float()


def _batches(cfg: GaussianTrainConfig) -> Iterator[tuple[torch.Tensor, torch.Tensor]]:
    """Every update's (states, target): the paper's one graph, or fresh graphs (ours)."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 7]))
    if cfg.recipe == "paper":
        fixed = _batch(rng, 50, [0.2], cfg.samples, cfg.sigma)
        for _ in range(cfg.steps):
            yield fixed
        return
    for _ in range(cfg.steps):
        n = int(rng.integers(cfg.n_range[0], cfg.n_range[1] + 1))
        ps = rng.uniform(*cfg.p_range, size=cfg.batch_size).tolist()
        yield _batch(rng, n, ps, cfg.samples, cfg.sigma)


def _configs(cfg: GaussianTrainConfig) -> tuple[IdentifierConfig, IdentifierConfig]:
    """(the trained model's config, the shipped one): the paper recipe trains with its
    ``paper_train_iterations`` solver iterations and ships the paper's K."""
    if cfg.recipe != "paper":
        return cfg.identifier, cfg.identifier
    final = IdentifierConfig.paper_formation()
    k = cfg.paper_train_iterations
    grad = None if k == 1 else 20
    return final.replace(solver={"iterations": k, "grad_iterations": grad}), final


def train_gaussian(cfg: GaussianTrainConfig) -> GraphIdentifier:
    """Train per ``cfg`` and write ``cfg.out``; returns the model (eval solver settings)."""
    check_gaussian(cfg)
    # Provenance first: the commit and command that this process's code came from.
    meta = provenance(seed=cfg.seed, data=data_description(cfg))
    paper = cfg.recipe == "paper"
    train_cfg, final_cfg = _configs(cfg)
    warm = paper and cfg.paper_train_iterations == 1
    model = seeded_model(train_cfg, cfg.seed, init=cfg.init)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3 if paper else cfg.lr)
    state, start = None, time.perf_counter()
    for step, (states, target) in enumerate(_batches(cfg)):
        weights = None
        if not paper and cfg.loss == "relative":
            edges = (target > 0).sum(dim=(1, 2)) / 2
            weights = 1.0 / edges.clamp_min(1.0)
        out = train_step(model, opt, states, target, solver_state=state,
                         grad_clip=cfg.grad_clip, item_weights=weights)  # fmt: skip
        state = out.solver_state if warm else None
        if step % 50 == 0 or step == cfg.steps - 1:
            print(f"step {step} loss {out.loss:.2f} alpha {out.alpha.mean():.3g} "
                  f"beta {out.beta.mean():.3g} ({time.perf_counter() - start:.0f} s)",
                  flush=True)  # fmt: skip
    final = seeded_model(final_cfg, cfg.seed)
    final.load_state_dict(model.state_dict())
    save_checkpoint(cfg.out, final, **meta, recipe=cfg.recipe, steps=cfg.steps,
                    samples=cfg.samples, train_iterations=cfg.paper_train_iterations,
                    train_config=to_dict(cfg))  # fmt: skip
    return final


def data_description(cfg: GaussianTrainConfig) -> str:
    """The training windows in words, generated from ``cfg`` (checkpoint provenance)."""
    sampler = (
        f"the paper's formation sampler (Erdős–Rényi graphs, x ~ N(0, L⁺ + σI), σ = "
        f"{cfg.sigma}, d = {cfg.samples} samples per graph)"
    )
    if cfg.recipe == "paper":
        return f"{sampler}: one graph, n = 50, p = 0.2, for all {cfg.steps} updates"
    return (
        f"{sampler}: {cfg.batch_size} fresh graphs per update for {cfg.steps} updates, n "
        f"uniform in {list(cfg.n_range)} per update, p uniform in {list(cfg.p_range)} per "
        f"graph, {cfg.loss} loss" + (f", from {cfg.init}" if cfg.init else "")
    )


def main(cfg: GaussianTrainConfig) -> str:
    """`swarmgraph train-gaussian`: train; the lines to print."""
    train_gaussian(cfg)
    return f"checkpoint: {cfg.out}"
