"""Online and offline training throughput, with where the time of an online update goes.

    .venv/bin/python benchmarks/training_throughput.py [--steps 300] [--clock wall|cpu]
        [--device auto|cpu|cuda] [--out PATH]

Online: the default `swarmgraph train` configuration (flocking, 4 envs per update,
n ∈ {10, 20, 30}) for ``--steps`` updates, no Rerun sink, with wall time attributed to the env
(policy + step + window), the encoder forward, the solver (forward), the backward pass, the
optimiser (Adam + parameter average) and the rest (metrics, logging). The baseline measured
in the same run is the env alone: the same team of envs stepped with no identifier.

Offline: `swarmgraph train-offline` on a freshly recorded flocking dataset, windows/s (its own
wall clock). ``--clock cpu`` times the online stages and the env baseline in process CPU time
(steadier on a shared machine). Run it against another revision's code with
``PYTHONPATH=<that tree>`` (the script only imports the project's packages).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch

import envs
import identifier.model
from identifier.encoder import TrajectoryEncoder
from training.core.runtime import episode_rng
from training.offline import OfflineConfig, train_offline
from training.online import OnlineConfig, train_online
from training.record import RecordConfig, record
from training.windows import EpisodeConfig, Team, draw_team

RESULTS = Path(__file__).resolve().parent / "results" / "training_throughput.md"
CLOCK = [time.perf_counter]  # --clock cpu: time.process_time (one torch thread)


@contextmanager
def _timed(totals: dict[str, float], patches: list[tuple[Any, str, str]]) -> Iterator[None]:
    """Wrap ``owner.attr`` so its wall time accumulates into ``totals[label]``."""
    saved = []
    for owner, attr, label in patches:
        original = getattr(owner, attr)
        saved.append((owner, attr, original))

        def wrapper(*a: Any, _f: Callable = original, _l: str = label, **k: Any) -> Any:
            t0 = CLOCK[0]()
            try:
                return _f(*a, **k)
            finally:
                totals[_l] += CLOCK[0]() - t0

        setattr(owner, attr, wrapper)
    try:
        yield
    finally:
        for owner, attr, original in saved:
            setattr(owner, attr, original)


def online(steps: int, tmp: Path, device: str = "auto") -> dict[str, float]:
    """Updates/s of the default online run and the fraction of time per stage."""
    cfg = dataclasses.replace(
        OnlineConfig(), steps=steps, rerun="none", progress=False, run_root=str(tmp), name="b",
        device=device,
    )  # fmt: skip
    cfg = dataclasses.replace(cfg, eval_every=0, checkpoint_every=0)
    totals: dict[str, float] = defaultdict(float)
    patches = [
        (envs.TrajectoryWindow, "step", "env"),
        (envs.TrajectoryWindow, "window", "env"),
        (envs.FlockingPolicy, "__call__", "env"),
        (TrajectoryEncoder, "forward", "encoder forward"),
        (identifier.model, "solve_graph", "solver forward"),
        (torch.Tensor, "backward", "backward"),
        (torch.optim.Adam, "step", "optimiser"),
    ]
    with _timed(totals, patches):
        result = train_online(cfg)
    # The training loop without its held-out evaluation, on the clock the stages are timed by.
    loop = result.seconds["loop_cpu" if CLOCK[0] is time.process_time else "loop"]
    totals["rest"] = loop - sum(totals.values())
    out = {"updates_per_s": steps / loop, "loop_s": loop}
    out.update({f"frac {k}": v / loop for k, v in totals.items()})
    return out


def env_only(steps: int) -> float:
    """Env steps/s of the same team of envs with no identifier: the in-run baseline (the
    online loop's `training.windows.Team`, its windows cut and nothing else)."""
    cfg = OnlineConfig()
    team = Team(cfg.env, length=cfg.window, target=cfg.target, max_cycles=cfg.episodes.max_cycles)
    done, t0 = 0, CLOCK[0]()
    episode = 0
    while done < steps:
        team.start(draw_team(cfg.env, cfg.episodes, episode_rng(cfg.seed, episode),
                             cfg.envs_per_update))  # fmt: skip
        while team.running and done < steps:
            team.step()
            if team.ready:
                team.windows()
            done += 1
        episode += 1
    team.close()
    return steps / (CLOCK[0]() - t0)


def offline(tmp: Path, steps: int) -> float:
    """Windows/s of `train-offline` on a small recorded flocking dataset (batch 16)."""
    data = record(
        RecordConfig(
            source="flocking",
            n_episodes=4,
            windows_per_episode=32,
            out=str(tmp / "ds"),
            progress=False,
            episodes=EpisodeConfig(n_robots=(20,)),
        )
    )
    cfg = OfflineConfig(
        datasets=(str(data),),
        steps=steps,
        batch_size=16,
        eval_every=0,
        checkpoint_every=0,
        run_root=str(tmp),
        name="off",
        progress=False,
    )
    return train_offline(cfg).windows_per_s


def main() -> None:
    """Run the benchmark, print the table and write it to benchmarks/results/."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="online updates to time")
    parser.add_argument("--offline-steps", type=int, default=40)
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--device", default="auto", help="auto | cpu | cuda (as swarmgraph train)")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    args = parser.parse_args()
    CLOCK[0] = time.process_time if args.clock == "cpu" else time.perf_counter
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        base = env_only(args.steps)
        on = online(args.steps, Path(tmp), args.device)
        off = offline(Path(tmp), args.offline_steps)
    lines = [
        "# Training throughput",
        "",
        "Command: `"
        + (f"PYTHONPATH={os.environ['PYTHONPATH']} " if os.environ.get("PYTHONPATH") else "")
        + f".venv/bin/python benchmarks/training_throughput.py --steps {args.steps}"
        + ("" if args.device == "auto" else f" --device {args.device}")
        + ("" if args.clock == "wall" else f" --clock {args.clock}")
        + "`",
        "",
        "| measure | value |",
        "| --- | ---: |",
        f"| env team alone (baseline, same run): env steps/s | {base:.1f} |",
        f"| online training: updates/s (4 windows each) | {on['updates_per_s']:.1f} |",
        f"| online / env-alone ratio | {on['updates_per_s'] / base:.2f} |",
        f"| offline training: windows/s (batch 16, n = 20) | {off:.1f} |",
        "",
        "Where an online update's time goes:",
        "",
        "| stage | fraction |",
        "| --- | ---: |",
    ]
    for key, value in on.items():
        if key.startswith("frac "):
            lines.append(f"| {key[5:]} | {value:.1%} |")
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)


if __name__ == "__main__":
    main()
