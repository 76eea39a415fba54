"""Refresh docs/viewer.png: a real `swarmgraph train` run streamed into the headless viewer.

    .venv/bin/python scripts/viewer_screenshot.py [--steps 300] [--out docs/viewer.png]

Needs the Vulkan driver the e2e tests use (scripts/install_viewer_deps.sh).
"""

from __future__ import annotations

import argparse
import dataclasses
import socket
import tempfile
import time
from pathlib import Path

import torch
from rerun.experimental import ViewerClient

from training.online import OnlineConfig, train_online
from training.viewer import rerun_executable
from training.windows import EpisodeConfig


def main() -> None:
    """Train briefly into a headless viewer and save its screenshot."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--out", type=Path, default=Path("docs/viewer.png"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    viewer = ViewerClient.spawn(
        headless=True, port=port, hide_welcome_screen=True, executable_path=rerun_executable()
    )
    try:
        with tempfile.TemporaryDirectory() as tmp:
            cfg = dataclasses.replace(
                OnlineConfig(),
                steps=args.steps,
                eval_every=max(args.steps // 3, 1),
                rerun=f"connect:{viewer.url}",
                run_root=tmp,
                name="screenshot",
                progress=False,
                episodes=EpisodeConfig(n_robots=(20,), max_cycles=150),
            )
            train_online(cfg)
        time.sleep(3.0)  # let the data arrive and the graph layout settle
        args.out.write_bytes(viewer.take_screenshot())
    finally:
        viewer.quit()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
