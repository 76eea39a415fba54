"""Ablation of the motion-aware identifier: the model, each fixed statistic alone, parts removed.

Every variant is trained by ``swarmgraph train-motion`` with the same seed, mix and number of
updates (``--steps``, the same budget for all, so the comparison is fair; the shipped model is
trained longer), then scored on a held-out mini-protocol drawn with another seed:

* physical formation (n = 50, p ∈ {0.1, 0.2, 0.4}, windows of 500, 2000 and 5000 steps), AUROC;
* flocking with persistent outages (20 % of the pairs down, windows of 25 and 100 steps from
  the spawn), F1@|E| against the degraded graph;
* the paper's flocking windows (10 steps, n = 50), F1@|E|;
* the paper's Gaussian sampler (n ∈ {20, 50}, p ∈ {0.1, 0.4}, d = 10⁴), AUROC;
* the unseen laws of ``benchmarks/unseen_laws.py`` (springs k = 1, consensus; n = 10), AUROC.

    .venv/bin/python scripts/motion_ablation.py --steps 800    # writes docs/motion_ablation.md
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from identifier import GraphIdentifier, IdentifierConfig, baselines, metrics
from training.evaluation import EvaluateConfig
from training.evaluation.protocols import (
    Cell,
    flocking_cells,
    formation_cells,
    outage_cells,
    physical_cells,
)
from training.motion import MotionTrainConfig, train_motion

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from unseen_laws import SIMULATORS  # noqa: E402

VARIANTS: dict[str, dict[str, object]] = {
    "model": {},
    "− global regressions (and the prior)": {
        "use_global": False,
        "prior_weight": 0.0,
        "reciprocal": False,
        "attractive": False,
        "equal_gain": False,
    },
    "+ contact frames dropped from the local regression (m = 1.1)": {"contact_margin": 1.1},
    "8 local candidates instead of 16": {"neighbours": 8},
    "+ contact frames dropped and 8 candidates": {"contact_margin": 1.1, "neighbours": 8},
    "+ equal-gain posteriors (two channels)": {"equal_gain": True},
    "+ equal-gain posteriors and their prior": {"equal_gain": True, "equal_gain_prior": True},
    "− attractive regressions (prior from the reciprocal one)": {
        "attractive": False,
        "equal_gain": False,
    },
    "− reciprocal and attractive regressions (prior from the per-robot ones)": {
        "reciprocal": False,
        "attractive": False,
        "equal_gain": False,
    },
    "− fixed prior (learned combination only)": {"prior_weight": 0.0},
    "− local regression": {"use_local": False, "basis": 0},
    "− spectral precision": {"use_precision": False},
    "spectral precision on every window (not only d >= 20 n)": {"precision_min_ratio": 0.0},
    "− distances": {"use_distance": False},
    "− pair → robot rounds": {"node_rounds": 0},
}
"""Variants: changes to :class:`identifier.motion_config.MotionConfig` (each retrained)."""

Score = Callable[[torch.Tensor], torch.Tensor]


def mini_protocol(seed: int) -> dict[str, tuple[list[Cell], str]]:
    """The held-out cells of each block and the metric it is scored on."""
    cfg = EvaluateConfig(
        seed=seed, p_values=(0.1, 0.2, 0.4), physical_episodes=1,
        physical_windows=(500, 2000, 5000), physical_strides=(1,), flocking_episodes=1,
        outage_episodes=1, outage_windows=(25, 100), outage_starts=(0,), graphs=2,
        n_values=(20, 50),
    )  # fmt: skip
    gauss = [c for c in formation_cells(cfg) if c.keys["p"] in (0.1, 0.4)]
    blocks = {
        "physical": (list(physical_cells(cfg)), "auroc"),
        "flocking-outages": (list(outage_cells(cfg)), "f1_at_k"),
        "flocking": (list(flocking_cells(cfg)), "f1_at_k"),
        "gaussian": (gauss, "auroc"),
    }
    unseen = []
    for s, name in enumerate(("springs k=1", "consensus")):
        rng = np.random.default_rng(np.random.SeedSequence([seed, 99, s]))
        xs, adjs = zip(*(SIMULATORS[name](10, rng) for _ in range(10)), strict=True)
        unseen.append(Cell({"law": name}, torch.from_numpy(np.stack(xs)),
                           torch.from_numpy(np.stack(adjs))))  # fmt: skip
    blocks["unseen laws"] = (unseen, "auroc")
    return blocks


def score(fn: Score, cells: list[Cell], metric: str) -> float:
    """Mean ``metric`` over every window of ``cells`` (edges: target > 0.1)."""
    values: list[float] = []
    for cell in cells:
        truth = (cell.target > 0.1).double()
        pred = fn(cell.states)
        v = (metrics.auroc if metric == "auroc" else metrics.f1_at_k)(pred, truth)
        values += [float(a) for a in v.numpy() if np.isfinite(a)]
    return float(np.mean(values))


def model_fn(model: GraphIdentifier, logits: bool = False) -> Score:
    """A trained model as a scorer (its adjacency, or its pair logits)."""
    model = model.eval()

    def run(x: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            # the caller's float64 positions: the model casts them itself and keeps them
            # for its fixed statistics
            parts = [model.identify(x[k : k + 4]) for k in range(0, x.shape[0], 4)]
        return torch.cat([p.logits if logits else p.adj for p in parts]).double()  # type: ignore[misc]

    return run


def main() -> None:
    """Train every variant, score every method on the mini-protocol, write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=800)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--work", default=str(ROOT / "runs/ablation"))
    parser.add_argument("--out", default=str(ROOT / "docs/motion_ablation.md"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    start = time.perf_counter()
    blocks = mini_protocol(seed=1_000 + args.seed)
    scorers: dict[str, Score] = {
        "acceleration_regression (alone)": baselines.acceleration_regression,
        "reciprocal_regression (alone)": lambda x: baselines.reciprocal_regression(x.double()),
        "attractive_regression (alone)": lambda x: baselines.attractive_regression(x.double()),
        "equal_gain_posterior (alone)": lambda x: baselines.equal_gain_posterior(x.double()),
        "spectral_precision (alone)": baselines.spectral_precision,
        "neg_mean_distance (alone)": baselines.neg_mean_distance,
    }
    for name, change in VARIANTS.items():
        base = IdentifierConfig.motion_aware()
        ident = base.replace(encoder={"motion": dataclasses.replace(base.encoder.motion, **change)})
        out = Path(args.work) / f"{name.replace(' ', '_').replace('→', 'to')}.pt"
        cfg = MotionTrainConfig(steps=args.steps, seed=args.seed, out=str(out),
                                identifier=ident, progress=False)  # fmt: skip
        model = train_motion(cfg)
        scorers[name] = model_fn(model)
        if name == "model":
            scorers["model: pair logits alone (no solver, no calibration)"] = model_fn(model, True)
        print(f"trained {name} ({time.perf_counter() - start:.0f} s)", flush=True)
    table = {m: {b: score(fn, cells, metric) for b, (cells, metric) in blocks.items()}
             for m, fn in scorers.items()}  # fmt: skip
    lines = [
        "# Ablation of the motion-aware identifier",
        "",
        f"`.venv/bin/python scripts/motion_ablation.py --steps {args.steps} --seed {args.seed}` "
        f"({time.perf_counter() - start:.0f} s wall on the project machine): every variant "
        f"trained {args.steps} updates from the same seed; held-out mini-protocol drawn with "
        "another seed (the script's docstring lists its cells).",
        "",
        "| method | " + " | ".join(f"{b} ({m})" for b, (_, m) in blocks.items()) + " |",
        "|---|" + "---|" * len(blocks),
    ]
    for m, row in table.items():
        lines.append(f"| {m} | " + " | ".join(f"{row[b]:.3f}" for b in blocks) + " |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
