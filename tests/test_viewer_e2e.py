"""End to end: RerunLogger streams a short live run into a real headless Rerun viewer.

Needs a Vulkan driver (Mesa lavapipe: ``scripts/install_viewer_deps.sh``). Without one the
test is skipped, except under CI (env var ``CI`` set), where it fails instead.
Set ``SWARMGRAPH_WRITE_SCREENSHOT=1`` to refresh ``docs/viewer.png``.
"""

from __future__ import annotations

import glob
import io
import os
import pathlib
import socket
import time
from typing import Any

import numpy as np
import pytest
from PIL import Image

from training.viewer import RerunLogger, rerun_executable
from training.viewer.blueprint import VIEW_NAMES

pytestmark = pytest.mark.viewer

ICD_GLOB = "/usr/share/vulkan/icd.d/lvp_icd*.json"
SCREENSHOT = pathlib.Path(__file__).resolve().parents[1] / "docs" / "viewer.png"
N_ROBOTS = 10
N_STEPS = 20
DT = 0.1


def _require_vulkan() -> None:
    if glob.glob(ICD_GLOB):
        return
    reason = f"no Vulkan ICD ({ICD_GLOB}); run scripts/install_viewer_deps.sh"
    if os.environ.get("CI"):
        pytest.fail(f"CI must run the viewer test: {reason}")
    pytest.skip(reason)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _flock_steps() -> list[dict[str, Any]]:
    """A flock circling a centre; true weights fall off with distance, the estimate converges."""
    rng = np.random.default_rng(7)
    phase = rng.uniform(0, 2 * np.pi, N_ROBOTS)
    radius = rng.uniform(2.0, 6.0, N_ROBOTS)
    noise = rng.random((N_ROBOTS, N_ROBOTS)) * (rng.random((N_ROBOTS, N_ROBOTS)) < 0.25)
    noise = np.maximum(noise, noise.T)  # a few spurious pairs
    steps = []
    for t in range(N_STEPS):
        angle = phase + 0.08 * t
        pos = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
        true_adj = np.where(d < 4.0, np.exp(-(d**2) / 8.0), 0.0)
        np.fill_diagonal(true_adj, 0.0)
        mix = 0.85 * t / (N_STEPS - 1)  # still some error at the end, for the error map
        pred_adj = mix * true_adj + (1 - mix) * 0.6 * noise
        np.fill_diagonal(pred_adj, 0.0)
        steps.append(
            {
                "step": t,
                "sim_time": t * DT,
                "positions": pos,
                "true_adj": true_adj,
                "pred_adj": pred_adj,
            }
        )
    return steps


def _spawn_viewer() -> Any:
    from rerun.experimental import ViewerClient

    return ViewerClient.spawn(
        headless=True,
        port=_free_port(),
        hide_welcome_screen=True,
        executable_path=rerun_executable(),
    )


def _wait_for_run(viewer: Any, recording: str, last_step: int) -> tuple[Any, list]:
    """Poll the viewer until ``recording``'s step time line reaches ``last_step`` (20 s)."""
    deadline = time.monotonic() + 20
    while True:
        state = viewer.get_state()
        steps = [
            tl
            for r in state.recordings
            if recording in r.store_id
            for tl in r.timelines
            if tl.name == "step"
        ]
        if steps and steps[0].end == last_step:
            return state, steps
        assert time.monotonic() < deadline, f"run never fully arrived: {state}"
        time.sleep(0.2)


def _png(data: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def _distinct_colours(img: np.ndarray) -> int:
    return len(np.unique(img.reshape(-1, 3), axis=0))


def test_live_run_in_headless_viewer(tmp_path: pathlib.Path) -> None:
    _require_vulkan()
    viewer = _spawn_viewer()
    logger = None
    try:
        logger = RerunLogger.from_spec(
            f"connect:{viewer.url}", run_dir=tmp_path, recording_id="e2e-live"
        )
        assert logger.rec is not None, "the viewer was not reachable"
        logger.log_config({"env": "flocking", "n_robots": N_ROBOTS, "steps": N_STEPS})
        for s in _flock_steps():
            logger.log_step(**s)
            t = s["step"]
            logger.log_scalars(t, {"loss": 1.0 / (t + 1), "mae": 0.3 / (t + 1), "f1": t / 19})
        logger.rec.flush(timeout_sec=10)

        # Data arrives asynchronously: wait until the viewer holds the whole run.
        state, steps = _wait_for_run(viewer, "e2e-live", N_STEPS - 1)
        assert steps[0].start == 0
        assert "e2e-live" in (state.active_recording or "")

        views = {v.name: v for v in state.views}
        assert set(VIEW_NAMES) <= set(views), sorted(views)
        assert views["World"].view_class == "2D" and views["World"].origin == "/world"
        assert views["Identified graph"].view_class == "Graph"
        assert views["Identified adjacency"].view_class == "Tensor"
        assert views["Loss"].view_class == "TimeSeries"
        assert views["Config"].view_class == "TextDocument"
        assert all(not v.reports for v in state.views), [v.reports for v in state.views]

        time.sleep(1.0)  # let the graph view's force layout settle before the picture
        shot = viewer.take_screenshot()
        img = _png(shot)
        assert img.shape[0] >= 400 and img.shape[1] >= 600
        assert img.std() > 20, "screenshot looks blank"
        assert _distinct_colours(img) > 200

        # The world view shows the robots (orange) and the identified edges (blue).
        world = _png(viewer.take_screenshot(views["World"].view_id)).astype(int)
        r, g, b = world[..., 0], world[..., 1], world[..., 2]
        assert ((r > 200) & (g > 120) & (g < 200) & (b < 90)).sum() > 200, "no robots drawn"
        assert ((b > 150) & (b - r > 60)).sum() > 500, "no identified edges drawn"
        heat = _png(viewer.take_screenshot(views["Identified adjacency"].view_id))
        assert _distinct_colours(heat) > 20, "heat-map not drawn"

        if os.environ.get("SWARMGRAPH_WRITE_SCREENSHOT") == "1":
            SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
            SCREENSHOT.write_bytes(shot)
    finally:
        if logger is not None:
            logger.close()
        viewer.quit()


def test_live_training_run_in_headless_viewer(tmp_path: pathlib.Path) -> None:
    """`swarmgraph train` itself, streaming into the viewer: every view filled, not blank."""
    _require_vulkan()
    import dataclasses

    from test_training import tiny_config

    from training.online import train_online

    viewer = _spawn_viewer()
    try:
        cfg = dataclasses.replace(
            tiny_config(tmp_path, steps=12, eval_every=6),
            rerun=f"connect:{viewer.url}",
            name="e2e-train",
        )
        result = train_online(cfg)
        assert result.step == 12
        state, _ = _wait_for_run(viewer, "e2e-train", 12)
        views = {v.name for v in state.views}
        assert set(VIEW_NAMES) <= views, sorted(views)
        time.sleep(1.0)
        img = _png(viewer.take_screenshot())
        assert img.std() > 20 and _distinct_colours(img) > 200, "screenshot looks blank"
        if os.environ.get("SWARMGRAPH_WRITE_SCREENSHOT") == "2":
            SCREENSHOT.write_bytes(viewer.take_screenshot())
    finally:
        viewer.quit()
