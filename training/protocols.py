"""Test data of the evaluation protocols (paper section IV) and the methods scored on them.

A protocol yields :class:`Cell` s: a batch of trajectory windows sharing one robot count, with
their ground-truth graphs and the keys of the table cell they belong to. Everything is drawn
from explicit generators derived from one seed, so a protocol is a pure function of its config.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import torch

from identifier import GraphIdentifier, baselines

from .config import EvaluateConfig
from .windows import Episode, collect_windows, episode_windows, gaussian_batch

Method = Callable[[torch.Tensor], torch.Tensor]
"""(B, n, d, s) float64 trajectories -> (B, n, n) edge scores / weights."""

FLOCKING_CONFIGS: dict[str, dict[str, float]] = {
    "1: d=0.7, r=1.2": {"desired_distance": 0.7, "comm_radius": 1.2, "spawn_size": 5.0},
    "2: d=1.0, r=1.2": {"desired_distance": 1.0, "comm_radius": 1.2, "spawn_size": 5.0},
    "3: d=0.7, r=1.2, 2x2 m": {"desired_distance": 0.7, "comm_radius": 1.2, "spawn_size": 2.0},
}
"""The paper's three flocking test configurations (reset options of FlockingEnv)."""

DENSITY_BINS = (0.0, 0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0)
"""Edge-density bin edges (fraction of robot pairs with ground-truth weight > threshold)."""


@dataclass(frozen=True)
class Cell:
    """One table cell's test windows.

    Attributes:
        keys: the cell's coordinates, e.g. ``{"n": 50, "p": 0.2}``.
        states: (B, n, d, s) float64 trajectories (positions, metres).
        target: (B, n, n) float64 ground-truth weighted adjacency.
    """

    keys: dict[str, object]
    states: torch.Tensor
    target: torch.Tensor


def _rng(seed: int, *parts: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, 11, *parts]))


def gaussian_cell(
    n: int, p: float, graphs: int, samples: int, sigma: float, rng: np.random.Generator
) -> Cell:
    """``graphs`` ER(n, p) graphs with the paper's signals x ~ N(0, L⁺ + σI), d = ``samples``."""
    xs, adjs = gaussian_batch(rng, n, [p] * graphs, samples, sigma)
    return Cell({"n": n, "p": p}, torch.from_numpy(xs), torch.from_numpy(adjs))


def formation_cells(cfg: EvaluateConfig) -> Iterator[Cell]:
    """The formation protocol: n × p cells of Gaussian-sampler graphs (paper Fig. 3)."""
    for i, p in enumerate(cfg.p_values):
        for j, n in enumerate(cfg.n_values):
            yield gaussian_cell(n, p, cfg.graphs, cfg.samples, cfg.sigma, _rng(cfg.seed, 1, i, j))


def size_cells(cfg: EvaluateConfig) -> Iterator[Cell]:
    """Size generalisation: the formation sampler at the training sizes and at larger n."""
    for i, p in enumerate(cfg.size_p_values):
        for j, n in enumerate(cfg.size_n_values):
            count = max(2, cfg.graphs // 4) if n > 60 else cfg.graphs
            yield gaussian_cell(n, p, count, cfg.samples, cfg.sigma, _rng(cfg.seed, 2, i, j))


def flocking_episode(
    options: dict[str, float], n: int, steps: int, window: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Every ``window``-step window of one scripted flocking episode, target = mean graph.

    Returns:
        states (W, n, window, 2) and targets (W, n, n), float64.
    """
    episode = Episode(n_robots=n, seed=seed, options=dict(options))
    return collect_windows(
        "flocking", episode, length=window, target="mean", count=None, max_cycles=steps
    )


def flocking_cells(cfg: EvaluateConfig) -> Iterator[Cell]:
    """The flocking protocol: the three test configurations, windows binned by edge density."""
    for c, (name, options) in enumerate(FLOCKING_CONFIGS.items()):
        runs = [
            flocking_episode(
                options,
                cfg.flocking_robots,
                cfg.flocking_steps,
                cfg.window,
                int(_rng(cfg.seed, 3, c, e).integers(2**31 - 1)),
            )
            for e in range(cfg.flocking_episodes)
        ]
        states = np.concatenate([r[0] for r in runs])
        adjs = np.concatenate([r[1] for r in runs])
        n = adjs.shape[-1]
        iu = np.triu_indices(n, 1)
        density = (adjs[:, iu[0], iu[1]] > cfg.threshold).mean(-1)
        which = np.clip(np.digitize(density, DENSITY_BINS[1:-1]), 0, len(DENSITY_BINS) - 2)
        for b in np.unique(which):
            sel = which == b
            lo, hi = DENSITY_BINS[b], DENSITY_BINS[b + 1]
            keys: dict[str, object] = {
                "config": name,
                "density_bin": f"{lo:.2f}-{hi:.2f}",
                "density": float(density[sel].mean()),
            }
            yield Cell(keys, torch.from_numpy(states[sel]), torch.from_numpy(adjs[sel]))


def physical_cells(cfg: EvaluateConfig) -> Iterator[Cell]:
    """Physical formation: FormationEnv under its consensus controller, formation errors
    ``q − c`` over the last ``physical_window`` of ``physical_burn_in + physical_window`` steps."""
    steps = cfg.physical_burn_in + cfg.physical_window
    for i, p in enumerate(cfg.p_values):
        states, adjs = [], []
        for e in range(cfg.physical_episodes):
            episode = Episode(
                n_robots=cfg.physical_robots,
                seed=int(_rng(cfg.seed, 4, i, e).integers(2**31 - 1)),
                options={},
                env_kwargs={"p": p, "formation_radius": cfg.physical_formation_radius},
            )
            s, a = episode_windows(
                "formation",
                episode,
                length=cfg.physical_window,
                target="last",
                ends=[steps],
                max_cycles=steps + 1,
                source="formation_errors",
            )
            states.append(s[0])
            adjs.append(a[0])
        keys: dict[str, object] = {"n": cfg.physical_robots, "p": p}
        yield Cell(keys, torch.from_numpy(np.stack(states)), torch.from_numpy(np.stack(adjs)))


def identifier_method(model: GraphIdentifier, iterations: int, chunk: int = 4) -> Method:
    """The identifier as a method, solver capped at ``iterations``, run ``chunk`` windows at a
    time (bounds memory at d = 10⁴)."""
    model = model.eval()
    model.config = dataclasses.replace(model.config, solver_iterations=iterations)

    @torch.no_grad()
    def run(states: torch.Tensor) -> torch.Tensor:
        parts = [model(states[k : k + chunk]) for k in range(0, states.shape[0], chunk)]
        return torch.cat(parts).double()

    return run


def neg_mean_distance(states: torch.Tensor) -> torch.Tensor:
    """Ranking-only reference: ``exp(−mean_t ‖x_i − x_j‖)`` (pairs ranked by mean distance)."""
    dist = torch.linalg.vector_norm(states.unsqueeze(2) - states.unsqueeze(1), dim=-1).mean(-1)
    n = dist.shape[-1]
    return torch.exp(-dist) * (1 - torch.eye(n, dtype=dist.dtype))


def partial_correlation_centred(states: torch.Tensor) -> torch.Tensor:
    """|partial correlation| of the robot-centred signals, from the pseudo-inverse covariance.

    With x ~ N(0, L⁺ + σI) the constant mode has variance σ only, so the plain inverse of the
    covariance carries a 1/(nσ) constant in every entry (``baselines.partial_correlation`` then
    ranks pairs nearly at random); centring across robots and a pseudo-inverse give exactly
    ``L(I + σL)⁻¹``, the strongest linear-Gaussian reference for this sampler.
    """
    x = states - states.mean(dim=1, keepdim=True)
    x = x - x.mean(dim=2, keepdim=True)
    flat = x.flatten(start_dim=2)
    cov = flat @ flat.transpose(1, 2) / flat.shape[-1]
    prec = torch.linalg.pinv(cov, hermitian=True, rtol=1e-6)
    diag = torch.diagonal(prec, dim1=1, dim2=2).clamp_min(torch.finfo(prec.dtype).tiny)
    pcorr = (-prec / torch.sqrt(diag.unsqueeze(2) * diag.unsqueeze(1))).abs()
    n = pcorr.shape[-1]
    return pcorr * (1 - torch.eye(n, dtype=pcorr.dtype))


def baseline_methods(protocol: str, iterations: int) -> dict[str, Method]:
    """Every baseline of ``identifier.baselines`` with the protocol's settings, plus the
    ranking-by-distance reference and the empty graph."""
    flocking = protocol == "flocking"
    alpha, beta = (0.1, 1e-5) if flocking else (0.2, 1e-4)  # the paper's baseline values
    return {
        "paper_baseline": lambda x: baselines.paper_baseline(x, alpha, beta, iterations=iterations),
        "kalofolias": lambda x: baselines.kalofolias(x, iterations=iterations),
        "distance_threshold": lambda x: baselines.distance_threshold(x, radius=1.2),
        "neg_mean_distance": neg_mean_distance,
        "partial_correlation": baselines.partial_correlation,
        "partial_correlation_centred": partial_correlation_centred,
        "var1_least_squares": baselines.var1_least_squares,
        "empty": lambda x: x.new_zeros(x.shape[0], x.shape[1], x.shape[1]),
    }
