"""Every example runs with its smallest settings and does what it says."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> str:
    proc = subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def test_every_example_is_tested() -> None:
    tested = {"identify_in_rl_loop.py", "live_rerun.py"}
    tested |= {"monitor_links.py"}  # run by tests/test_monitor.py
    assert {p.name for p in (ROOT / "examples").glob("*.py")} == tested


def test_identify_in_rl_loop_with_shipped_checkpoint() -> None:
    out = _run("examples/identify_in_rl_loop.py", "--robots", "20", "--steps", "30")
    f1 = float(re.search(r"mean edge F1 over the episode: ([0-9.]+)", out).group(1))
    # On this episode (20 robots, 30 steps, seeds 0-2) checkpoints/flocking.pt scores
    # 0.995-0.997 and an untrained GraphIdentifier(IdentifierConfig.flocking()) 0.904-0.927
    # (run() of the example on both): 0.98 fails a model that lost its training, while
    # leaving 0.015 below the trained score for platform rounding. (12 robots could not
    # tell them apart: the untrained model scores 0.979 there.)
    assert 0.98 <= f1 <= 1.0


def test_live_rerun_records_a_file(tmp_path: Path) -> None:
    rrd = tmp_path / "live.rrd"
    out = _run(
        "examples/live_rerun.py",
        "--steps",
        "3",
        "--rerun",
        f"save:{rrd}",
        "--run-root",
        str(tmp_path),
    )
    assert "run directory:" in out and "held-out:" in out
    assert rrd.stat().st_size > 1000
