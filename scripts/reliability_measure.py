"""The measurements docs/reliability.md prints (run by scripts/reliability_doc.py).

Each function returns markdown lines: a table of what it measured, on this machine, now.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import envs
from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import load_checkpoint, save_checkpoint
from training.core.metrics_log import MetricsLog


def _seconds(call: object) -> tuple[float, str]:
    start = time.perf_counter()
    try:
        call()  # type: ignore[operator]
        outcome = "ran"
    except ValueError as exc:
        outcome = f"refused: {str(exc)[:70]}…"
    return time.perf_counter() - start, outcome


def refusals() -> list[str]:
    """How long an impossible team takes to be refused, against a team that spawns (warm)."""
    big, dense = envs.FlockingEnv, {"spawn_size": 11.9}
    cases = [
        ("`FlockingEnv(50).reset(seed=0)` (baseline, spawns)", lambda: big(50).reset(seed=0)),
        ("`FlockingEnv(10**6)`", lambda: big(10**6)),
        ("`FlockingEnv(2000).reset(seed=0)` (5 m square)", lambda: big(2000).reset(seed=0)),
        (
            "`FlockingEnv(8000, spawn_size=11.9).reset(seed=0)`",
            lambda: big(8000, **dense).reset(seed=0),
        ),
    ]
    cases[0][1]()  # warm-up: the compiled kernels are built on first use
    out = ["| call | outcome | ms | × baseline |", "| --- | --- | --- | --- |"]
    base = None
    for name, call in cases:
        seconds, outcome = _seconds(call)
        base = base or seconds
        out.append(f"| {name} | {outcome} | {seconds * 1e3:.1f} | {seconds / base:.2g} |")
    return out


def _flip_survey(path: Path, clean: bytes, state: dict, flips: int) -> tuple[int, int, int]:
    rng = np.random.default_rng(15)
    refused = same = wrong = 0
    for at in rng.choice(len(clean), size=flips, replace=False):
        data = bytearray(clean)
        data[at] ^= 1 << int(rng.integers(8))
        path.write_bytes(bytes(data))
        try:
            loaded = load_checkpoint(path)["model"]
        except ValueError:
            refused += 1
            continue
        if loaded.keys() == state.keys() and all(torch.equal(loaded[k], state[k]) for k in state):
            same += 1
        else:
            wrong += 1
    return refused, same, wrong


def bit_flips(flips: int = 300) -> list[str]:
    """Single-bit flips of a fresh checkpoint: refused, harmless, or loaded as other weights."""
    torch.manual_seed(0)
    model = GraphIdentifier(IdentifierConfig.flocking())
    state = model.state_dict()
    out = [
        "| file | flips | refused | loaded, same weights | loaded, other weights |",
        "| --- | --- | --- | --- | --- |",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        path = save_checkpoint(Path(tmp) / "model.pt", model)
        legacy = torch.load(path, weights_only=True)
        del legacy["checksum"]  # as written before checksums existed
        for name, clean in (("with checksum", path.read_bytes()), ("legacy (no checksum)", None)):
            if clean is None:
                torch.save(legacy, path)
                clean = path.read_bytes()
            refused, same, wrong = _flip_survey(path, clean, state, flips)
            out.append(f"| {name} | {flips} | {refused} | {same} | {wrong} |")
    return out


def _cut(path: Path) -> None:
    MetricsLog(path, resume_step=30_000).close()


def metrics_cut_kills(kills: int = 20) -> list[str]:
    """SIGKILL ``kills`` resume cuts of a metrics file (60 000 rows -> 30 000) at moments
    spread over 0-0.3 s (a cut takes about that long); count what each left behind."""
    fork = multiprocessing.get_context("fork")
    outcomes = {"old file (60000 rows)": 0, "new file (30000 rows)": 0, "anything else": 0}
    killed = 0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "metrics.jsonl"
        for delay in np.linspace(0.0, 0.3, kills):
            path.write_text(
                "".join(json.dumps({"step": s, "split": "train", "loss": 1 / s}) + "\n"
                        for s in range(1, 60_001))
            )  # fmt: skip
            proc = fork.Process(target=_cut, args=(path,))
            proc.start()
            time.sleep(float(delay))
            if proc.is_alive():
                os.kill(proc.pid, signal.SIGKILL)  # type: ignore[arg-type]
                killed += 1
            proc.join()
            rows = len(path.read_text().splitlines())
            key = {60_000: "old file (60000 rows)", 30_000: "new file (30000 rows)"}
            outcomes[key.get(rows, "anything else")] += 1
    return [
        "| cuts | killed by SIGKILL | " + " | ".join(outcomes) + " |",
        "| --- | --- | " + " | ".join("---" for _ in outcomes) + " |",
        f"| {kills} | {killed} | " + " | ".join(str(v) for v in outcomes.values()) + " |",
    ]
