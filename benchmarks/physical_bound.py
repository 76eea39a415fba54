"""How well can any method rank the physical protocol's graphs? A Bayes bound per cell.

FormationEnv's controller gives every edge the same stiffness, so each window's accelerations
are a linear-Gaussian model in which every pair coefficient is either 0 or the window's gain k
(``identifier.motion_equal_gain``). Given k and the edge rate p — which no method is told — the
posterior probability of each edge ranks the pairs as well as anything can from that window
(in expected AUROC, to first order). This samples that posterior exactly (Gibbs, the written-
out likelihood of the joint fit with every robot's own coefficient, velocity gain and
intercepts profiled out) on the protocol's own windows and reports its AUROC beside the
equal-gain posterior (k and p estimated) and the attractive regression.

    .venv/bin/python benchmarks/physical_bound.py      # writes benchmarks/results/physical_bound.md
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from identifier import baselines, metrics
from training.evaluation.config import EvaluateConfig
from training.evaluation.protocols import physical_cells

ROOT = Path(__file__).resolve().parents[1]


def quadratic_form(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(n, d, 2) positions -> the profiled log-likelihood of the n(n − 1)/2 pair coefficients
    (pairs i < j in ``np.triu_indices`` order): ``−½ cᵀ M c + mᵀ c`` (M, m over σ²) and the
    pooled residual variance σ² of the unconstrained fit."""
    n = x.shape[0]
    vel, acc = np.diff(x, axis=1)[:, :-1], np.diff(x, 2, axis=1)
    pos = x[:, 1:-1]
    rows = pos.shape[1] * 2
    iu = np.triu_indices(n, 1)
    pid = -np.ones((n, n), dtype=int)
    pid[iu] = np.arange(len(iu[0]))
    pid = np.maximum(pid, pid.T)
    size = len(iu[0]) + 4 * n  # pairs, then per robot: own velocity, own position, 2 intercepts
    gram, lin, rss = np.zeros((size, size)), np.zeros(size), 0.0
    ones = np.zeros((rows, 2))
    ones[0::2, 0] = ones[1::2, 1] = 1.0
    for i in range(n):
        others = [j for j in range(n) if j != i]
        rel = (pos[others] - pos[i]).transpose(1, 2, 0).reshape(rows, n - 1)
        design = np.concatenate([rel, vel[i].reshape(-1, 1), pos[i].reshape(-1, 1), ones], axis=1)
        y = acc[i].reshape(-1)
        sol = np.linalg.lstsq(design, y, rcond=None)[0]
        rss += float(((y - design @ sol) ** 2).sum())
        idx = np.array([pid[i, j] for j in others] + [len(iu[0]) + 4 * i + k for k in range(4)])
        gram[np.ix_(idx, idx)] += design.T @ design
        lin[idx] += design.T @ y
    e = len(iu[0])
    nuis = np.linalg.solve(gram[e:, e:], np.concatenate([gram[e:, :e], lin[e:, None]], axis=1))
    m_mat = gram[:e, :e] - gram[:e, e:] @ nuis[:, :e]
    m_vec = lin[:e] - gram[:e, e:] @ nuis[:, e]
    sigma2 = rss / (n * rows - size)  # the per-robot fits' pooled variance (an upper bound)
    return m_mat / sigma2, m_vec / sigma2, sigma2


def gibbs_marginals(
    m_mat: np.ndarray, m_vec: np.ndarray, gain: float, rate: float, sweeps: int,
    rng: np.random.Generator,
) -> np.ndarray:  # fmt: skip
    """Posterior edge probabilities of c = gain · z, z ∈ {0, 1}^E with prior rate: each pair's
    conditional probability averaged over the sweeps after a quarter as burn-in (Rao-Blackwell:
    resolves the small probabilities that indicator counts leave at 0)."""
    e = len(m_vec)
    prior = np.log(rate / (1 - rate))
    diag = np.diag(m_mat)
    z = (rng.random(e) < rate).astype(float)
    resid = m_vec - gain * (m_mat @ z)  # m − M c
    counts = np.zeros(e)
    for sweep in range(sweeps):
        for k in rng.permutation(e):
            odds = prior + gain * (resid[k] + gain * diag[k] * z[k]) - 0.5 * gain * gain * diag[k]
            prob = 1.0 / (1.0 + np.exp(-odds))
            if sweep >= sweeps // 4:
                counts[k] += prob
            new = float(rng.random() < prob)
            if new != z[k]:
                resid -= gain * m_mat[:, k] * (new - z[k])
                z[k] = new
    return counts / (sweeps - sweeps // 4)


def true_gain(m_mat: np.ndarray, m_vec: np.ndarray, edges: np.ndarray) -> float:
    """The maximum-likelihood shared gain given the true graph."""
    z = edges.astype(float)
    return float(m_vec @ z / (z @ m_mat @ z))


def main() -> None:
    """Every p × window of the physical protocol at stride 1; print and write the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--windows", type=int, nargs="+", default=[250, 500, 1000, 2000, 5000])
    parser.add_argument("--sweeps", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(ROOT / "benchmarks/results/physical_bound.md"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = EvaluateConfig(physical_windows=tuple(args.windows), physical_strides=(1,))
    rng = np.random.default_rng(args.seed)
    start, rows = time.perf_counter(), []
    for cell in physical_cells(cfg):
        x, truth = cell.states, cell.target
        scores: dict[str, list[float]] = {"bound": [], "equal_gain": [], "attractive": []}
        for b in range(x.shape[0]):
            m_mat, m_vec, _ = quadratic_form(x[b].numpy())
            iu = np.triu_indices(x.shape[1], 1)
            edges = truth[b].numpy()[iu] > 0
            marg = gibbs_marginals(m_mat, m_vec, true_gain(m_mat, m_vec, edges),
                                   float(edges.mean()), args.sweeps, rng)  # fmt: skip
            post = np.zeros((x.shape[1],) * 2)
            post[iu] = marg
            scores["bound"].append(float(metrics.auroc(torch.from_numpy(post + post.T),
                                                       truth[b])))  # fmt: skip
        scores["equal_gain"] = metrics.auroc(baselines.equal_gain_posterior(x), truth).tolist()
        scores["attractive"] = metrics.auroc(baselines.attractive_regression(x), truth).tolist()
        means = {k: float(np.mean(v)) for k, v in scores.items()}
        row = (cell.keys["p"], cell.keys["window"], means)
        rows.append(row)
        print(row, flush=True)
    elapsed = time.perf_counter() - start
    lines = [
        "# Physical protocol: the Bayes bound per cell (benchmarks/physical_bound.py)",
        "",
        "`.venv/bin/python benchmarks/physical_bound.py --windows "
        f"{' '.join(map(str, args.windows))} --sweeps {args.sweeps}` ({elapsed:.0f} s). "
        "The protocol's own windows (n = 50, "
        f"{cfg.physical_episodes} episodes per p, stride 1). AUROC, mean over the windows.",
        "",
        "- **bound**: the exact posterior's edge probabilities (Gibbs, Rao-Blackwellised) given "
        "the true shared gain and edge rate, information no method has (a Monte Carlo estimate "
        "over few windows: a method can land above it by sampling noise);",
        "- **equal_gain_posterior**: the mean-field posterior with both estimated from the window;",
        "- **attractive_regression**: the joint fit with c_ij = c_ji ≥ 0.",
        "",
        "| p | window | bound | equal_gain_posterior | attractive_regression |",
        "|---|---|---|---|---|",
    ]
    for p, w, s in rows:
        lines.append(f"| {p} | {w} | {s['bound']:.3f} | {s['equal_gain']:.3f} | "
                     f"{s['attractive']:.3f} |")  # fmt: skip
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out} ({elapsed:.0f} s)")


if __name__ == "__main__":
    main()
