"""Train an identifier on the paper's formation sampler (ER graphs, x ~ N(0, L⁺ + σI)) in memory.

Two recipes, both through :func:`training.step.train_step`:

* ``paper``: the authors' recipe — one graph (n = 50, p = 0.2) for every update, one solver
  iteration per update with the dual warm-started across updates (truncated backprop of
  depth 1), Adam lr 1e-3; evaluation then runs the full K iterations from a cold start.
* ``ours``: a fresh graph batch per update, n and p drawn per update from ranges, the
  model's own solver settings (K iterations, last few with gradient).

Run: ``python -m training.gaussian_train --recipe ours --out checkpoints/formation.pt``.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch
import tyro

from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import save_checkpoint

from .runtime import model_generator
from .step import train_step
from .windows import gaussian_batch


@dataclass(frozen=True)
class GaussianTrainConfig:
    """`python -m training.gaussian_train`: formation-sampler training in memory."""

    recipe: Literal["paper", "ours"] = "ours"
    """paper: one n = 50, p = 0.2 graph, depth-1 warm-started solver; ours: random graphs."""
    steps: int = 600
    """Optimiser updates."""
    batch_size: int = 4
    """Graphs per update (ours; paper uses its one graph)."""
    n_range: tuple[int, int] = (10, 20)
    """Robot counts drawn uniformly per update (ours), inclusive."""
    p_range: tuple[float, float] = (0.1, 0.4)
    """Edge probabilities drawn uniformly per graph (ours)."""
    samples: int = 2000
    """Samples d per graph (the protocol tests at 10000)."""
    sigma: float = 0.1
    """Isotropic variance added to L⁺."""
    paper_train_iterations: int = 1
    """Paper recipe: solver iterations per update (1: the authors' depth-1 warm start; more:
    that many iterations from a cold start, the last 20 with gradient)."""
    loss: Literal["paper", "relative"] = "relative"
    """Ours: ``paper`` sums the paper's loss over pairs (large graphs dominate an update);
    ``relative`` divides each graph's loss by its edge count max(|E|, 1) (the empty graph's
    l1_sum), so every graph counts alike (the adjoint term makes the empty graph's loss about
    2|E|, not |E|). The paper recipe always uses ``paper``. New in this version: the default
    was the summed loss, so ``--loss paper`` reproduces earlier runs."""
    lr: float = 3e-3
    """Adam learning rate (paper recipe: 1e-3)."""
    grad_clip: float = 10.0
    """Global gradient-norm clip."""
    seed: int = 0
    """The one seed of the run."""
    init: str | None = None
    """Start from this checkpoint's weights (same architecture; fine-tuning)."""
    out: str = "checkpoints/formation.pt"
    """Checkpoint written at the end."""
    identifier: IdentifierConfig = field(default_factory=IdentifierConfig.formation)
    """The identifier (ours; the paper recipe uses IdentifierConfig.paper_formation())."""


def _batch(
    rng: np.random.Generator, n: int, ps: list[float], samples: int, sigma: float
) -> tuple[torch.Tensor, torch.Tensor]:
    xs, adjs = gaussian_batch(rng, n, ps, samples, sigma)
    return torch.from_numpy(xs).float(), torch.from_numpy(adjs).float()


def train_gaussian(cfg: GaussianTrainConfig) -> GraphIdentifier:
    """Train per ``cfg`` and write ``cfg.out``; returns the model (eval solver settings)."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 7]))
    paper = cfg.recipe == "paper"
    final_cfg = IdentifierConfig.paper_formation() if paper else cfg.identifier
    k = cfg.paper_train_iterations
    grad = None if k == 1 else 20
    train_cfg = (
        dataclasses.replace(final_cfg, solver_iterations=k, grad_iterations=grad)
        if paper
        else final_cfg
    )
    warm = paper and k == 1
    with torch.random.fork_rng():  # nn.Linear init draws from the global generator
        torch.manual_seed(int(model_generator(cfg.seed).initial_seed()))
        model = GraphIdentifier(train_cfg)
    if cfg.init is not None:
        model.load_state_dict(GraphIdentifier.from_checkpoint(cfg.init).state_dict())
    opt = torch.optim.Adam(model.parameters(), lr=1e-3 if paper else cfg.lr)
    fixed = _batch(rng, 50, [0.2], cfg.samples, cfg.sigma) if paper else None
    state = None
    start = time.perf_counter()
    for step in range(cfg.steps):
        if fixed is not None:
            states, target = fixed
        else:
            n = int(rng.integers(cfg.n_range[0], cfg.n_range[1] + 1))
            ps = rng.uniform(*cfg.p_range, size=cfg.batch_size).tolist()
            states, target = _batch(rng, n, ps, cfg.samples, cfg.sigma)
        weights = None
        if not paper and cfg.loss == "relative":
            edges = (target > 0).sum(dim=(1, 2)) / 2
            weights = 1.0 / edges.clamp_min(1.0)
        out = train_step(
            model,
            opt,
            states,
            target,
            solver_state=state,
            grad_clip=cfg.grad_clip,
            item_weights=weights,
        )
        state = out.solver_state if warm else None
        if step % 50 == 0 or step == cfg.steps - 1:
            el = time.perf_counter() - start
            print(
                f"step {step} loss {out.loss:.2f} alpha {out.alpha.mean():.3g} "
                f"beta {out.beta.mean():.3g} ({el:.0f} s)",
                flush=True,
            )
    final = GraphIdentifier(final_cfg)
    final.load_state_dict(model.state_dict())
    save_checkpoint(
        cfg.out, final, recipe=cfg.recipe, steps=cfg.steps, samples=cfg.samples, train_iterations=k
    )
    return final


if __name__ == "__main__":  # pragma: no cover
    torch.set_num_threads(1)
    train_gaussian(tyro.cli(GaussianTrainConfig))
