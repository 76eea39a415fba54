"""The rgb frame follows the team, has a scale bar and colours edges by weight; human mode."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import envs
from envs.rendering import _EDGE, _EDGE_WEAK, _INK, _ROBOT, draw_frame, nice_length, view_box


def _robot_pixels(frame: np.ndarray) -> np.ndarray:
    """(m, 2) (x, y-up) pixel coordinates of robot-coloured pixels."""
    rows, cols = np.nonzero((frame == _ROBOT).all(axis=-1))
    return np.stack([cols, frame.shape[0] - 1 - rows], axis=1)


def test_frame_follows_the_team_with_a_margin() -> None:
    rng = np.random.default_rng(0)
    team = rng.uniform(-0.6, 0.6, (10, 2))
    no_edges = np.zeros((10, 10))
    far = draw_frame(team + np.array([3.5, -4.0]), no_edges, 12.0, 0.05)  # off-centre in the arena
    here = draw_frame(team, no_edges, 12.0, 0.05)
    np.testing.assert_array_equal(far, here)  # the view moved with the team
    px = _robot_pixels(far)
    _, side = view_box(team, 0.5, 2.0)
    scale = 399 / side
    margin_px = 0.5 * scale - 0.05 * scale - 1
    assert px.min() >= margin_px and px.max() <= 399 - margin_px
    # a tighter team (above min_view) is drawn bigger: more pixels per robot
    wide = draw_frame(team * 3, no_edges, 12.0, 0.05)
    assert len(_robot_pixels(here)) > 2 * len(_robot_pixels(wide))


def test_scale_bar_has_a_round_length_in_pixels() -> None:
    assert [nice_length(x) for x in (0.37, 1.0, 1.9, 4.2, 73.0)] == [0.2, 1.0, 1.0, 2.0, 50.0]
    team = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]])
    frame = draw_frame(team, np.zeros((3, 3)), 12.0, 0.05)
    _, side = view_box(team, 0.5, 2.0)
    scale = 399 / side
    bar_row = frame.shape[0] - 1 - round(0.04 * 400)
    ink = np.flatnonzero((frame[bar_row] == _INK).all(axis=-1))
    expected = nice_length(0.2 * 399 / scale) * scale
    assert abs((ink.max() - ink.min()) - expected) <= 2
    assert ink.min() < 0.1 * 400  # lower left


def test_edges_are_coloured_by_weight() -> None:
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    adj = np.zeros((3, 3))
    adj[0, 1] = adj[1, 0] = 1.0
    adj[0, 2] = adj[2, 0] = 0.25
    frame = draw_frame(pos, adj, 12.0, 0.05)
    weak = np.rint(_EDGE_WEAK + (_EDGE.astype(float) - _EDGE_WEAK) * 0.25).astype(np.uint8)
    full_px = (frame == _EDGE).all(axis=-1)
    weak_px = (frame == weak).all(axis=-1)
    assert full_px.sum() > 100 and weak_px.sum() > 100
    rows_full = np.nonzero(full_px)[0]
    assert np.ptp(rows_full) <= 2  # the weight-1 edge is the horizontal one
    cols_weak = np.nonzero(weak_px)[1]
    assert np.ptp(cols_weak) <= 2  # the weight-0.25 edge is the vertical one


def test_render_modes_match_metadata() -> None:
    assert envs.FlockingEnv.metadata["render_modes"] == ["human", "rgb_array"]
    env = envs.FormationEnv(5, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    none = envs.FormationEnv(5)
    none.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert none.render() is None
    with pytest.raises(ValueError, match="got 'ansi'"):
        envs.FormationEnv(5, render_mode="ansi")


def test_human_mode_renders_every_step_and_says_why_nothing_shows_headless() -> None:
    import matplotlib

    matplotlib.use("Agg")  # what a headless machine (CI) has
    env = envs.FlockingEnv(4, render_mode="human", max_cycles=3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env.reset(seed=0)  # human mode renders on reset and on every step by itself
        env.step({})
        assert env.render() is None
    headless = [w for w in caught if "interactive matplotlib backend" in str(w.message)]
    assert len(headless) == 3 and "'agg'" in str(headless[0].message).lower()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")  # Python's default: one line per call site
        for _ in range(2):
            env.step({})
    assert len(caught) == 1
    env.close()
