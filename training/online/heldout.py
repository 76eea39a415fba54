"""The fixed held-out set of online training: other robot counts and densities than training.

Its windows are made by :mod:`training.windows` (the one road for windows) and scored by
:func:`training.core.heldout.evaluate`."""

from __future__ import annotations

import numpy as np
import torch

from training.core.config import EnvName, Target
from training.core.heldout import WindowBatch
from training.online.config import EvalConfig
from training.windows import Episode, collect_windows

__all__ = ["build_heldout"]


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
