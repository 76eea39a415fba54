"""Episodes and windows: the training episode draw and the fixed held-out evaluation set."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch

import envs
from identifier import GraphIdentifier, metrics

from .config import EnvName, EpisodeConfig, EvalConfig, Target


@dataclass(frozen=True)
class Episode:
    """One randomised training episode: robot count, reset seed and reset options."""

    n_robots: int
    seed: int
    options: dict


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


def draw_team(
    env_name: EnvName, cfg: EpisodeConfig, rng: np.random.Generator, count: int
) -> list[Episode]:
    """``count`` episodes run side by side: one robot count, independent seeds and options.

    With ``count = 1`` this is exactly `draw_episode`.
    """
    first = draw_episode(env_name, cfg, rng)
    rest = [draw_episode(env_name, cfg, rng) for _ in range(count - 1)]
    return [first, *(dataclasses.replace(e, n_robots=first.n_robots) for e in rest)]


def make_env(env_name: EnvName, n_robots: int, max_cycles: int):  # -> (env, policy)
    """Build the env and its scripted policy."""
    if env_name == "flocking":
        return envs.FlockingEnv(n_robots, max_cycles=max_cycles), envs.FlockingPolicy()
    return envs.FormationEnv(n_robots, max_cycles=max_cycles), envs.FormationPolicy()


@dataclass(frozen=True)
class WindowBatch:
    """Held-out windows sharing one robot count.

    Attributes:
        states: (B, n, d, 2) positions, metres.
        target: (B, n, n) ground-truth adjacency over each window.
    """

    states: torch.Tensor
    target: torch.Tensor


def collect_windows(
    env_name: EnvName,
    episode: Episode,
    *,
    length: int,
    target: Target,
    count: int | None,
    max_cycles: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Run one scripted episode and take ``count`` windows evenly spaced in time (None: all).

    Returns:
        states (W, n, length, 2) and targets (W, n, n), float64.
    """
    env, policy = make_env(env_name, episode.n_robots, max_cycles)
    win = envs.TrajectoryWindow(env, length=length, target=target)
    win.reset(seed=episode.seed, options=episode.options)
    take = None
    if count is not None:
        take = set(np.linspace(length - 1, max_cycles, count).round().astype(int).tolist())
    states, adjs = [], []
    for t in range(1, max_cycles + 1):
        win.step(policy(env))
        if (take is None or t in take) and win.ready:
            s, a = win.window()
            states.append(s)
            adjs.append(a)
        if not win.agents:
            break
    env.close()
    return np.stack(states), np.stack(adjs)


def build_heldout(
    env_name: EnvName, cfg: EvalConfig, *, seed: int, length: int, target: Target, max_cycles: int
) -> list[WindowBatch]:
    """The fixed held-out set, one batch per robot count, a pure function of ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([seed + cfg.seed_offset, 2]))
    densities = cfg.desired_distance if env_name == "flocking" else cfg.edge_probability
    batches = []
    for n in cfg.n_robots:
        states, adjs = [], []
        for value in densities:
            if env_name == "flocking":
                options = {"desired_distance": float(value), "spawn_size": cfg.spawn_size}
            else:
                options = {"p": float(value)}
            episode = Episode(n_robots=n, seed=int(rng.integers(2**31 - 1)), options=options)
            s, a = collect_windows(
                env_name,
                episode,
                length=length,
                target=target,
                count=cfg.windows_per_episode,
                max_cycles=max_cycles,
            )
            states.append(s)
            adjs.append(a)
        batches.append(
            WindowBatch(
                states=torch.from_numpy(np.concatenate(states)),
                target=torch.from_numpy(np.concatenate(adjs)),
            )
        )
    return batches


@torch.no_grad()
def evaluate(
    model: GraphIdentifier, batches: list[WindowBatch], *, threshold: float
) -> dict[str, float]:
    """Held-out metrics, averaged over every window of every batch.

    Returns:
        mae, l1_sum, f1 (at ``threshold``), f1_at_k (F1@|E|), auroc, and l1_sum_empty,
        the l1_sum of predicting no edge at all: a model that does not beat it has not
        identified anything.
    """
    model.eval()
    param = next(model.parameters())
    sums: dict[str, float] = {}
    counts: dict[str, int] = {}
    for batch in batches:
        states = batch.states.to(param)
        target = batch.target.to(param)
        adj_hat = model(states)
        truth = (target > threshold).to(target.dtype) * target
        values = {
            "mae": metrics.mae(adj_hat, target),
            "l1_sum": metrics.l1_sum(adj_hat, target),
            "f1": metrics.f1(adj_hat, target, threshold=threshold),
            "f1_at_k": metrics.f1_at_k(adj_hat, truth),
            "auroc": metrics.auroc(adj_hat, truth),
            "l1_sum_empty": metrics.l1_sum(torch.zeros_like(target), target),
        }
        for key, value in values.items():
            finite = value[torch.isfinite(value)]  # AUROC is undefined for an edgeless window
            sums[key] = sums.get(key, 0.0) + float(finite.sum())
            counts[key] = counts.get(key, 0) + int(finite.numel())
    return {key: sums[key] / counts[key] if counts[key] else float("nan") for key in sums}
