"""The one road for windows: episode draws, window sources and window collection.

Every trajectory window the project trains or evaluates on is made here:

* **env windows** (:func:`episode_windows`, :func:`collect_windows`, :func:`record_episode`):
  a scripted episode run through :class:`envs.TrajectoryWindow` — the one place windows are cut
  from envs — with one of two sources: ``positions`` (robot positions, m) or
  ``formation_errors`` (positions minus the formation slots, m; FormationEnv only);
* **Gaussian windows** (:func:`gaussian_window`, :func:`gaussian_batch`): the paper's sampler,
  an Erdős–Rényi graph G(n, p) and ``x ~ N(0, L⁺ + σI)``.

Episodes are drawn by :func:`draw_episode` from an explicit generator, so every window is a pure
function of its seed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

import envs

from .config import EnvName, EpisodeConfig, Target

Source = Literal["positions", "formation_errors"]
"""What a window holds: robot positions, or positions minus formation slots (formation)."""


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


def _reference(env: Any, source: Source) -> np.ndarray | None:
    """(n, 1, 2) positions subtracted from every window of ``source`` (None: nothing)."""
    if source == "positions":
        return None
    if source != "formation_errors":
        raise ValueError(f"source must be 'positions' or 'formation_errors', got {source!r}")
    if not isinstance(env, envs.FormationEnv):
        raise ValueError(f"source 'formation_errors' needs a FormationEnv, got {type(env)!r}")
    return env.formation_targets()[:, None, :]


def episode_windows(
    env_name: EnvName,
    episode: Episode,
    *,
    length: int,
    target: Target,
    ends: Iterable[int] | None,
    max_cycles: int,
    source: Source = "positions",
) -> tuple[np.ndarray, np.ndarray]:
    """Run one scripted episode through :class:`envs.TrajectoryWindow` and cut windows.

    Args:
        env_name: which env.
        episode: robot count, seed, reset options and constructor overrides.
        length: window length d, env steps (the reset state counts as the first one).
        target: the window's target graph, ``mean`` or ``last``.
        ends: env steps after which a window is taken (None: every step once the window is
            full); steps before the window is full are skipped.
        max_cycles: the episode's length, env steps.
        source: ``positions`` or ``formation_errors``.

    Returns:
        states (W, n, length, 2) and targets (W, n, n), float64.
    """
    env, policy = make_env(env_name, episode.n_robots, max_cycles, **episode.env_kwargs)
    win = envs.TrajectoryWindow(env, length=length, target=target)
    win.reset(seed=episode.seed, options=episode.options)
    ref = _reference(env, source)
    take = None if ends is None else set(int(t) for t in ends)
    last = max_cycles if take is None else min(max(take, default=0), max_cycles)
    states, adjs = [], []
    for t in range(1, last + 1):
        win.step(policy(env))
        if (take is None or t in take) and win.ready:
            s, a = win.window()
            states.append(s if ref is None else s - ref)
            adjs.append(a)
        if not win.agents:
            break
    env.close()
    if not states:
        raise ValueError(f"no window of length {length} ended at the requested steps {ends!r}")
    return np.stack(states), np.stack(adjs)


def collect_windows(
    env_name: EnvName,
    episode: Episode,
    *,
    length: int,
    target: Target,
    count: int | None,
    max_cycles: int,
    source: Source = "positions",
) -> tuple[np.ndarray, np.ndarray]:
    """Run one scripted episode and take ``count`` windows evenly spaced in time (None: all).

    Returns:
        states (W, n, length, 2) and targets (W, n, n), float64.
    """
    ends = None
    if count is not None:
        ends = np.linspace(length - 1, max_cycles, count).round().astype(int).tolist()
    return episode_windows(
        env_name,
        episode,
        length=length,
        target=target,
        ends=ends,
        max_cycles=max_cycles,
        source=source,
    )


@dataclass(frozen=True)
class EpisodeRecord:
    """A whole scripted episode, to cut sub-windows from in memory.

    Attributes:
        states: (n, T, 2) the source's states after reset and after every step, m.
        graphs: (T, n, n) the ground-truth graph at each of those states.
    """

    states: np.ndarray
    graphs: np.ndarray

    def window(self, start: int, length: int, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Frames ``start, start + stride, …`` (``length`` of them) and their mean graph.

        Returns:
            states (n, length, 2) and the mean graph over the window's frames (n, n).
        """
        stop = start + (length - 1) * stride + 1
        if start < 0 or length < 1 or stride < 1 or stop > self.states.shape[1]:
            raise ValueError(
                f"window start={start}, length={length}, stride={stride} does not fit an "
                f"episode of {self.states.shape[1]} states"
            )
        frames = slice(start, stop, stride)
        return self.states[:, frames].copy(), self.graphs[frames].mean(axis=0)


def record_episode(
    env_name: EnvName, episode: Episode, *, steps: int, source: Source = "positions"
) -> EpisodeRecord:
    """Run ``steps`` env steps of a scripted episode and keep every state and graph.

    The episode goes through a :class:`envs.TrajectoryWindow` of length ``steps + 1`` (the
    reset state and every step), so it is the same cut as :func:`episode_windows`.
    """
    env, policy = make_env(env_name, episode.n_robots, steps, **episode.env_kwargs)
    win = envs.TrajectoryWindow(env, length=steps + 1, target="mean")
    win.reset(seed=episode.seed, options=episode.options)
    ref = _reference(env, source)
    for _ in range(steps):
        win.step(policy(env))
    states, _ = win.window()
    graphs = win.graphs()
    env.close()
    return EpisodeRecord(states if ref is None else states - ref, graphs)


def gaussian_window(
    n: int, p: float, samples: int, sigma: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """The paper's sampler: an ER(n, p) graph and ``samples`` draws of ``x ~ N(0, L⁺ + σI)``.

    Returns:
        states (n, samples, 2) and the binary adjacency (n, n), float64.
    """
    adj = envs.erdos_renyi(n, p, rng)
    return envs.sample_formation_signals(adj, samples, sigma=sigma, rng=rng), adj


def gaussian_batch(
    rng: np.random.Generator, n: int, ps: Iterable[float], samples: int, sigma: float
) -> tuple[np.ndarray, np.ndarray]:
    """One :func:`gaussian_window` per edge probability in ``ps`` (graphs first, then signals,
    in that order from ``rng``), stacked: (B, n, samples, 2) and (B, n, n)."""
    adjs = [envs.erdos_renyi(n, p, rng) for p in ps]
    xs = [envs.sample_formation_signals(a, samples, sigma=sigma, rng=rng) for a in adjs]
    return np.stack(xs), np.stack(adjs)


__all__ = [
    "Episode",
    "EpisodeRecord",
    "Source",
    "collect_windows",
    "draw_episode",
    "draw_team",
    "episode_windows",
    "gaussian_batch",
    "gaussian_window",
    "make_env",
    "persistent_outages",
    "record_episode",
]
