"""`swarmgraph train-gaussian`'s configuration and its checks (before any work, by name)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from envs.numbers import is_integer, is_real
from identifier import IdentifierConfig
from training.core.checks import need, need_int, need_real

__all__ = ["GaussianTrainConfig", "check_gaussian"]


@dataclass(frozen=True)
class GaussianTrainConfig:
    """`swarmgraph train-gaussian`: the identifier on the paper's formation sampler, in memory."""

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


OURS_ONLY = ("batch_size", "n_range", "p_range", "loss", "lr", "identifier")
"""Fields the ``paper`` recipe ignores (it trains the paper's network on its one graph)."""
PAPER_ONLY = ("paper_train_iterations",)
"""Fields only the ``paper`` recipe reads."""


def check_gaussian(cfg: GaussianTrainConfig) -> None:
    """Raise ValueError naming the first field of ``cfg`` that cannot work."""
    need(cfg.recipe in ("paper", "ours"), "recipe", cfg.recipe, "'paper' or 'ours'")
    need(cfg.loss in ("paper", "relative"), "loss", cfg.loss, "'paper' or 'relative'")
    for name in ("batch_size", "samples", "paper_train_iterations"):
        need_int(name, getattr(cfg, name), 1)
    need_int("steps", cfg.steps, 0)  # 0: the initial model is written (an untrained reference)
    need_int("seed", cfg.seed, 0)
    lo, hi = cfg.n_range
    ok = is_integer(lo) and is_integer(hi) and 2 <= lo <= hi
    need(ok, "n_range", cfg.n_range, "a (low, high) pair of ints with 2 <= low <= high")
    p_lo, p_hi = cfg.p_range
    ok = is_real(p_lo) and is_real(p_hi) and 0.0 <= p_lo <= p_hi <= 1.0
    need(ok, "p_range", cfg.p_range, "a (low, high) pair with 0 <= low <= high <= 1")
    need_real("sigma", cfg.sigma, "a finite float >= 0", lambda v: v >= 0)
    need_real("lr", cfg.lr, "a finite float > 0", lambda v: v > 0)
    need_real("grad_clip", cfg.grad_clip, "a finite float >= 0", lambda v: v >= 0)
    need(bool(cfg.out), "out", cfg.out, "a file path")
    unused = PAPER_ONLY if cfg.recipe == "ours" else OURS_ONLY
    default = GaussianTrainConfig()
    for name in unused:
        value = getattr(cfg, name)
        rule = f"left at its default with recipe={cfg.recipe!r} (it does nothing there)"
        need(value == getattr(default, name), name, value, rule)
