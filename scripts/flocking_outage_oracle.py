"""How much of the flocking-outages protocol motion can decide: a regression that knows the law.

Each robot's acceleration (second differences of its positions) is regressed on the exact
Olfati-Saber interaction of every candidate neighbour — ``φ_α(‖q_ij‖_σ) n_ij + a_ij (p_j − p_i)``
from the env's own parameters and true velocities, blended over the frame as pymunk integrates
it — plus the robot's own position, velocity and offsets. The oracle knows the law and its
parameters, never the graph: a linked pair's gain is 1, a pair whose link is down 0. Its
F1@|E| against the degraded graph bounds what any identifier reading motion can reach; ranking
by window-mean distance (what a model that reads positions only can do) is beside it.

Robots in contact (centres closer than 2 × 1.05 robot radii) feel pymunk's contact impulses,
which no law term carries: the second column drops every frame in which a robot touches
another (at any of the three positions of its second difference) from that robot's equations.

    .venv/bin/python scripts/flocking_outage_oracle.py
    # writes benchmarks/results/flocking_outage_oracle.md
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch

import envs
from envs.controllers import action_function
from envs.graphs import bump, distances, sigma_norm
from identifier import baselines, metrics
from training.evaluation.protocols import FLOCKING_CONFIGS
from training.windows import persistent_outages

ROOT = Path(__file__).resolve().parents[1]
BLEND = 9 / 16  # Δ²x(t) = Δ²[(1 − c) u(t − 1) + c u(t)] with c = (m + 1)/(2m), m = 8 substeps
CONTACT = 1.05  # a robot is in contact when another's centre is within CONTACT × 2 radii


def episode(options: dict, seed: int, n: int = 50, steps: int = 150):
    """States (T, n, 4), degraded and nominal graphs (T, n, n) and the config of one episode."""
    rng = np.random.default_rng(seed)
    env = envs.FlockingEnv(n, max_cycles=steps)
    policy = envs.FlockingPolicy()
    env.reset(seed=seed, options={**options, "outages": persistent_outages(n, 0.2, rng)})
    states, graphs, nominal = [env.joint_state()], [env.adjacency()], [env.nominal_adjacency()]
    for _ in range(steps):
        env.step(policy(env))
        states.append(env.joint_state())
        graphs.append(env.adjacency())
        nominal.append(env.nominal_adjacency())
    return np.stack(states), np.stack(graphs), np.stack(nominal), env.config


def law_terms(states: np.ndarray, cfg: envs.FlockingConfig) -> np.ndarray:
    """(T, n, n, 2): the contribution of j to i's acceleration if their link is up."""
    out = np.zeros((*states.shape[:2], states.shape[1], 2))
    eps, d_sigma = cfg.epsilon, float(sigma_norm(cfg.desired_distance, cfg.epsilon))
    r_sigma = float(sigma_norm(cfg.comm_radius, eps))
    for t, state in enumerate(states):
        pos, vel = state[:, :2], state[:, 2:]
        sd = sigma_norm(distances(pos), eps)
        a = bump(sd / r_sigma, cfg.h)
        np.fill_diagonal(a, 0.0)
        coef = a * action_function(sd - d_sigma, cfg.a, cfg.b) / (1.0 + eps * sd)
        out[t] = coef[..., None] * (pos[None] - pos[:, None]) + a[..., None] * (
            vel[None] - vel[:, None]
        )
    return out


def pair_distances(states: np.ndarray) -> np.ndarray:
    """(T, n, n) centre distances of every pair at every frame (inf on the diagonal)."""
    pos = states[:, :, :2]
    dist = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1)
    dist[:, np.eye(pos.shape[1], dtype=bool)] = np.inf
    return dist


def touching(dist: np.ndarray, radius: float) -> np.ndarray:
    """(T, n) bool from (T, n, n) :func:`pair_distances`: robot i's nearest other centre is
    within ``CONTACT`` × 2 radii at frame t."""
    return dist.min(-1) < 2 * CONTACT * radius


def oracle_scores(
    states, nominal, terms, start: int, length: int, dt: float, contact: np.ndarray | None = None
) -> np.ndarray:
    """Symmetrised oracle gains × window-mean nominal weight, (n, n); ``contact`` (T, n): drop
    the frames of a robot's equations in which it touches another (:func:`touching`)."""
    sl = slice(start, start + length)
    pos = states[sl, :, :2]
    acc = (pos[2:] - 2 * pos[1:-1] + pos[:-2]) / dt**2
    vel = (pos[2:] - pos[:-2]) / (2 * dt)
    f = terms[sl]
    f = (1 - BLEND) * f[:-2] + BLEND * f[1:-1]
    t, n = acc.shape[:2]
    keep = np.ones((t, n), bool)
    if contact is not None:  # the three frames of each second difference
        c = contact[sl]
        keep = ~(c[2:] | c[1:-1] | c[:-2])
    gains = np.zeros((n, n))
    for i in range(n):
        cand = np.flatnonzero(nominal[sl].max(0)[i] > 0)
        if cand.size == 0 or keep[:, i].sum() < 3:
            continue
        ones = np.zeros((t, 2, 2))
        ones[:, 0, 0] = ones[:, 1, 1] = 1.0
        own = np.concatenate([ones, pos[1:-1, i, None], vel[:, i, None]], axis=1)
        rows = keep[:, i]
        x = (
            np.concatenate([f[rows, i][:, cand], own[rows]], axis=1)
            .transpose(0, 2, 1)
            .reshape(-1, cand.size + 4)
        )
        g = x.T @ x + 1e-8 * np.trace(x.T @ x) / x.shape[1] * np.eye(x.shape[1])
        gains[i, cand] = np.linalg.solve(g, x.T @ acc[rows, i].reshape(-1))[: cand.size]
    return 0.5 * (gains + gains.T) * nominal[sl].mean(0)


COLUMNS = (
    ("oracle", "oracle regression (knows the law)"),
    ("oracle_no_contact", "oracle, contact frames dropped"),
    ("contact_frames", "robot-frames in contact"),
    ("linked_touching", "linked share of touching pairs"),
    ("neg_mean_distance", "neg_mean_distance"),
)


def run_arrays(run) -> tuple:
    """What every cell of one episode reads: the law terms, pair distances and contacts."""
    states, _, _, cfg = run
    dist = pair_distances(states)
    return law_terms(states, cfg), dist, touching(dist, cfg.robot_radius)


def cell_scores(run, arrays, start: int, length: int) -> dict[str, float]:
    """F1@|E| of the oracles and of distance ranking, and the window's contact shares;
    ``arrays`` = :func:`run_arrays` of ``run``."""
    states, graphs, nominal, cfg = run
    terms, dist, contact = arrays
    sl = slice(start, start + length)
    truth = torch.from_numpy((graphs[sl].mean(0) > 0.1) * 1.0)[None]
    window = torch.from_numpy(states[sl, :, :2].transpose(1, 0, 2))
    preds = {
        "oracle": oracle_scores(states, nominal, terms, start, length, cfg.dt),
        "oracle_no_contact": oracle_scores(states, nominal, terms, start, length, cfg.dt, contact),
        "neg_mean_distance": baselines.neg_mean_distance(window).numpy(),
    }
    out = {k: float(metrics.f1_at_k(torch.from_numpy(v)[None], truth)) for k, v in preds.items()}
    iu = np.triu_indices(states.shape[1], 1)
    touched = dist[sl].min(0)[iu] < 2 * CONTACT * cfg.robot_radius  # pairs touching in the window
    linked = float(truth[0].numpy()[iu][touched].mean()) if touched.any() else float("nan")
    return {**out, "contact_frames": float(contact[sl].mean()), "linked_touching": linked}


def _cell(key: str, value: float) -> str:
    """One table cell: a percentage for the contact share, a dash where no pair touched."""
    if key == "contact_frames":
        return f"{100 * value:.1f} %"
    return "–" if np.isnan(value) else f"{value:.3f}"


def _mean(values: list[float]) -> float:
    """Mean of the finite values (NaN when none is: no pair touched in any episode)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def main() -> None:
    """Every configuration × 2 seeds × start × length; prints and writes the table."""
    start_time = time.perf_counter()
    rows = []
    for c, (name, options) in enumerate(FLOCKING_CONFIGS.items()):
        runs = [episode(options, seed=4000 + 10 * c + e) for e in range(2)]
        arrays = [run_arrays(run) for run in runs]
        for start, length in ((0, 10), (0, 25), (0, 50), (0, 100), (50, 50), (50, 100)):
            got = [
                cell_scores(run, arr, start, length) for run, arr in zip(runs, arrays, strict=True)
            ]
            rows.append(
                (
                    name,
                    start,
                    length,
                    {k: float(_mean([g[k] for g in got])) for k, _ in COLUMNS},
                )
            )
            print(rows[-1], flush=True)
    lines = [
        "# Flocking with persistent outages: what motion can decide",
        "",
        "`.venv/bin/python scripts/flocking_outage_oracle.py` "
        f"({time.perf_counter() - start_time:.0f} s): "
        "n = 50, 20 % of all pairs down for the whole episode, 2 episodes per configuration; "
        "F1@|E| against the degraded graph (edges: window-mean weight > 0.1); a robot is in "
        f"contact when another centre is within {CONTACT} × 2 radii.",
        "",
        "| configuration | start | window | " + " | ".join(t for _, t in COLUMNS) + " |",
        "|---|---|---|" + "---|" * len(COLUMNS),
    ]
    for name, start, length, v in rows:
        cells = [_cell(k, v[k]) for k, _ in COLUMNS]
        lines.append(f"| {name} | {start} | {length} | " + " | ".join(cells) + " |")
    out = ROOT / "benchmarks/results/flocking_outage_oracle.md"
    out.write_text("\n".join(lines) + "\n")
    print("wrote", out)


if __name__ == "__main__":
    main()
