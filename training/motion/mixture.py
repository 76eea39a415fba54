"""Training windows for the motion-aware identifier: a seeded mix of three sources.

* ``physical``: FormationEnv under its consensus controller (randomised n, p, gains, process
  noise and slot ring), formation errors, windows of 200–5000 env steps taken every 1st, 2nd
  or 5th frame; target = the (constant) formation graph;
* ``flocking``: FlockingEnv under the Olfati-Saber controller with persistent link outages
  (a random fraction of all robot pairs cannot communicate for the whole episode), positions,
  windows of 10–100 steps; target = the mean degraded graph over the window's frames;
* ``transient``: FormationEnv without process noise, from the spawn onto the slots, with light
  to heavy damping (under-damped springs to nearly first-order consensus), 40–200 frames taken
  every 1st to 20th step; target = the formation graph;
* ``gaussian``: the paper's sampler (ER graph, ``x ~ N(0, L⁺ + σI)``, 2000–10000 samples).

Env episodes are recorded once into a pool (:func:`training.windows.record_episode`) and cut
into many windows; each pool is keyed by robot count, so a batch shares n and d. Every draw comes
from one ``np.random.Generator``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from training.windows import (
    Episode,
    EpisodeRecord,
    gaussian_batch,
    persistent_outages,
    record_episode,
)

__all__ = ["MixtureConfig", "WindowMixture"]


@dataclass(frozen=True)
class MixtureConfig:
    """What the motion identifier is trained on (ranges are inclusive, drawn uniformly)."""

    weights: tuple[float, float, float, float] = (0.35, 0.15, 0.3, 0.2)
    """Probability of a batch from the physical, transient, flocking and gaussian sources."""
    physical_robots: tuple[int, ...] = (10, 20, 30, 40, 50, 60)
    """Physical: robot counts of the episode pool."""
    physical_episodes: int = 6
    """Physical: pool episodes per robot count."""
    physical_steps: int = 5100
    """Physical: env steps recorded per episode (the first ``physical_burn_in`` are dropped)."""
    physical_burn_in: int = 100
    """Physical: steps before any window starts (the robots settle onto their slots)."""
    physical_window: tuple[int, int] = (200, 5000)
    """Physical: window span in env steps (log-uniform)."""
    physical_strides: tuple[int, ...] = (1, 2, 5)
    """Physical: frame spacings (every k-th env step)."""
    physical_p: tuple[float, float] = (0.05, 0.45)
    """Physical: Erdős–Rényi edge probability."""
    physical_stiffness: tuple[float, float] = (0.5, 2.0)
    """Physical: k_p, 1/s² (log-uniform)."""
    physical_damping: tuple[float, float] = (1.0, 4.0)
    """Physical: k_d, 1/s."""
    physical_anchor: tuple[float, float] = (0.2, 1.0)
    """Physical: ε_a (relative pull to the own slot)."""
    physical_noise: tuple[float, float] = (1.0, 8.0)
    """Physical: process-noise std, m/s² (log-uniform)."""
    physical_radius: tuple[float, float] = (2.0, 5.0)
    """Physical: radius of the ring of formation slots, m."""
    transient_robots: tuple[int, ...] = (5, 10, 20, 30)
    """Transient: robot counts of the episode pool."""
    transient_episodes: int = 8
    """Transient: pool episodes per robot count."""
    transient_steps: int = 1500
    """Transient: env steps recorded per episode (from the spawn)."""
    transient_window: tuple[int, int] = (40, 200)
    """Transient: window length in frames."""
    transient_strides: tuple[int, ...] = (1, 2, 5, 10, 20)
    """Transient: frame spacings."""
    transient_damping: tuple[float, float] = (0.0, 6.0)
    """Transient: k_d, 1/s (0: undamped springs; large: nearly first-order consensus)."""
    transient_anchor: tuple[float, float] = (0.0, 0.5)
    """Transient: ε_a."""
    transient_stiffness: tuple[float, float] = (0.5, 4.0)
    """Transient: k_p, 1/s² (log-uniform)."""
    transient_spawn: tuple[float, float] = (2.0, 6.0)
    """Transient: side of the spawn square, m."""
    flocking_robots: tuple[int, ...] = (10, 20, 30, 40, 50)
    """Flocking: robot counts of the episode pool."""
    flocking_episodes: int = 24
    """Flocking: pool episodes per robot count."""
    flocking_steps: int = 150
    """Flocking: env steps per episode (6 s)."""
    flocking_window: tuple[int, int] = (10, 100)
    """Flocking: window length in frames."""
    flocking_strides: tuple[int, ...] = (1, 2)
    """Flocking: frame spacings."""
    flocking_outages: tuple[float, float] = (0.0, 0.3)
    """Flocking: fraction of robot pairs whose link is down for the whole episode."""
    flocking_desired_distance: tuple[float, float] = (0.6, 1.0)
    """Flocking: desired inter-robot distance, m."""
    flocking_spawn: tuple[float, float] = (2.0, 5.0)
    """Flocking: side of the spawn square, m."""
    gaussian_robots: tuple[int, int] = (10, 60)
    """Gaussian: robot count."""
    gaussian_p: tuple[float, float] = (0.1, 0.4)
    """Gaussian: edge probability."""
    gaussian_samples: tuple[int, int] = (2000, 10000)
    """Gaussian: samples per window (log-uniform)."""
    gaussian_sigma: float = 0.1
    """Gaussian: isotropic variance added to L⁺."""
    refresh_every: int = 200
    """Batches between replacing one pool episode of each source by a fresh one (0: never)."""


def _log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(math.exp(rng.uniform(math.log(low), math.log(high))))


class WindowMixture:
    """Seeded batches of training windows from the three sources of :class:`MixtureConfig`.

    Args:
        cfg: the mix.
        rng: the one generator of every draw (pools, windows, Gaussian graphs).
    """

    def __init__(self, cfg: MixtureConfig, rng: np.random.Generator) -> None:
        self.cfg, self.rng = cfg, rng
        self.batches = 0
        self.physical = {n: [self._physical(n) for _ in range(cfg.physical_episodes)]
                         for n in cfg.physical_robots}  # fmt: skip
        self.transient = {n: [self._transient(n) for _ in range(cfg.transient_episodes)]
                          for n in cfg.transient_robots}  # fmt: skip
        self.flocking = {n: [self._flocking(n) for _ in range(cfg.flocking_episodes)]
                         for n in cfg.flocking_robots}  # fmt: skip

    def _physical(self, n: int) -> EpisodeRecord:
        cfg, rng = self.cfg, self.rng
        kwargs = {
            "p": float(rng.uniform(*cfg.physical_p)),
            "stiffness": _log_uniform(rng, *cfg.physical_stiffness),
            "damping_gain": float(rng.uniform(*cfg.physical_damping)),
            "anchor_gain": float(rng.uniform(*cfg.physical_anchor)),
            "process_noise_std": _log_uniform(rng, *cfg.physical_noise),
            "formation_radius": float(rng.uniform(*cfg.physical_radius)),
        }
        episode = Episode(n, int(rng.integers(2**31 - 1)), {}, kwargs)
        return record_episode(
            "formation", episode, steps=cfg.physical_steps, source="formation_errors"
        )

    def _transient(self, n: int) -> EpisodeRecord:
        cfg, rng = self.cfg, self.rng
        kwargs = {
            "p": float(rng.uniform(*cfg.physical_p)),
            "stiffness": _log_uniform(rng, *cfg.transient_stiffness),
            "damping_gain": float(rng.uniform(*cfg.transient_damping)),
            "anchor_gain": float(rng.uniform(*cfg.transient_anchor)),
            "process_noise_std": 0.0,
            "formation_radius": float(rng.uniform(*cfg.physical_radius)),
            "spawn_size": float(rng.uniform(*cfg.transient_spawn)),
        }
        episode = Episode(n, int(rng.integers(2**31 - 1)), {}, kwargs)
        return record_episode(
            "formation", episode, steps=cfg.transient_steps, source="formation_errors"
        )

    def _flocking(self, n: int) -> EpisodeRecord:
        cfg, rng = self.cfg, self.rng
        options = {
            "desired_distance": float(rng.uniform(*cfg.flocking_desired_distance)),
            "spawn_size": float(rng.uniform(*cfg.flocking_spawn)),
            "outages": persistent_outages(n, float(rng.uniform(*cfg.flocking_outages)), rng),
        }
        episode = Episode(n, int(rng.integers(2**31 - 1)), options)
        return record_episode("flocking", episode, steps=cfg.flocking_steps)

    def _refresh(self) -> None:
        rng = self.rng
        n = int(rng.choice(list(self.physical)))
        self.physical[n][int(rng.integers(len(self.physical[n])))] = self._physical(n)
        n = int(rng.choice(list(self.transient)))
        self.transient[n][int(rng.integers(len(self.transient[n])))] = self._transient(n)
        n = int(rng.choice(list(self.flocking)))
        self.flocking[n][int(rng.integers(len(self.flocking[n])))] = self._flocking(n)

    def _cut(
        self, pool: list[EpisodeRecord], batch: int, frames: int, stride: int, first: int
    ) -> tuple[np.ndarray, np.ndarray]:
        rng = self.rng
        picks = rng.choice(len(pool), size=batch, replace=batch > len(pool))
        span = (frames - 1) * stride + 1
        out = []
        for k in picks:
            rec = pool[int(k)]
            start = int(rng.integers(first, rec.states.shape[1] - span + 1))
            out.append(rec.window(start, frames, stride))
        return np.stack([s for s, _ in out]), np.stack([a for _, a in out])

    def sample(self, batch: int) -> tuple[str, np.ndarray, np.ndarray]:
        """One batch: (source name, states (B, n, d, 2) float64, targets (B, n, n) float64)."""
        cfg, rng = self.cfg, self.rng
        self.batches += 1
        if cfg.refresh_every and self.batches % cfg.refresh_every == 0:
            self._refresh()
        w = np.asarray(cfg.weights, dtype=float)
        names = ("physical", "transient", "flocking", "gaussian")
        source = names[int(rng.choice(len(names), p=w / w.sum()))]
        if source == "physical":
            n = int(rng.choice(list(self.physical)))
            stride = int(rng.choice(cfg.physical_strides))
            steps = _log_uniform(rng, *cfg.physical_window)
            frames = max(3, int(steps) // stride)
            first = cfg.physical_burn_in
            states, target = self._cut(self.physical[n], batch, frames, stride, first)
        elif source == "transient":
            n = int(rng.choice(list(self.transient)))
            stride = int(rng.choice(cfg.transient_strides))
            frames = int(rng.integers(cfg.transient_window[0], cfg.transient_window[1] + 1))
            frames = min(frames, (cfg.transient_steps + 1 - 1) // stride + 1)
            states, target = self._cut(self.transient[n], batch, frames, stride, 0)
        elif source == "flocking":
            n = int(rng.choice(list(self.flocking)))
            stride = int(rng.choice(cfg.flocking_strides))
            frames = int(rng.integers(cfg.flocking_window[0], cfg.flocking_window[1] + 1))
            frames = min(frames, cfg.flocking_steps // stride)
            states, target = self._cut(self.flocking[n], batch, frames, stride, 0)
        else:
            n = int(rng.integers(cfg.gaussian_robots[0], cfg.gaussian_robots[1] + 1))
            ps = rng.uniform(*cfg.gaussian_p, size=batch).tolist()
            samples = int(_log_uniform(rng, *cfg.gaussian_samples))
            states, target = gaussian_batch(rng, n, ps, samples, cfg.gaussian_sigma)
        return source, states, target
