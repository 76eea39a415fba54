"""Test data of the evaluation protocols (paper section IV); the methods are in
:mod:`training.evaluation.methods`.

A protocol yields :class:`Cell` s: a batch of trajectory windows sharing one robot count, with
their ground-truth graphs and the keys of the table cell they belong to. Everything is drawn
from explicit generators derived from one seed, so a protocol is a pure function of its config.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch

from training.evaluation.config import EvaluateConfig
from training.windows import (
    Episode,
    collect_windows,
    gaussian_batch,
    persistent_outages,
    record_episode,
)

FLOCKING_CONFIGS: dict[str, dict[str, float]] = {
    "1: d=0.7, r=1.2": {"desired_distance": 0.7, "comm_radius": 1.2, "spawn_size": 5.0},
    "2: d=1.0, r=1.2": {"desired_distance": 1.0, "comm_radius": 1.2, "spawn_size": 5.0},
    "3: d=0.7, r=1.2, 2x2 m": {"desired_distance": 0.7, "comm_radius": 1.2, "spawn_size": 2.0},
}
"""The paper's three flocking test configurations (reset options of FlockingEnv)."""

__all__ = [
    "DENSITY_BINS",
    "FLOCKING_CONFIGS",
    "Cell",
    "flocking_cells",
    "flocking_episode",
    "formation_cells",
    "gaussian_cell",
    "outage_cells",
    "physical_cells",
    "size_cells",
]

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
    ``q − c``; a window-length curve: for every p, window length L (env steps, starting right
    after the burn-in) and frame spacing k, the window keeps every k-th of those L states."""
    steps = cfg.physical_burn_in + max(cfg.physical_windows)
    for i, p in enumerate(cfg.p_values):
        records = []
        for e in range(cfg.physical_episodes):
            episode = Episode(
                n_robots=cfg.physical_robots,
                seed=int(_rng(cfg.seed, 4, i, e).integers(2**31 - 1)),
                options={},
                env_kwargs={"p": p, "formation_radius": cfg.physical_formation_radius},
            )
            records.append(
                record_episode("formation", episode, steps=steps, source="formation_errors")
            )
        for length in cfg.physical_windows:
            for stride in cfg.physical_strides:
                frames = length // stride
                if frames < 3:
                    continue
                cut = [r.window(cfg.physical_burn_in + 1, frames, stride) for r in records]
                keys: dict[str, object] = {
                    "n": cfg.physical_robots,
                    "p": p,
                    "window": length,
                    "stride": stride,
                }
                yield Cell(
                    keys,
                    torch.from_numpy(np.stack([c[0] for c in cut])),
                    torch.from_numpy(np.stack([c[1] for c in cut])),
                )


def outage_cells(cfg: EvaluateConfig) -> Iterator[Cell]:
    """Flocking with persistent link outages: the paper's flocking configurations with
    ``outage_fraction`` of all robot pairs unable to communicate for the whole episode (the
    communication graph is then not the proximity graph); truth = the mean degraded graph over
    the window; a window-length curve from each start step."""
    steps = max(s + w for s in cfg.outage_starts for w in cfg.outage_windows) - 1
    for c, (name, options) in enumerate(FLOCKING_CONFIGS.items()):
        records = []
        for e in range(cfg.outage_episodes):
            rng = _rng(cfg.seed, 5, c, e)
            opts = {
                **options,
                "outages": persistent_outages(cfg.outage_robots, cfg.outage_fraction, rng),
            }
            episode = Episode(cfg.outage_robots, int(rng.integers(2**31 - 1)), opts)
            records.append(record_episode("flocking", episode, steps=steps))
        for start in cfg.outage_starts:
            for length in cfg.outage_windows:
                cut = [r.window(start, length) for r in records]
                keys: dict[str, object] = {"config": name, "start": start, "window": length}
                yield Cell(
                    keys,
                    torch.from_numpy(np.stack([x[0] for x in cut])),
                    torch.from_numpy(np.stack([x[1] for x in cut])),
                )
