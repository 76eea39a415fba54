"""The one road for windows: env windows, episode records, outages, the training mixture."""

from __future__ import annotations

import re

import numpy as np
import pytest

import envs
from training.motion.mixture import MixtureConfig, WindowMixture
from training.windows import (
    Episode,
    episode_windows,
    gaussian_batch,
    persistent_outages,
    record_episode,
)

OPTIONS = {"desired_distance": 0.8, "spawn_size": 3.0}


def test_record_cuts_the_same_windows_as_episode_windows() -> None:
    episode = Episode(12, 5, OPTIONS)
    states, adj = episode_windows(
        "flocking", episode, length=10, target="mean", ends=[30], max_cycles=30
    )
    rec = record_episode("flocking", episode, steps=30)
    assert rec.states.shape == (12, 31, 2) and rec.graphs.shape == (31, 12, 12)
    sub, mean = rec.window(21, 10)  # the states after steps 21 … 30
    assert np.array_equal(sub, states[0])
    assert np.allclose(mean, adj[0], atol=1e-15)


def test_formation_errors_are_positions_minus_slots() -> None:
    episode = Episode(8, 3, {}, {"p": 0.5, "formation_radius": 2.0})
    errors = record_episode("formation", episode, steps=12, source="formation_errors")
    positions = record_episode("formation", episode, steps=12)
    slots = envs.FormationEnv(8, formation_radius=2.0).formation_targets()
    assert np.allclose(errors.states, positions.states - slots[:, None, :], atol=1e-12)
    with pytest.raises(ValueError, match="'formation_errors' needs a FormationEnv"):
        record_episode("flocking", Episode(4, 0, {}), steps=3, source="formation_errors")


def test_record_window_strides_and_bounds() -> None:
    rec = record_episode("flocking", Episode(5, 1, OPTIONS), steps=20)
    sub, mean = rec.window(2, 4, stride=3)  # states 2, 5, 8, 11
    assert np.array_equal(sub, rec.states[:, [2, 5, 8, 11]])
    assert np.allclose(mean, rec.graphs[[2, 5, 8, 11]].mean(0))
    message = "window start=10, length=5, stride=3 does not fit an episode of 21 states"
    with pytest.raises(ValueError, match=re.escape(message)):
        rec.window(10, 5, stride=3)


def test_persistent_outages_take_the_links_down_for_the_whole_episode() -> None:
    rng = np.random.default_rng(0)
    outages = persistent_outages(10, 0.2, rng)
    assert len(outages) == 9  # round(0.2 · 45)
    assert len({(i, j) for i, j, _, _ in outages}) == 9
    assert all(i < j and start == 0 for i, j, start, _ in outages)
    assert outages == persistent_outages(10, 0.2, np.random.default_rng(0))
    episode = Episode(10, 2, {"spawn_size": 1.5, "outages": outages})
    rec = record_episode("flocking", episode, steps=40)
    down = np.zeros((10, 10), dtype=bool)
    for i, j, _, _ in outages:
        down[i, j] = down[j, i] = True
    assert (rec.graphs[:, down] == 0).all()  # every step, including those in range


def test_gaussian_batch_is_a_pure_function_of_the_generator() -> None:
    a = gaussian_batch(np.random.default_rng(4), 6, [0.2, 0.5], 50, 0.1)
    b = gaussian_batch(np.random.default_rng(4), 6, [0.2, 0.5], 50, 0.1)
    assert a[0].shape == (2, 6, 50, 2) and a[1].shape == (2, 6, 6)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_mixture_is_seeded_and_respects_its_ranges() -> None:
    cfg = MixtureConfig(
        physical_robots=(6,),
        physical_episodes=1,
        physical_steps=400,
        physical_burn_in=50,
        physical_window=(20, 300),
        flocking_robots=(5,),
        flocking_episodes=2,
        flocking_steps=60,
        flocking_window=(10, 40),
        gaussian_robots=(5, 7),
        gaussian_samples=(20, 40),
        transient_robots=(4,),
        transient_episodes=1,
        transient_steps=200,
    )
    first = WindowMixture(cfg, np.random.default_rng(9))
    second = WindowMixture(cfg, np.random.default_rng(9))
    seen = set()
    for _ in range(12):
        (src, x, y), (src2, x2, y2) = first.sample(2), second.sample(2)
        assert src == src2 and np.array_equal(x, x2) and np.array_equal(y, y2)
        seen.add(src)
        assert x.shape[0] == y.shape[0] == 2 and x.shape[1] == y.shape[1] == y.shape[2]
        assert x.shape[2] >= 3 and np.isfinite(x).all()
        assert np.allclose(y, y.transpose(0, 2, 1)) and (y >= 0).all()
        if src == "flocking":
            assert 10 <= x.shape[2] <= 40
    assert seen == {"physical", "transient", "flocking", "gaussian"}
