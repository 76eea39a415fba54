"""The contact mask of the local regression: which robot-frames touch, what dropping them does."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from identifier.motion import finite_differences
from identifier.motion_config import MotionConfig
from identifier.motion_local import contact_frames, local_regression

RADIUS = 0.05


def touching_window() -> torch.Tensor:
    """(1, 5, 40, 2): robots 0 and 1 touch (centres 2R apart, sliding together) in frames
    10–19 and are 1 m apart otherwise; robots 2–4 stay at least 0.5 m from everyone."""
    rng = np.random.default_rng(3)
    x = np.zeros((5, 40, 2))
    x[:, :, 0] = np.arange(40) * 0.01  # a common drift
    x[1, :, 1] = 1.0
    x[1, 10:20, 1] = 2 * RADIUS * (1 - 1e-3)  # pymunk lets shapes overlap by its slop
    for i, (px, py) in enumerate(((0.0, 2.0), (1.0, -1.0), (-1.0, 1.0)), start=2):
        x[i] += (px, py) + 0.01 * rng.normal(size=(40, 2))
    return torch.from_numpy(x)[None]


def test_contact_frames_flags_the_touching_robots_and_their_neighbouring_frames() -> None:
    x = touching_window()
    frames = torch.arange(1, 39)  # interior frames of the second differences
    got = contact_frames(x, frames, 1.1)[0]
    want = torch.zeros(5, 38, dtype=torch.bool)
    # frame t is flagged when t - 1, t or t + 1 is a contact frame (10..19)
    touch = (frames >= 9) & (frames <= 20)
    want[0], want[1] = touch, touch
    assert torch.equal(got, want)


def test_contact_frames_are_unit_free_and_permutation_equivariant() -> None:
    x = touching_window()
    frames = torch.arange(1, 39)
    base = contact_frames(x, frames, 1.1)
    assert torch.equal(contact_frames(37.0 * x + 5.0, frames, 1.1), base)
    perm = torch.tensor([3, 1, 4, 0, 2])
    assert torch.equal(contact_frames(x[:, perm], frames, 1.1), base[:, perm])


def test_a_window_without_contact_loses_only_its_closest_approach() -> None:
    """No pair touches: only the frames at which the closest pair is within the margin of its
    closest distance are flagged (here 2 robots around one frame)."""
    t = torch.arange(40, dtype=torch.float64)
    x = torch.zeros(1, 3, 40, 2, dtype=torch.float64)
    x[0, 1, :, 0] = 1.0 + (t - 20).abs() * 0.1  # robot 1 passes robot 0 closest at frame 20
    x[0, 2, :, 1] = 5.0
    got = contact_frames(x, torch.arange(1, 39), 1.05)[0]
    assert got[2].sum() == 0
    assert torch.equal(torch.nonzero(got[0]).flatten() + 1, torch.tensor([19, 20, 21]))
    assert torch.equal(got[0], got[1])


def test_dropped_frames_give_the_regression_on_the_kept_frames() -> None:
    """Zeroing a robot's rows is the same least squares as leaving its frames out (each robot
    its own selection), residual degrees of freedom included."""
    rng = np.random.default_rng(0)
    x = torch.from_numpy(rng.normal(size=(1, 4, 30, 2)).cumsum(2))
    pos, vel, acc = finite_differences(x)
    nbr = torch.tensor([[[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]])
    keep = torch.from_numpy(rng.random((1, 4, 28)) > 0.3)
    t_mask, r2_mask = local_regression(pos, vel, acc, nbr, None, torch.ones(1), 1e-6, keep)
    for i in range(4):
        sel = keep[0, i]
        t_sub, r2_sub = local_regression(
            pos[:, :, sel], vel[:, :, sel], acc[:, :, sel], nbr, None, torch.ones(1), 1e-6
        )
        torch.testing.assert_close(t_mask[0, i], t_sub[0, i], rtol=1e-9, atol=1e-9)
        torch.testing.assert_close(r2_mask[0, i], r2_sub[0, i], rtol=1e-9, atol=1e-9)


def test_dropping_contact_frames_removes_the_spurious_partner() -> None:
    """Robot 0 follows a spring to robot 1; robot 2 (no link) bumps into it in 15 of 300
    frames with a strong, brief impulse (no pair ever comes closer than the contact
    distance). With every frame the impulse makes robot 2 look like an interaction partner;
    with the contact frames dropped its t-statistic is at noise level and robot 1's stands."""
    rng = np.random.default_rng(4)
    steps, dt = 300, 0.05
    x = np.zeros((3, steps, 2))
    x[:, 0] = ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0))
    v = np.zeros((3, 2))
    free = x[2, 0].copy()  # robot 2's own path, from which it darts at robot 0 and back
    hits = set(range(100, 300, 14))
    for t in range(1, steps):
        a = 0.3 * rng.normal(size=(3, 2))
        # a spring of rest length 1 m: the bodies never come closer than the contact distance
        a[0] += 2.0 * (x[1, t - 1] - x[0, t - 1] - (1.0, 0.0))
        if t in hits:  # a contact: robot 2 sits 2R from robot 0 and pushes it away
            x[2, t - 1] = x[0, t - 1] + (0.0, 2 * RADIUS)
            a[0] += -40.0 * (x[2, t - 1] - x[0, t - 1]) / (2 * RADIUS)
        v = v + dt * a
        x[:2, t] = x[:2, t - 1] + dt * v[:2]
        free = free + dt * v[2]
        x[2, t] = free
    window = torch.from_numpy(x)[None]
    pos, vel, acc = finite_differences(window)
    nbr = torch.tensor([[[1, 2], [0, 2], [0, 1]]])
    keep = ~contact_frames(window, torch.arange(1, steps - 1), 1.1)
    assert 0 < int((~keep[0, 0]).sum()) < 0.2 * (steps - 2)
    t_all, _ = local_regression(pos, vel, acc, nbr, None, torch.ones(1), 1e-6)
    t_kept, _ = local_regression(pos, vel, acc, nbr, None, torch.ones(1), 1e-6, keep)
    spurious_all, spurious_kept = t_all[0, 0, 1, 0].abs(), t_kept[0, 0, 1, 0].abs()
    assert spurious_all > 4.0
    assert spurious_kept < 3.0
    assert t_kept[0, 0, 0, 0].abs() > 10.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"contact_margin": 1.0}, "motion.contact_margin must be 0 (off) or > 1, got 1.0"),
        ({"contact_margin": 0.5}, "motion.contact_margin must be 0 (off) or > 1, got 0.5"),
        ({"contact_margin": -1.0}, "motion.contact_margin must be a finite float >= 0, got -1.0"),
        ({"contact_margin": float("nan")}, "motion.contact_margin must be a finite float >= 0"),
        (
            {"contact_margin": 1.1, "use_local": False, "basis": 0},
            "motion.contact_margin = 1.1 does nothing with use_local = False",
        ),
    ],
)
def test_contact_margin_is_validated(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        MotionConfig(**kwargs)
