"""Episode draws: which scripted episode (robot count, seed, options) a window comes from.

Every draw takes an explicit ``np.random.Generator``, so an episode is a pure function of the
seed it was drawn from.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import envs
from training.core.checks import (
    env_options_work,
    need,
    need_counts,
    need_int,
    need_range,
    team_fits,
)
from training.core.config import EnvName

__all__ = [
    "Episode",
    "EpisodeConfig",
    "check_episodes",
    "draw_episode",
    "draw_team",
    "make_env",
    "persistent_outages",
]


@dataclass(frozen=True)
class EpisodeConfig:
    """How training episodes are randomised (all draws from the run's one seed)."""

    n_robots: tuple[int, ...] = (10, 20, 30)
    """Robot counts drawn per episode (a new env instance is built when the count changes)."""
    desired_distance: tuple[float, float] = (0.6, 1.0)
    """Flocking: desired inter-robot distance range, metres (uniform draw per episode)."""
    spawn_size: tuple[float, float] = (2.0, 5.0)
    """Flocking: side of the square spawn box range, metres (uniform draw per episode)."""
    edge_probability: tuple[float, float] = (0.1, 0.4)
    """Formation: Erdős–Rényi edge probability range (uniform draw per episode)."""
    max_cycles: int = 150
    """Env steps per episode (150 × 0.04 s = the paper's 6 s flocking episodes)."""


@dataclass(frozen=True)
class Episode:
    """One scripted episode: robot count, reset seed, reset options, constructor overrides."""

    n_robots: int
    seed: int
    options: dict
    env_kwargs: dict[str, Any] = field(default_factory=dict)


def draw_episode(env_name: EnvName, cfg: EpisodeConfig, rng: np.random.Generator) -> Episode:
    """Draw an episode's robot count, seed and options from ``rng``."""
    n = int(rng.choice(np.asarray(cfg.n_robots)))
    seed = int(rng.integers(2**31 - 1))
    if env_name == "flocking":
        options = {
            "desired_distance": float(rng.uniform(*cfg.desired_distance)),
            "spawn_size": float(rng.uniform(*cfg.spawn_size)),
        }
    else:
        options = {"p": float(rng.uniform(*cfg.edge_probability))}
    return Episode(n_robots=n, seed=seed, options=options)


def persistent_outages(
    n: int, fraction: float, rng: np.random.Generator
) -> list[tuple[int, int, int, int]]:
    """A random ``fraction`` of all robot pairs, each down for the whole episode."""
    i, j = np.triu_indices(n, 1)
    k = round(fraction * i.size)
    chosen = np.sort(rng.choice(i.size, size=k, replace=False))
    forever = 2**31 - 1
    return [(int(i[c]), int(j[c]), 0, forever) for c in chosen]


def draw_team(
    env_name: EnvName, cfg: EpisodeConfig, rng: np.random.Generator, count: int
) -> list[Episode]:
    """``count`` episodes run side by side: one robot count, independent seeds and options.

    With ``count = 1`` this is exactly `draw_episode`.
    """
    first = draw_episode(env_name, cfg, rng)
    rest = [draw_episode(env_name, cfg, rng) for _ in range(count - 1)]
    return [first, *(dataclasses.replace(e, n_robots=first.n_robots) for e in rest)]


def make_env(env_name: EnvName, n_robots: int, max_cycles: int, **env_kwargs: Any):
    """Build the env (constructor overrides ``env_kwargs``) and its scripted policy."""
    if env_name == "flocking":
        env = envs.FlockingEnv(n_robots, max_cycles=max_cycles, **env_kwargs)
        return env, envs.FlockingPolicy()
    return envs.FormationEnv(n_robots, max_cycles=max_cycles, **env_kwargs), envs.FormationPolicy()


def check_episodes(env: str, ep: EpisodeConfig, *, spawns: bool = True) -> None:
    """The training-episode draw of ``env``: robot counts and both ends of every range.

    Args:
        env: ``flocking`` or ``formation``.
        ep: the episode randomisation.
        spawns: whether the episodes run an env (False for the Gaussian sampler, which
            places no robot).
    """
    prefix = "episodes"
    need(env in ("flocking", "formation"), "env", env, "'flocking' or 'formation'")
    need_counts(f"{prefix}.n_robots", ep.n_robots)
    need_range(f"{prefix}.desired_distance", ep.desired_distance, 1e-6, math.inf)
    need_range(f"{prefix}.spawn_size", ep.spawn_size, 1e-6, math.inf)
    need_range(f"{prefix}.edge_probability", ep.edge_probability, 0.0, 1.0)
    need_int(f"{prefix}.max_cycles", ep.max_cycles, 1)
    if not spawns:
        return
    if env == "flocking":
        for name in ("desired_distance", "spawn_size"):
            for end in getattr(ep, name):
                env_options_work(env, f"{prefix}.{name}", getattr(ep, name), **{name: end})
        team_fits(env, f"{prefix}.n_robots", max(ep.n_robots), min(ep.spawn_size))
    else:
        team_fits(env, f"{prefix}.n_robots", max(ep.n_robots), None)
