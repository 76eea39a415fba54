"""One side of `scripts/compare_revisions.py`: run every check with the code on ``PYTHONPATH``.

    PYTHONPATH=<tree> .venv/bin/python scripts/compare_probe.py OUT_JSON [CHECK ...]

Uses only what stays put across a restructuring: the ``swarmgraph`` command line
(``python -m training.cli``), the public ``envs`` API and ``identifier.GraphIdentifier``; the
files the jobs write are read with numpy/torch directly. Every check is at toy size and
seeded, and returns ``{item: digest}`` (SHA-256 of the bytes, or the exact text).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINTS = sorted((ROOT / "checkpoints").glob("*.pt")) + [
    Path(p) for p in os.environ.get("COMPARE_EXTRA_CHECKPOINTS", "").split(os.pathsep) if p
]
"""The shipped checkpoints, and any named by compare_revisions --checkpoints."""


def _iterations(k: str = "40") -> list[str]:
    """The solver-iterations flag of the code this process imported (flat or by part)."""
    from identifier import config

    by_part = hasattr(config, "SolverConfig")
    return ["--identifier.solver.iterations" if by_part else "--identifier.solver-iterations", k]


def _config_text(obj: Any) -> str:
    """A config as canonical JSON text: compare_revisions reads the identifier configs in it
    in either layout (flat, or by part) before it compares them."""
    return "json:" + json.dumps(obj, sort_keys=True, default=str)


def _digest(*arrays: Any) -> str:
    h = hashlib.sha256()
    for a in arrays:
        if isinstance(a, torch.Tensor):
            a = a.detach().cpu().contiguous().numpy()
        if isinstance(a, np.ndarray):
            h.update(f"{a.dtype}{a.shape}".encode())
            h.update(np.ascontiguousarray(a).tobytes())
        else:
            h.update(json.dumps(a, sort_keys=True, default=str).encode())
    return h.hexdigest()[:16]


def _tensors(obj: Any, prefix: str = "") -> list[tuple[str, Any]]:
    """Every tensor and number of a nested checkpoint entry, keyed by path."""
    if isinstance(obj, dict):
        out = []
        for k in sorted(obj, key=str):
            out += _tensors(obj[k], f"{prefix}{k}.")
        return out
    if isinstance(obj, list | tuple):
        return [x for i, v in enumerate(obj) for x in _tensors(v, f"{prefix}{i}.")]
    return [(prefix, obj)]


def _unrooted(obj: Any, tmp: Path) -> Any:
    """``obj`` with the probe's temporary folder (which differs per side) written ``<tmp>``."""
    return json.loads(json.dumps(obj, default=str).replace(str(tmp), "<tmp>"))


def _checkpoint(path: Path) -> dict[str, str]:
    """Digests of a checkpoint's weights, training state and configs (metadata excluded)."""
    data = torch.load(path, map_location="cpu", weights_only=True)
    out = {}
    for key in ("model", "train_model", "optimizer", "progress", "solver_state"):
        if key in data:
            out[key] = _digest(*[x for kv in _tensors(data[key]) for x in kv])
    if "run_config" in data:
        out["run_config"] = _config_text(_unrooted(data["run_config"], path.parent.parent))
    out["identifier_config"] = _config_text(data["identifier_config"])
    return out


def _cli(*args: str, cwd: Path) -> str:
    run = subprocess.run(
        [sys.executable, "-m", "training.cli", *args],
        cwd=cwd, capture_output=True, text=True, check=False,
    )  # fmt: skip
    if run.returncode != 0:
        raise RuntimeError(f"swarmgraph {' '.join(args)} failed:\n{run.stderr[-4000:]}")
    return run.stdout


def _rows(path: Path) -> str:
    return _digest([json.loads(line) for line in path.read_text().splitlines()])


def check_envs(tmp: Path) -> dict[str, str]:
    """Full trajectories (obs, rewards, states, graphs) of both envs on their fast and slow
    paths: scripted policies, random actions as plain dicts, faults, noise, normalize, the
    cell-list neighbour search and the vector env."""
    import envs

    out = {}
    cases: list[tuple[str, Callable[[], Any], dict, str]] = [
        ("flocking", lambda: envs.FlockingEnv(12, max_cycles=40), {}, "policy"),
        ("flocking-random", lambda: envs.FlockingEnv(12, max_cycles=40), {}, "random"),
        ("flocking-faults", lambda: envs.FlockingEnv(12, max_cycles=40),
         {"link_drop_prob": 0.2, "outages": [(0, 1, 5, 30), (2, 3, 0, 99)]}, "policy"),
        ("flocking-grid", lambda: envs.FlockingEnv(40, max_cycles=30,
                                                   spatial_index_threshold=8), {}, "policy"),
        ("flocking-normalize", lambda: envs.FlockingEnv(12, max_cycles=40, normalize=True), {},
         "random"),
        ("flocking-noise", lambda: envs.FlockingEnv(12, max_cycles=40, process_noise_std=0.05),
         {}, "policy"),
        ("formation", lambda: envs.FormationEnv(10, max_cycles=40), {"p": 0.5}, "policy"),
        ("formation-random", lambda: envs.FormationEnv(10, max_cycles=40), {}, "random"),
        ("formation-noiseless", lambda: envs.FormationEnv(10, max_cycles=40,
                                                          process_noise_std=0.0), {}, "policy"),
    ]  # fmt: skip
    for name, make, options, mode in cases:
        for seed in (0, 3):
            env = make()
            obs, _ = env.reset(seed=seed, options=options)
            pol = envs.FlockingPolicy() if isinstance(env, envs.FlockingEnv) else None
            pol = pol or envs.FormationPolicy()
            rng = np.random.default_rng(seed)
            parts = [np.stack(list(obs.values()))]
            while env.agents:
                if mode == "policy":
                    actions = pol(env)
                else:
                    high = env.action_space(env.agents[0]).high
                    acts = rng.uniform(-high, high, size=(len(env.agents), 2)).astype(np.float32)
                    actions = {a: acts[k] for k, a in enumerate(env.agents)}
                obs, rew, _, _, _ = env.step(actions)
                parts += [np.stack(list(obs.values())), np.array(list(rew.values()))]
                parts += [env.joint_state(), env.adjacency(), env.state()]
            out[f"{name}/seed{seed}"] = _digest(*parts)
    vec = envs.SwarmVectorEnv([lambda: envs.FlockingEnv(6, max_cycles=15)] * 2)
    obs, _ = vec.reset(seed=1)
    rng, parts = np.random.default_rng(1), [obs]
    for _ in range(40):
        act = rng.uniform(-1, 1, size=(vec.num_agents, 2)).astype(np.float32)
        obs, rew, term, trunc, _ = vec.step(act)
        parts += [obs, rew, term, trunc]
    out["vector"] = _digest(*parts)
    win = envs.TrajectoryWindow(envs.FormationEnv(6, max_cycles=30), length=5, target="mean")
    win.reset(seed=2)
    pol, parts = envs.FormationPolicy(), []
    while win.agents:
        win.step(pol(win.unwrapped))
        if win.ready:
            parts += list(win.window())
    out["trajectory-window"] = _digest(*parts)
    return out


def check_checkpoints(tmp: Path) -> dict[str, str]:
    """Each shipped checkpoint's output on fixed inputs (Gaussian windows, flocking windows)."""
    import envs
    from identifier import GraphIdentifier

    rng = np.random.default_rng(5)
    adj = envs.erdos_renyi(12, 0.3, rng)
    gauss = envs.sample_formation_signals(adj, 400, sigma=0.1, rng=rng)
    win = envs.TrajectoryWindow(envs.FlockingEnv(12, max_cycles=40), length=10)
    win.reset(seed=4)
    pol = envs.FlockingPolicy()
    for _ in range(30):
        win.step(pol(win.unwrapped))
    flock, _ = win.window()
    out = {}
    for path in CHECKPOINTS:
        model = GraphIdentifier.from_checkpoint(path).eval()
        with torch.no_grad():
            a = model(torch.from_numpy(gauss).float()[None])
            b = model(torch.from_numpy(flock).float()[None])
        out[path.name] = _digest(a, b)
    return out


def check_train(tmp: Path) -> dict[str, str]:
    """`swarmgraph train` at toy size: checkpoint (weights, EMA, optimiser, warm start) and
    metrics rows, flocking and formation."""
    out = {}
    for env in ("flocking", "formation"):
        _cli(
            "train", "--env", env, "--steps", "8", "--envs-per-update", "2",
            "--episodes.n-robots", "5", "6", "--episodes.max-cycles", "14",
            "--evaluation.n-robots", "6", "--evaluation.windows-per-episode", "2",
            "--eval-every", "4", "--checkpoint-every", "4", "--rerun", "none", "--no-progress",
            "--run-root", str(tmp), "--name", env, *_iterations(),
            cwd=tmp,
        )  # fmt: skip
        run = tmp / env
        for key, value in _checkpoint(run / "checkpoint.pt").items():
            out[f"{env}/{key}"] = value
        out[f"{env}/metrics"] = _rows(run / "metrics.jsonl")
        config = json.loads((run / "config.json").read_text())
        out[f"{env}/config.json"] = _config_text(_unrooted(config, tmp))
    return out


def _dataset(path: Path) -> dict[str, str]:
    meta = json.loads((path / "metadata.json").read_text())
    arrays = []
    for chunk in meta["chunks"]:
        with np.load(path / chunk["file"]) as z:
            arrays += [z["states"], z["adj"]]
    keep = _unrooted({k: v for k, v in meta.items() if k != "package_version"}, path.parent)
    return {"arrays": _digest(*arrays), "metadata": _digest(keep)}


def check_offline(tmp: Path) -> dict[str, str]:
    """`swarmgraph record` (flocking, gaussian) and `swarmgraph train-offline` on the result."""
    out = {}
    for source in ("flocking", "gaussian"):
        _cli(
            "record", "--source", source, "--n-episodes", "3", "--windows-per-episode", "3",
            "--samples", "200", "--episodes.n-robots", "5", "7", "--episodes.max-cycles", "20",
            "--out", str(tmp / source), "--no-progress", "--chunk-size", "4", cwd=tmp,
        )  # fmt: skip
        for key, value in _dataset(tmp / source).items():
            out[f"record-{source}/{key}"] = value
    _cli(
        "train-offline", "--datasets", str(tmp / "flocking"), "--steps", "6", "--batch-size",
        "2", "--eval-every", "3", "--checkpoint-every", "3", "--heldout-fraction", "0.3",
        "--run-root", str(tmp), "--name", "off", "--no-progress",
        *_iterations(), cwd=tmp,
    )  # fmt: skip
    for key, value in _checkpoint(tmp / "off" / "checkpoint.pt").items():
        out[f"offline/{key}"] = value
    out["offline/metrics"] = _rows(tmp / "off" / "metrics.jsonl")
    return out


def _gaussian(args: list[str], cwd: Path) -> None:
    if "train-gaussian" in _cli("--help", cwd=cwd):
        _cli("train-gaussian", *args, cwd=cwd)
        return
    run = subprocess.run(
        [sys.executable, "-m", "training.gaussian_train", *args],
        cwd=cwd, capture_output=True, text=True, check=False,
    )  # fmt: skip
    if run.returncode != 0:
        raise RuntimeError(f"gaussian_train failed:\n{run.stderr[-4000:]}")


def check_gaussian(tmp: Path) -> dict[str, str]:
    """The formation-sampler training (both recipes) at toy size: the checkpoint's weights."""
    out = {}
    for recipe in ("ours", "paper"):
        path = tmp / f"{recipe}.pt"
        sizes = ["--n-range", "5", "7"] if recipe == "ours" else []  # paper: n = 50 always
        _gaussian(
            ["--recipe", recipe, "--steps", "3", "--samples", "150", *sizes, "--out", str(path)],
            tmp,
        )
        for key, value in _checkpoint(path).items():
            out[f"{recipe}/{key}"] = value
    return out


def check_motion(tmp: Path) -> dict[str, str]:
    """`swarmgraph train-motion` on a toy mix: the checkpoint's weights and the log's losses."""
    path = tmp / "motion.pt"
    _cli(
        "train-motion", "--steps", "4", "--batch-size", "2", "--warm-batches", "2",
        "--checkpoint-every", "2", "--log-every", "2", "--no-progress", "--out", str(path),
        "--mixture.physical-robots", "5", "--mixture.physical-episodes", "1",
        "--mixture.physical-steps", "160", "--mixture.physical-burn-in", "10",
        "--mixture.physical-window", "30", "60", "--mixture.transient-robots", "5",
        "--mixture.transient-episodes", "1", "--mixture.transient-steps", "80",
        "--mixture.transient-window", "10", "20", "--mixture.flocking-robots", "6",
        "--mixture.flocking-episodes", "1", "--mixture.flocking-steps", "40",
        "--mixture.flocking-window", "10", "20", "--mixture.gaussian-robots", "5", "7",
        "--mixture.gaussian-samples", "100", "200", *_iterations(),
        cwd=tmp,
    )  # fmt: skip
    out = _checkpoint(path)
    rows = [json.loads(x) for x in Path(f"{path}.log.jsonl").read_text().splitlines()]
    out["log"] = _digest([{k: v for k, v in r.items() if k != "seconds"} for r in rows])
    return out


def check_evaluate(tmp: Path) -> dict[str, str]:
    """`swarmgraph evaluate`, every protocol at toy size, tuned and untuned: the CSV tables."""
    ckpt = str(ROOT / "checkpoints" / "formation.pt")
    flock = str(ROOT / "checkpoints" / "flocking.pt")
    out = {}
    for tune in ("--tune-baselines", "--no-tune-baselines"):
        res = tmp / tune.strip("-")
        _cli(
            "evaluate", "--checkpoint", ckpt, "--compare", flock, "--flocking-compare", ckpt,
            "--graphs", "2", "--n-values", "12", "16", "--p-values", "0.2", "0.4",
            "--samples", "300", "--iterations", "60", "--size-n-values", "12", "16",
            "--size-p-values", "0.3", "--flocking-robots", "12", "--flocking-episodes", "1",
            "--flocking-steps", "30", "--physical-robots", "12", "--physical-episodes", "1",
            "--physical-burn-in", "10", "--physical-windows", "30", "60",
            "--physical-strides", "1", "2", "--outage-robots", "12", "--outage-episodes", "1",
            "--outage-windows", "10", "20", "--outage-starts", "0", "5", tune,
            "--out-dir", str(res), "--figures-dir", str(res / "fig"), cwd=tmp,
        )  # fmt: skip
        for csv in sorted(res.glob("*.csv")):
            out[f"{tune.strip('-')}/{csv.name}"] = _digest(csv.read_text())
        for md in sorted(res.glob("*.md")):
            text = md.read_text().splitlines()
            lines = [x for x in text if " s)" not in x and "seconds" not in x]
            out[f"{tune.strip('-')}/{md.name}"] = _digest(lines)
    return out


def check_monitor(tmp: Path) -> dict[str, str]:
    """`swarmgraph monitor` at toy size, least squares and a learned checkpoint: the summary."""
    out = {}
    for ident in ("least-squares", "learned"):
        text = _cli(
            "monitor", "--n-robots", "10", "--p", "0.4", "--window", "40", "--windows", "10",
            "--burn-in", "20", "--identifier", ident, "--checkpoint",
            str(ROOT / "checkpoints" / "formation.pt"), "--rerun", "none",
            "--run-root", str(tmp), cwd=tmp,
        )  # fmt: skip
        out[ident] = _digest(text)
    return out


CHECKS = {
    "envs": check_envs,
    "checkpoints": check_checkpoints,
    "train": check_train,
    "offline": check_offline,
    "gaussian": check_gaussian,
    "motion": check_motion,
    "evaluate": check_evaluate,
    "monitor": check_monitor,
}


def main() -> None:
    """Run the named checks (default: all) and write their digests as JSON."""
    torch.set_num_threads(1)
    out_path, names = Path(sys.argv[1]), sys.argv[2:] or list(CHECKS)
    import training

    result: dict[str, Any] = {"_code": str(Path(training.__file__).parent.parent)}
    for name in names:
        with tempfile.TemporaryDirectory() as tmp:
            try:
                result[name] = CHECKS[name](Path(tmp))
            except Exception as exc:  # a check that cannot run is reported, not hidden
                result[name] = {"error": f"{type(exc).__name__}: {exc}"[-2000:]}
        print(f"{name}: done", file=sys.stderr, flush=True)
    out_path.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    os.environ.setdefault("SWARMGRAPH_TRACEBACK", "1")
    main()
