"""The paper's Gaussian window source: an Erdős–Rényi graph G(n, p) and ``x ~ N(0, L⁺ + σI)``."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

import envs

__all__ = ["gaussian_batch", "gaussian_window"]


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
