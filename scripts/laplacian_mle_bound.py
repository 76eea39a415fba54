"""How much better could any estimator rank the dense formation cells? A reference study.

Fits the exact Gaussian likelihood of the formation model, ``x ~ N(0, L(w)⁺ + σI)`` per axis, over
non-negative edge weights w (Adam on softplus-parametrised w, started from the spectral
precision block), with σ = σ̂ (the team-mean variance) — the maximum-likelihood estimate under
the true model family — and prints its AUROC, F1@|E| and thresholded l1_sum next to the shipped
identifier and centred partial correlation on fresh graphs:

    .venv/bin/python scripts/laplacian_mle_bound.py --cells 40:0.4 50:0.4 60:0.4 --graphs 4

Not a shipped baseline (it is slow and knows the model family); docs/results.md cites it.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from torch.nn import functional as F

import envs
from identifier import GraphIdentifier
from identifier.baselines import partial_correlation_centred
from identifier.metrics import auroc, f1_at_k, l1_sum
from identifier.precision import spectral_precision


def laplacian_mle(states: torch.Tensor, iterations: int = 300, lr: float = 0.05) -> torch.Tensor:
    """(B, n, d, s) windows -> (B, n, n) maximum-likelihood weights under N(0, L⁺ + σ̂I)."""
    x = states.double()
    x = x - x.mean(dim=2, keepdim=True)
    bsz, n, _, _ = x.shape
    flat = x.flatten(start_dim=2)
    cov = flat @ flat.transpose(1, 2) / flat.shape[-1]
    sigma = n * x.mean(dim=1).pow(2).flatten(start_dim=1).mean(dim=-1)  # (B,)
    i, j = torch.triu_indices(n, n, offset=1)
    start = spectral_precision(states)[:, i, j].clamp_min(1e-3)
    theta = torch.log(torch.expm1(start)).requires_grad_(True)
    opt = torch.optim.Adam([theta], lr=lr)
    eye = torch.eye(n, dtype=x.dtype)
    ones = torch.full((n, n), 1.0 / n, dtype=x.dtype)
    sg = sigma.view(bsz, 1, 1)
    for _ in range(iterations):
        adj = x.new_zeros(bsz, n, n)
        adj[:, i, j] = F.softplus(theta)
        adj = adj + adj.transpose(1, 2)
        lap = torch.diag_embed(adj.sum(-1)) - adj
        a = eye + sg * lap  # precision Θ = (I − A⁻¹)/σ + J/(nσ) for connected graphs
        trace = (
            torch.diagonal(cov, dim1=1, dim2=2).sum(-1)
            - torch.diagonal(torch.linalg.solve(a, cov), dim1=1, dim2=2).sum(-1)
            + cov.sum(dim=(1, 2)) / n
        ) / sigma
        nll = -torch.linalg.slogdet(lap + ones)[1] + torch.linalg.slogdet(a)[1] + trace
        opt.zero_grad()
        nll.sum().backward()
        opt.step()
    out = x.new_zeros(bsz, n, n)
    out[:, i, j] = F.softplus(theta.detach())
    return out + out.transpose(1, 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cells", nargs="+", default=["40:0.4", "50:0.4", "60:0.4"])
    ap.add_argument("--graphs", type=int, default=4)
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--checkpoint", default="checkpoints/formation.pt")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    model = GraphIdentifier.from_checkpoint(args.checkpoint).eval()
    rng = np.random.default_rng(args.seed)
    print("| n | p | method | AUROC | F1@\\|E\\| | l1_sum × empty | l1_sum(ŵ > 0.5) × empty |")
    print("|---|---|---|---|---|---|---|")
    for cell in args.cells:
        n_str, p_str = cell.split(":")
        n, p = int(n_str), float(p_str)
        adjs = [envs.erdos_renyi(n, p, rng) for _ in range(args.graphs)]
        xs = [envs.sample_formation_signals(a, args.samples, sigma=0.1, rng=rng) for a in adjs]
        states, target = torch.from_numpy(np.stack(xs)), torch.from_numpy(np.stack(adjs))
        empty = float(l1_sum(torch.zeros_like(target), target).mean())
        with torch.no_grad():
            ours = model(states.float()).double()
        for name, pred in (
            ("ours", ours),
            ("laplacian_mle", laplacian_mle(states)),
            ("partial_correlation_centred", partial_correlation_centred(states)),
        ):
            clipped = pred.clamp(0.0, 1.0)
            row = (
                float(auroc(pred, target, 0.1).mean()),
                float(f1_at_k(pred, target, 0.1).mean()),
                float(l1_sum(clipped, target).mean()) / empty,
                float(l1_sum((pred > 0.5).double(), target).mean()) / empty,
            )
            print(f"| {n} | {p} | {name} | " + " | ".join(f"{v:.3f}" for v in row) + " |")


if __name__ == "__main__":
    main()
