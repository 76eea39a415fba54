"""Where the motion model's flocking outputs go wrong: its pair logits against its final weights.

On the paper's flocking protocol (`swarmgraph evaluate`'s cells: the three configurations,
50 robots, 2 episodes each, windows of 10 steps, binned by edge density), for each checkpoint:

* **F1@|E|** of the output weights (after Algorithm 1 and the pairwise calibration, what the
  protocol scores) and of the model's own pair logits (the solver's input): what the solver and
  the calibration add to, or take from, the ranking;
* **l1 / empty**: Σ|ŵ − w| over the pairs against the empty graph's (the target is ≤ 0.2);
* the **mean output weight on the true edges** (w > 0.1) beside the truth's mean there, and
  the mean output weight on the non-edges: whether the misses are in magnitude or in ranking.

    .venv/bin/python scripts/flocking_output_weights.py --checkpoints checkpoints/motion.pt ...
    # writes benchmarks/results/flocking_output_weights.md
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from identifier import GraphIdentifier
from identifier.metrics import f1_at_k
from training.evaluation.config import EvaluateConfig
from training.evaluation.protocols import flocking_cells

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = ("f1_weights", "f1_logits", "l1_ratio", "edge_weight", "edge_truth", "non_edge_weight")


def scores(model: GraphIdentifier, states: torch.Tensor, truth: torch.Tensor) -> dict[str, float]:
    """The :data:`COLUMNS` of one cell: (W, n, d, 2) float64 windows, (W, n, n) mean graphs."""
    with torch.no_grad():
        out = model.identify(states)
    if out.logits is None:
        raise SystemExit("not a motion model: it has no pair logits")
    adj, logits = out.adj.double(), out.logits.double()
    n = truth.shape[-1]
    upper = torch.triu(torch.ones(n, n, dtype=torch.bool), 1).expand_as(truth)
    edge = (truth > 0.1) & upper
    non_edge = ~(truth > 0.1) & upper
    return {
        "f1_weights": float(f1_at_k(adj, truth, 0.1).mean()),
        "f1_logits": float(f1_at_k(logits, truth, 0.1).mean()),
        "l1_ratio": float((adj - truth).abs()[upper].sum() / truth[upper].sum()),
        "edge_weight": float(adj[edge].mean()),
        "edge_truth": float(truth[edge].mean()),
        "non_edge_weight": float(adj[non_edge].mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoints", nargs="+", default=["checkpoints/motion.pt"])
    parser.add_argument(
        "--out", default=str(ROOT / "benchmarks/results/flocking_output_weights.md")
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    started = time.perf_counter()
    models = {c: GraphIdentifier.from_checkpoint(c).eval() for c in args.checkpoints}
    rows = []
    for cell in flocking_cells(EvaluateConfig()):
        x, w = cell.states.double(), cell.target.double()
        for name, model in models.items():
            rows.append((cell.keys, len(w), name, scores(model, x, w)))
            print(rows[-1], flush=True)
    cmd = " ".join(args.checkpoints)
    lines = [
        "# Flocking (paper protocol): the motion model's output weights against its pair logits",
        "",
        f"`.venv/bin/python scripts/flocking_output_weights.py --checkpoints {cmd}` "
        f"({time.perf_counter() - started:.0f} s): `swarmgraph evaluate`'s flocking cells "
        "(seed 0, 2 episodes per configuration, windows of 10 steps). F1@|E| of the output "
        "weights and of the pair logits; l1 = Σ|ŵ − w| over the pairs i < j divided by the "
        "empty graph's Σw (target ≤ 0.2); mean output weight on the true edges (w > 0.1) beside "
        "the truth's mean there, and on the non-edges.",
        "",
        "| config | density bin | windows | checkpoint | F1@\\|E\\| weights | F1@\\|E\\| logits | "
        "l1 / empty | weight on edges | truth on edges | weight on non-edges |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for keys, count, name, v in rows:
        cells = " | ".join(f"{v[k]:.3f}" for k in COLUMNS)
        lines.append(f"| {keys['config']} | {keys['density_bin']} | {count} | `{name}` | {cells} |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("wrote", args.out)


if __name__ == "__main__":
    main()
