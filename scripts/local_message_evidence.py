"""Does the learned local regression see which links are down? Its t-statistics against the law's.

On the flocking-outages episodes of :mod:`flocking_outage_oracle` (n = 50, 20 % of all pairs
down), each robot's acceleration is regressed, as in the motion encoder's local block, on one
message per candidate (its 16 nearest robots by window-mean distance) plus its own position,
velocity and offsets. The law and the window-fitted law drop the contact frames (the encoder's
detector, m = 1.1: their best case, as for the oracle). Three messages are compared:

* **learned**: the checkpoint's ``MessageBasis`` ``g(r)Δx + h(r)Δv``, exactly as its encoder
  computes it (its contact margin: the shipped model keeps the contact frames);
* **law**: the env's own Olfati-Saber term of the pair (what the oracle regresses on), so the
  t-statistic is the best a one-message regression can do;
* **window-fitted law**: a hat basis of r / (median nearest distance) for Δx and Δv, its
  coefficients shared by every pair of the window and fitted there with every gain tied to 1,
  then used as the message (a fixed statistic, no training).

Each cell is the AUROC of the symmetrised t-statistic ``t_ij + t_ji`` separating linked from
down pairs **among the pairs in communication range** (window-mean nominal weight > 0.1) that
are candidates both ways: the only pairs where distance cannot decide. The last column is the
same AUROC for ranking by window-mean distance.

    .venv/bin/python scripts/local_message_evidence.py [--checkpoint checkpoints/motion.pt]
    # writes benchmarks/results/local_message_evidence.md
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from flocking_outage_oracle import BLEND, episode, law_terms

from identifier import GraphIdentifier
from identifier.motion import finite_differences, solve_normal_equations, standardize_positions
from identifier.motion_encoder import MotionEncoder
from identifier.motion_local import contact_frames, local_regression, nearest, scatter_pairs
from training.evaluation.protocols import FLOCKING_CONFIGS

ROOT = Path(__file__).resolve().parents[1]
K = 16  # candidates per robot, as the shipped encoder
MARGIN = 1.1  # the contact detector's margin
HATS, HAT_RANGE = 8, 4.0  # window-fitted law: hat functions on [0, 4] nearest distances
CELLS = ((0, 25), (0, 50), (0, 100), (50, 50), (50, 100))
COLUMNS = ("learned", "law", "window_law", "distance")


def auroc(score: np.ndarray, label: np.ndarray) -> float:
    """Mann-Whitney AUROC (ties count half); NaN when one class is empty."""
    label = label.astype(bool)
    pos, neg = score[label], score[~label]
    if pos.size == 0 or neg.size == 0:
        return float("nan")
    greater = (pos[:, None] > neg[None]).sum() + 0.5 * (pos[:, None] == neg[None]).sum()
    return float(greater / (pos.size * neg.size))


def _design(pos: torch.Tensor, vel: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
    """(n, 4, T·2) each robot's own columns (position, velocity, two offsets), dropped rows 0."""
    eye = torch.eye(2, dtype=pos.dtype)
    own = torch.stack([pos, vel, eye[0].expand_as(pos), eye[1].expand_as(pos)], 1)
    n, t = pos.shape[:2]
    return (own * keep[:, None, :, None]).reshape(n, 4, t * 2)


def message_tstats(msg: torch.Tensor, pos, vel, acc, keep) -> torch.Tensor:
    """t-statistics (n, k) of one gain per candidate message ``msg`` (n, k, T, 2) in each
    robot's acceleration equation with its own columns; ``keep`` (n, T) float rows."""
    n, k, t, _ = msg.shape
    rows = keep.repeat_interleave(2, -1)
    x = torch.cat([msg.reshape(n, k, t * 2) * rows[:, None], _design(pos, vel, keep)], 1)
    y = acc.reshape(n, t * 2) * rows
    gram, rhs = x @ x.transpose(1, 2), (x @ y[..., None])[..., 0]
    _, tstat, _ = solve_normal_equations(gram, rhs, y.pow(2).sum(-1), rows.sum(-1), 1e-3)
    return tstat[:, :k]


def window_law(dx, dv, r, pos, vel, acc, keep) -> torch.Tensor:
    """(n, k, T, 2) messages of the law fitted on this window with every gain tied to 1."""
    n, _, t, _ = dx.shape
    centres = torch.linspace(0.0, HAT_RANGE, HATS, dtype=dx.dtype)
    hats = (1 - (r[..., None] - centres).abs() / (centres[1] - centres[0])).clamp_min(0)
    feats = torch.cat([hats[..., None, :] * dx[..., None], hats[..., None, :] * dv[..., None]], -1)
    own = _design(pos, vel, keep)
    gram_own = own @ own.transpose(1, 2) + 1e-9 * torch.eye(4, dtype=dx.dtype)

    def residual(y: torch.Tensor) -> torch.Tensor:  # (n, c, S) minus its own-column fit
        return y - torch.linalg.solve(gram_own, own @ y.transpose(1, 2)).transpose(1, 2) @ own

    rows = keep[:, :, None, None]
    tied = (feats.sum(1) * rows).permute(0, 3, 1, 2).reshape(n, 2 * HATS, t * 2)
    a = residual(tied).permute(0, 2, 1).reshape(-1, 2 * HATS)
    y = residual((acc * keep[..., None]).reshape(n, 1, t * 2)).reshape(-1)
    scale = a.norm(dim=0).clamp_min(1e-30)
    a = a / scale
    eye = torch.eye(2 * HATS, dtype=dx.dtype)
    theta = torch.linalg.solve(a.T @ a + 1e-6 * eye, a.T @ y) / scale
    return feats @ theta


def cell(encoder: MotionEncoder, run, terms: np.ndarray, start: int, length: int) -> dict:
    """AUROC of each column on one window of one episode."""
    states, graphs, nominal, _ = run
    sl = slice(start, start + length)
    raw = torch.from_numpy(states[sl, :, :2].transpose(1, 0, 2).copy())[None]
    x = standardize_positions(raw)
    n = x.shape[1]
    mean_d = (x[:, :, None] - x[:, None]).norm(dim=-1).mean(-1)
    nbr = nearest(mean_d, K)
    nn_scale = (mean_d + 1e9 * torch.eye(n)).amin(-1).median(-1).values
    pos, vel, acc = finite_differences(x)
    keep = ~contact_frames(x, torch.arange(pos.shape[2]) + 1, MARGIN)
    margin = encoder.cfg.contact_margin  # the learned column as the encoder runs it
    own_keep = ~contact_frames(x, torch.arange(pos.shape[2]) + 1, margin) if margin else None
    with torch.no_grad():
        learned, _ = local_regression(
            pos.float(), vel.float(), acc.float(), nbr, encoder.basis, nn_scale.float(),
            encoder.cfg.local_ridge, own_keep,
        )  # fmt: skip
    ids = torch.arange(n)[:, None]
    f = torch.from_numpy((1 - BLEND) * terms[sl][:-2] + BLEND * terms[sl][1:-1])
    law_msg = f.permute(1, 2, 0, 3)[ids, nbr[0]]  # (n, k, T, 2): the pair's law term
    p, v, a, kp = pos[0], vel[0], acc[0], keep[0].double()
    dx = p[nbr[0]] - p[:, None]
    dv = v[nbr[0]] - v[:, None]
    fitted = window_law(dx, dv, dx.norm(dim=-1) / nn_scale, p, v, a, kp)
    stats = {
        "learned": learned[0, ..., 0].double(),
        "law": message_tstats(law_msg, p, v, a, kp),
        "window_law": message_tstats(fitted, p, v, a, kp),
    }
    truth = graphs[sl].mean(0) > 0.1
    cand = scatter_pairs(torch.ones(1, n, K, 1), nbr, n)[0, ..., 0].numpy() > 0
    mask = (nominal[sl].mean(0) > 0.1) & cand & cand.T & ~np.eye(n, dtype=bool)
    out = {}
    for key, t in stats.items():
        dense = scatter_pairs(t[None, ..., None], nbr, n)[0, ..., 0].numpy()
        out[key] = auroc((dense + dense.T)[mask], truth[mask])
    out["distance"] = auroc(-mean_d[0].numpy()[mask], truth[mask])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default="checkpoints/motion.pt")
    args = parser.parse_args()
    torch.set_num_threads(1)
    start_time = time.perf_counter()
    encoder = GraphIdentifier.from_checkpoint(args.checkpoint).encoder
    if not isinstance(encoder, MotionEncoder) or encoder.basis is None:
        raise SystemExit(f"{args.checkpoint}: not a motion model with a learned local basis")
    if encoder.cfg.neighbours != K:
        raise SystemExit(f"{args.checkpoint}: {encoder.cfg.neighbours} candidates, this table {K}")
    rows = []
    for c, (name, options) in enumerate(FLOCKING_CONFIGS.items()):
        runs = [episode(options, seed=4000 + 10 * c + e) for e in range(2)]
        terms = [law_terms(run[0], run[3]) for run in runs]
        for start, length in CELLS:
            got = [cell(encoder, run, t, start, length) for run, t in zip(runs, terms, strict=True)]
            row = {k: float(np.nanmean([g[k] for g in got])) for k in COLUMNS}
            rows.append((name, start, length, row))
            print(rows[-1], flush=True)
    lines = [
        "# Flocking with outages: do the local t-statistics see the down links?",
        "",
        f"`.venv/bin/python scripts/local_message_evidence.py --checkpoint {args.checkpoint}` "
        f"({time.perf_counter() - start_time:.0f} s): AUROC of the symmetrised t-statistic, "
        "linked against down pairs, among the pairs in communication range (window-mean nominal "
        f"weight > 0.1) that are candidates both ways; {K} candidates; contact frames dropped "
        f"(m = {MARGIN}) for the law and the window-fitted law, as the checkpoint does "
        f"(m = {encoder.cfg.contact_margin}, 0 = kept) for the learned message; 2 episodes per "
        "configuration, n = 50, 20 % of all pairs down.",
        "",
        "| configuration | start | window | learned message | the law as message | "
        "window-fitted law | distance |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, start, length, v in rows:
        cells = " | ".join(f"{v[k]:.3f}" for k in COLUMNS)
        lines.append(f"| {name} | {start} | {length} | {cells} |")
    out = ROOT / "benchmarks/results/local_message_evidence.md"
    out.write_text("\n".join(lines) + "\n")
    print("wrote", out)


if __name__ == "__main__":
    main()
