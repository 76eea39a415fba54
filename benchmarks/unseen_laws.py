"""Interaction laws the identifiers never saw in training: distance-free couplings, 49 frames.

Three small simulators, written here and used for nothing else (no model was trained or tuned on
them): bodies in a 10 m box with a random interaction graph G(n, 0.5) whose forces do not depend
on distance —

* ``springs``: ``ẍ_i = −k Σ_j a_ij (x_i − x_j)`` (leapfrog, Δt = 1 ms, every 100th step kept,
  elastic walls), k = 0.1 (slow: few oscillations in the window) and k = 1;
* ``damped-springs``: the same with k = 1 and a drag ``−0.5 ẋ_i``;
* ``consensus``: first order, ``x(t+1) = x(t) − ε L x(t) + 0.05 ξ`` with ε = 0.5 / max degree.

Positions only, 49 frames, n ∈ {5, 10, 20}, 20 graphs per cell; AUROC of every method.

    .venv/bin/python benchmarks/unseen_laws.py            # writes benchmarks/results/unseen_laws.md
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from identifier import GraphIdentifier, baselines, metrics

ROOT = Path(__file__).resolve().parents[1]


def _graph(n: int, rng: np.random.Generator, p: float = 0.5) -> np.ndarray:
    a = np.triu((rng.random((n, n)) < p).astype(float), 1)
    return a + a.T


def springs(
    n: int, rng: np.random.Generator, *, k: float, drag: float = 0.0, frames: int = 49
) -> tuple[np.ndarray, np.ndarray]:
    """(n, frames, 2) positions of a spring network and its graph."""
    adj = _graph(n, rng)
    lap = k * (np.diag(adj.sum(1)) - adj)
    x, v = rng.normal(0.0, 0.5, (n, 2)), rng.normal(0.0, 0.5, (n, 2))
    dt, every, box = 1e-3, 100, 5.0
    out = []
    force = -lap @ x - drag * v
    for step in range(frames * every):
        if step % every == 0:
            out.append(x.copy())
        v = v + 0.5 * dt * force
        x = x + dt * v
        for sign in (1.0, -1.0):  # elastic walls at ±box
            hit = sign * x > box
            x[hit] = sign * 2 * box - x[hit]
            v[hit] *= -1.0
        force = -lap @ x - drag * v
        v = v + 0.5 * dt * force
    return np.stack(out, axis=1), adj


def consensus(
    n: int, rng: np.random.Generator, *, frames: int = 49
) -> tuple[np.ndarray, np.ndarray]:
    """(n, frames, 2) positions of noisy first-order consensus and its graph."""
    adj = _graph(n, rng)
    lap = np.diag(adj.sum(1)) - adj
    eps = 0.5 / max(adj.sum(1).max(), 1.0)
    x, out = rng.normal(size=(n, 2)), []
    for _ in range(frames):
        out.append(x.copy())
        x = x - eps * lap @ x + 0.05 * rng.normal(size=x.shape)
    return np.stack(out, axis=1), adj


SIMULATORS: dict[str, Callable[[int, np.random.Generator], tuple[np.ndarray, np.ndarray]]] = {
    "springs k=0.1": lambda n, rng: springs(n, rng, k=0.1),
    "springs k=1": lambda n, rng: springs(n, rng, k=1.0),
    "damped-springs": lambda n, rng: springs(n, rng, k=1.0, drag=0.5),
    "consensus": consensus,
}


def methods(checkpoints: list[str]) -> dict[str, Callable[[torch.Tensor], torch.Tensor]]:
    """Every scored method: the checkpoints given and the parameter-free statistics."""
    out: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {}
    for path in checkpoints:
        model = GraphIdentifier.from_checkpoint(path).eval()

        def run(x: torch.Tensor, model: GraphIdentifier = model) -> torch.Tensor:
            with torch.no_grad():  # float64 in: the model casts, and keeps it for its statistics
                return model(x).double()

        out[Path(path).stem] = run
    out["acceleration_regression"] = baselines.acceleration_regression
    out["acceleration_regression (abs)"] = lambda x: baselines.acceleration_regression(
        x, signed=False
    )
    out["acceleration_regression_first_order"] = lambda x: baselines.acceleration_regression(
        x, first_order=True
    )
    out["reciprocal_regression"] = baselines.reciprocal_regression
    out["reciprocal_regression_first_order"] = lambda x: baselines.reciprocal_regression(
        x, first_order=True
    )
    out["attractive_regression"] = baselines.attractive_regression
    out["attractive_regression_first_order"] = lambda x: baselines.attractive_regression(
        x, first_order=True
    )
    out["equal_gain_posterior"] = baselines.equal_gain_posterior
    out["equal_gain_posterior_first_order"] = lambda x: baselines.equal_gain_posterior(
        x, first_order=True
    )
    out["spectral_precision"] = baselines.spectral_precision
    out["neg_mean_distance"] = baselines.neg_mean_distance
    return out


def main() -> None:
    """Run every simulator × n, print and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoints", nargs="*", default=[str(ROOT / "checkpoints/motion.pt")])
    parser.add_argument("--graphs", type=int, default=20)
    parser.add_argument("--sizes", type=int, nargs="+", default=[5, 10, 20])
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--out", default=str(ROOT / "benchmarks/results/unseen_laws.md"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    fns = methods(args.checkpoints)
    rows, start = [], time.perf_counter()
    for s, (sim, make) in enumerate(SIMULATORS.items()):
        for n in args.sizes:
            rng = np.random.default_rng(np.random.SeedSequence([args.seed, s, n]))
            xs, adjs = zip(*(make(n, rng) for _ in range(args.graphs)), strict=True)
            x, adj = torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(adjs))
            scores = {
                k: float(np.nanmean(metrics.auroc(f(x), adj).numpy())) for k, f in fns.items()
            }
            rows.append((sim, n, scores))
            print(sim, n, {k: round(v, 3) for k, v in scores.items()}, flush=True)
    names = list(fns)
    lines = [
        "# Unseen interaction laws (benchmarks/unseen_laws.py)",
        "",
        f"`.venv/bin/python benchmarks/unseen_laws.py` ({time.perf_counter() - start:.0f} s): "
        f"AUROC, {args.graphs} graphs per cell, 49 frames, positions only; no method was trained "
        "or tuned on these simulators.",
        "",
        "| simulator | n | " + " | ".join(names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    for sim, n, scores in rows:
        lines.append(f"| {sim} | {n} | " + " | ".join(f"{scores[k]:.3f}" for k in names) + " |")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("wrote", args.out)


if __name__ == "__main__":
    main()
