"""Window collection: scripted episodes run through :class:`envs.TrajectoryWindow`.

:class:`EpisodeStream` is the one loop that steps a scripted episode and cuts its windows
(``TrajectoryWindow`` is the one place windows are cut from envs); :func:`episode_windows`,
:func:`collect_windows` and :func:`record_episode` gather its windows, and :class:`Team` runs
several episodes side by side for online training. Two sources: ``positions`` (robot positions,
m) and ``formation_errors`` (positions minus the formation slots, m; FormationEnv only).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

import envs
from training.core.config import EnvName, Target
from training.windows.episodes import Episode, make_env

__all__ = [
    "EpisodeRecord",
    "EpisodeStream",
    "Source",
    "Team",
    "collect_windows",
    "episode_windows",
    "record_episode",
]

Source = Literal["positions", "formation_errors"]
"""What a window holds: robot positions, or positions minus formation slots (formation)."""


def _reference(env: Any, source: Source) -> np.ndarray | None:
    """(n, 1, 2) positions subtracted from every window of ``source`` (None: nothing)."""
    if source == "positions":
        return None
    if source != "formation_errors":
        raise ValueError(f"source must be 'positions' or 'formation_errors', got {source!r}")
    if not isinstance(env, envs.FormationEnv):
        raise ValueError(f"source 'formation_errors' needs a FormationEnv, got {type(env)!r}")
    return env.formation_targets()[:, None, :]


class EpisodeStream:
    """One scripted episode through a :class:`envs.TrajectoryWindow`, reset and ready to step.

    Args:
        env_name: which env.
        episode: robot count, seed, reset options and constructor overrides.
        length: window length d, env steps (the reset state counts as the first one).
        max_cycles: the episode's length, env steps.
        target: the window's target graph, ``mean`` or ``last``.
        source: ``positions`` or ``formation_errors`` (applied to the position columns).
        state_dims: the joint-state columns a window holds (x, y by default; 2, 3: velocity).

    Attributes:
        env: the base env (after reset: its graph, slots and ``dt`` are readable).
    """

    def __init__(
        self,
        env_name: EnvName,
        episode: Episode,
        *,
        length: int,
        max_cycles: int,
        target: Target = "mean",
        source: Source = "positions",
        state_dims: tuple[int, ...] = (0, 1),
    ) -> None:
        self.env, self._policy = make_env(
            env_name, episode.n_robots, max_cycles, **episode.env_kwargs
        )
        self._win = envs.TrajectoryWindow(
            self.env, length=length, target=target, state_dims=state_dims
        )
        self._win.reset(seed=episode.seed, options=episode.options)
        self._ref = _reference(self.env, source)
        self.max_cycles = max_cycles

    def windows(self, ends: Iterable[int] | None = None) -> Iterator[tuple[int, Any, Any]]:
        """Step the episode; yield ``(t, states (n, d, s), target (n, n))`` after step ``t``.

        Args:
            ends: env steps after which a window is taken (None: every step once the window
                is full); steps before the window is full are skipped.
        """
        take = None if ends is None else {int(t) for t in ends}
        last = self.max_cycles if take is None else min(max(take, default=0), self.max_cycles)
        for t in range(1, last + 1):
            self._step()
            if (take is None or t in take) and self._win.ready:
                states, adj = self._win.window()
                if self._ref is not None:
                    states[..., :2] -= self._ref
                yield t, states, adj
            if not self._win.agents:
                break

    def record(self) -> tuple[np.ndarray, np.ndarray]:
        """Step through the whole episode; its last window (n, d, s) and the (d, n, n) graphs
        of that window's states."""
        for _ in range(self.max_cycles):
            self._step()
        states, _ = self._win.window()
        if self._ref is not None:
            states[..., :2] -= self._ref
        return states, self._win.graphs()

    def close(self) -> None:
        """Close the env."""
        self.env.close()

    def _step(self) -> None:
        self._win.step(self._policy(self.env))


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
    """Every window of one :class:`EpisodeStream` ending at ``ends`` (None: every step).

    Returns:
        states (W, n, length, 2) and targets (W, n, n), float64.
    """
    stream = EpisodeStream(
        env_name, episode, length=length, max_cycles=max_cycles, target=target, source=source
    )
    cut = list(stream.windows(ends))
    stream.close()
    if not cut:
        raise ValueError(f"no window of length {length} ended at the requested steps {ends!r}")
    return np.stack([s for _, s, _ in cut]), np.stack([a for _, _, a in cut])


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

    The episode is an :class:`EpisodeStream` whose window holds the reset state and every
    step (length ``steps + 1``), so it is the same cut as :func:`episode_windows`.
    """
    stream = EpisodeStream(env_name, episode, length=steps + 1, max_cycles=steps, source=source)
    states, graphs = stream.record()
    stream.close()
    return EpisodeRecord(states, graphs)


class Team:
    """Episodes of one robot count run side by side, one window of each per step.

    The envs are kept while the robot count stays (``possible_agents`` is fixed per instance)
    and rebuilt when it changes; every episode gets a fresh :class:`envs.TrajectoryWindow`.

    Args:
        env_name: which env.
        length: window length d, env steps.
        target: the window's target graph, ``mean`` or ``last``.
        max_cycles: each episode's length, env steps.
    """

    def __init__(self, env_name: EnvName, *, length: int, target: Target, max_cycles: int) -> None:
        self.env_name, self.length, self.target = env_name, length, target
        self.max_cycles = max_cycles
        self._members: list[tuple[Any, Any]] = []  # (env, policy)
        self._wins: list[envs.TrajectoryWindow] = []

    def start(self, episodes: Sequence[Episode]) -> None:
        """Reset for ``episodes`` (one robot count), building new envs if the count changed."""
        n = episodes[0].n_robots
        if not self._members or self._members[0][0].n_robots != n:
            self.close()
            self._members = [make_env(self.env_name, n, self.max_cycles) for _ in episodes]
        self._wins = []
        for (env, _), episode in zip(self._members, episodes, strict=True):
            win = envs.TrajectoryWindow(env, length=self.length, target=self.target)
            win.reset(seed=episode.seed, options=episode.options)
            self._wins.append(win)

    @property
    def running(self) -> bool:
        """Whether the episodes have steps left."""
        return bool(self._wins and self._wins[0].agents)

    @property
    def ready(self) -> bool:
        """Whether the windows are full (``length`` states buffered since the reset)."""
        return self._wins[0].ready

    @property
    def env(self) -> Any:
        """The first episode's env (what the Rerun views draw)."""
        return self._members[0][0]

    def step(self) -> None:
        """One env step of every episode under its scripted policy."""
        for (env, policy), win in zip(self._members, self._wins, strict=True):
            win.step(policy(env))

    def windows(self) -> tuple[np.ndarray, np.ndarray]:
        """Every episode's current window: states (B, n, d, 2) and targets (B, n, n)."""
        cut = [win.window() for win in self._wins]
        return np.stack([s for s, _ in cut]), np.stack([a for _, a in cut])

    def close(self) -> None:
        """Close the envs."""
        for env, _ in self._members:
            env.close()
        self._members, self._wins = [], []
