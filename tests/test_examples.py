"""Every example runs with its smallest settings and does what it says."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> str:
    proc = subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def test_every_example_is_tested() -> None:
    tested = {"identify_in_rl_loop.py", "live_rerun.py", "ppo_sb3.py", "torchrl_rollout.py"}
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


def test_ppo_sb3_trains_and_identifies_in_batches() -> None:
    robots, envs_, n_steps, every = 6, 2, 60, 20
    steps = 2 * n_steps * robots * envs_  # two PPO updates
    out = _run(
        "examples/ppo_sb3.py",
        *("--robots", str(robots), "--envs", str(envs_), "--agent-steps", str(steps)),
        *("--n-steps", str(n_steps), "--identify-every", str(every), "--eval-episodes", "2"),
    )
    assert re.search(r"agent-steps: (\d+)", out).group(1) == str(steps)
    ppo, zero, scripted = map(
        float, re.search(r"PPO (\S+) \| zero action (\S+) \| scripted (\S+)", out).groups()
    )
    assert all(np.isfinite([ppo, zero, scripted])) and scripted > zero  # the references order
    calls, batch, f1 = re.search(
        r"(\d+) batched calls of (\d+) envs, mean edge F1 (\S+)", out
    ).groups()
    assert int(calls) == 2 * n_steps // every and int(batch) == envs_  # all envs, one batch
    assert 0.5 < float(f1) <= 1.0  # the shipped checkpoint on flocking windows


def test_torchrl_rollout_checks_specs_and_identifies() -> None:
    out = _run("examples/torchrl_rollout.py", "--robots", "8", "--steps", "25")
    assert "rollout: 25 steps, 8 robots" in out
    assert 0.0 < float(re.search(r"max \|action\|: (\S+)", out).group(1)) <= 1.0  # normalised
    assert float(re.search(r"per-robot return: (\S+)", out).group(1)) < 0.0
    assert 0.0 <= float(re.search(r"edge F1 of the last window: (\S+)", out).group(1)) <= 1.0
