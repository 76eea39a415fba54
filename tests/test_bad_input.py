"""Bad input across the public surface: a clear exception naming the argument and the value.

The table below is the documentation too (docs/reliability.md lists it): each row is what a
user might pass, the exception they get, and a pattern its message must match. None may
crash, hang, return NaN or silently fix the input.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch

import envs
from identifier import GraphIdentifier, IdentifierConfig, solve_graph
from identifier.checkpoint import load_checkpoint, save_checkpoint
from training import cli
from training.config import EpisodeConfig, OnlineConfig
from training.dataset import open_dataset
from training.online import train_online
from training.rerun_logger import RerunLogger


def _flock(**kw: object) -> envs.FlockingEnv:
    return envs.FlockingEnv(5, **kw)  # type: ignore[arg-type]


def _reset(env_cls: type, options: dict) -> None:
    env_cls(5).reset(seed=0, options=options)


def _act(action: dict) -> None:
    env = envs.FlockingEnv(5)
    env.reset(seed=0)
    env.step(action)


def _window(**kw: object) -> None:
    envs.TrajectoryWindow(envs.FlockingEnv(5), **kw)  # type: ignore[arg-type]


def _window_too_early() -> None:
    win = envs.TrajectoryWindow(envs.FlockingEnv(5), length=10)
    win.reset(seed=0)
    win.window()


def _dist(n: int = 4) -> torch.Tensor:
    pts = torch.arange(n, dtype=torch.float64)[:, None]
    return (pts - pts.T) ** 2


def _nan_dist() -> torch.Tensor:
    d = _dist()
    d[0, 1] = d[1, 0] = float("nan")
    return d


def _asym_dist() -> torch.Tensor:
    d = _dist()
    d[0, 1] += 1.0
    return d


def _model(states: object) -> None:
    GraphIdentifier()(states)  # type: ignore[arg-type]


def _nan_states() -> torch.Tensor:
    x = torch.zeros(1, 4, 3, 2)
    x[0, 1, 2, 0] = float("nan")
    return x


def _checkpoint(tmp: Path, kind: str) -> None:
    path = tmp / f"{kind}.pt"
    if kind == "truncated":
        save_checkpoint(path, GraphIdentifier())
        path.write_bytes(path.read_bytes()[:200])
    elif kind == "version":
        save_checkpoint(path, GraphIdentifier())
        data = torch.load(path, weights_only=True)
        data["format_version"] = 99
        torch.save(data, path)
    else:  # someone else's file: a plain state_dict
        torch.save(torch.nn.Linear(2, 2).state_dict(), path)
    load_checkpoint(path)


def _dataset(tmp: Path, kind: str) -> None:
    path = tmp / f"ds-{kind}"
    path.mkdir()
    meta = path / "metadata.json"
    if kind == "foreign":
        meta.write_text('{"format": "something-else", "format_version": 1}')
    elif kind == "version":
        meta.write_text('{"format": "swarmgraph-dataset", "format_version": 99}')
    else:
        meta.write_text('{"format": "swarmgraph-dat')  # truncated JSON
    open_dataset(path)


def _train(tmp: Path, **kw: object) -> None:
    cfg = OnlineConfig(run_root=str(tmp), rerun="none", progress=False, **kw)  # type: ignore[arg-type]
    train_online(cfg)


def _cli(*args: str) -> None:
    cli.parse(list(args))


Case = tuple[str, Callable[[Path], object], type[BaseException], str]

CASES: list[Case] = [
    # -- environments: constructor ---------------------------------------------------------
    ("env n_robots < 2", lambda t: envs.FlockingEnv(1), ValueError, "n_robots.*got 1"),
    ("env p > 1", lambda t: envs.FormationEnv(5, p=1.5), ValueError, r"p must be .*1\.5"),
    ("env p < 0", lambda t: envs.FormationEnv(5, p=-0.1), ValueError, r"p .*-0\.1"),
    ("env negative radius", lambda t: _flock(comm_radius=-1.0), ValueError, r"comm_radius.*-1"),
    ("env dt = 0", lambda t: _flock(dt=0.0), ValueError, r"dt .*0\.0"),
    ("env dt < 0", lambda t: _flock(dt=-0.1), ValueError, r"dt .*-0\.1"),
    ("env render mode", lambda t: _flock(render_mode="3d"), ValueError, "render_mode.*'3d'"),
    ("env unknown option", lambda t: _flock(speed_of_light=1), TypeError, "speed_of_light"),
    # -- environments: reset options -------------------------------------------------------
    (
        "reset desired_distance",
        lambda t: _reset(envs.FlockingEnv, {"desired_distance": -1.0}),
        ValueError,
        r"desired_distance.*-1\.0",
    ),
    (
        "reset spawn_size",
        lambda t: _reset(envs.FlockingEnv, {"spawn_size": 0.0}),
        ValueError,
        r"spawn_size.*0\.0",
    ),
    (
        "reset comm_radius NaN",
        lambda t: _reset(envs.FlockingEnv, {"comm_radius": float("nan")}),
        ValueError,
        "comm_radius.*nan",
    ),
    ("reset p", lambda t: _reset(envs.FormationEnv, {"p": 2.0}), ValueError, r"p .*2\.0"),
    (
        "reset adjacency shape",
        lambda t: _reset(envs.FormationEnv, {"adjacency": np.ones((4, 4))}),
        ValueError,
        r"adjacency.*\(4, 4\)",
    ),
    (
        "reset adjacency diagonal",
        lambda t: _reset(envs.FormationEnv, {"adjacency": np.eye(5)}),
        ValueError,
        "adjacency.*zero diagonal",
    ),
    # -- environments: actions -------------------------------------------------------------
    ("action shape", lambda t: _act({"robot_0": np.zeros(3)}), ValueError, r"robot_0.*\(3,\)"),
    (
        "action NaN",
        lambda t: _act({"robot_1": np.array([np.nan, 0.0])}),
        ValueError,
        "robot_1.*not finite",
    ),
    (
        "action inf",
        lambda t: _act({"robot_2": np.array([np.inf, 0.0])}),
        ValueError,
        "robot_2.*not finite",
    ),
    ("action unknown agent", lambda t: _act({"robot_9": np.zeros(2)}), ValueError, "'robot_9'"),
    # -- trajectory window -----------------------------------------------------------------
    ("window length 0", lambda t: _window(length=0), ValueError, "length.*0"),
    ("window length str", lambda t: _window(length="10"), ValueError, "length.*'10'"),
    ("window target", lambda t: _window(length=3, target="median"), ValueError, "median"),
    ("window state dims", lambda t: _window(length=3, state_dims=(7,)), ValueError, "7"),
    ("window before ready", lambda t: _window_too_early(), RuntimeError, "needs 10.*only 1"),
    # -- solver ----------------------------------------------------------------------------
    (
        "solver non-square",
        lambda t: solve_graph(torch.zeros(1, 3, 4), 1.0, 1.0),
        ValueError,
        r"\(1, 3, 4\)",
    ),
    ("solver asymmetric", lambda t: solve_graph(_asym_dist(), 1.0, 1.0), ValueError, "symmetric"),
    ("solver negative", lambda t: solve_graph(-_dist(), 1.0, 1.0), ValueError, "negative"),
    ("solver NaN", lambda t: solve_graph(_nan_dist(), 1.0, 1.0), ValueError, "dist.*(NaN|finite)"),
    ("solver alpha <= 0", lambda t: solve_graph(_dist(), 0.0, 1.0), ValueError, "alpha.*0"),
    ("solver beta <= 0", lambda t: solve_graph(_dist(), 1.0, -2.0), ValueError, "beta.*-2"),
    ("solver n = 1", lambda t: solve_graph(torch.zeros(1, 1, 1), 1.0, 1.0), ValueError, "n = 1|1"),
    # -- model -----------------------------------------------------------------------------
    ("model rank", lambda t: _model(torch.zeros(4, 10, 2)), ValueError, r"\(4, 10, 2\)"),
    ("model empty batch", lambda t: _model(torch.zeros(0, 4, 10, 2)), ValueError, "empty|B = 0"),
    ("model one robot", lambda t: _model(torch.zeros(1, 1, 10, 2)), ValueError, "n = 1"),
    ("model state dim", lambda t: _model(torch.zeros(1, 4, 10, 3)), ValueError, "got 3"),
    (
        "model precision threshold <= 0",
        lambda t: GraphIdentifier(IdentifierConfig(precision=True, precision_null_threshold=0.0)),
        ValueError,
        r"precision_null_threshold.*0\.0",
    ),
    ("model NaN states", lambda t: _model(_nan_states()), ValueError, "states"),
    ("model not a tensor", lambda t: _model(np.zeros((1, 4, 10, 2))), ValueError, "ndarray"),
    # -- checkpoints and datasets ----------------------------------------------------------
    ("checkpoint truncated", lambda t: _checkpoint(t, "truncated"), ValueError, "truncated"),
    ("checkpoint version", lambda t: _checkpoint(t, "version"), ValueError, "format_version 99"),
    ("checkpoint foreign", lambda t: _checkpoint(t, "foreign"), ValueError, "not a"),
    ("dataset foreign", lambda t: _dataset(t, "foreign"), ValueError, "something-else"),
    ("dataset version", lambda t: _dataset(t, "version"), ValueError, "format_version 99"),
    ("dataset truncated", lambda t: _dataset(t, "truncated"), ValueError, "metadata"),
    # -- training configuration and CLI ----------------------------------------------------
    ("train steps 0", lambda t: _train(t, steps=0), ValueError, "steps must be .*got 0"),
    ("train lr NaN", lambda t: _train(t, lr=float("nan")), ValueError, "lr must .*nan"),
    ("train window > episode", lambda t: _train(t, window=500), ValueError, "max_cycles.*500"),
    (
        "train robots < 2",
        lambda t: _train(t, episodes=EpisodeConfig(n_robots=(1,))),
        ValueError,
        r"episodes.n_robots.*\(1,\)",
    ),
    (
        "train resume missing",
        lambda t: _train(t, resume=str(t / "nope")),
        FileNotFoundError,
        "nope",
    ),
    (
        "rerun sink spec",
        lambda t: RerunLogger.from_spec("tcp:1", run_dir=t, recording_id="x"),
        ValueError,
        "'tcp:1'",
    ),
    ("cuda without a GPU", lambda t: _train(t, device="cuda", steps=1), ValueError, "cuda"),
    ("cli unknown env", lambda t: _cli("train", "--env", "swimming"), SystemExit, ""),
    ("cli non-int steps", lambda t: _cli("train", "--steps", "many"), SystemExit, ""),
    ("cli unknown command", lambda t: _cli("fly"), SystemExit, ""),
]


@pytest.mark.parametrize(("what", "call", "error", "pattern"), CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_refused_clearly(
    what: str,
    call: Callable[[Path], object],
    error: type[BaseException],
    pattern: str,
    tmp_path: Path,
) -> None:
    if what == "cuda without a GPU" and torch.cuda.is_available():
        pytest.skip("a GPU is present")
    with pytest.raises(error) as info:
        call(tmp_path)
    if error is SystemExit:
        assert info.value.code not in (0, None)
    else:
        assert re.search(pattern, str(info.value)), f"{what}: {info.value}"


def test_the_table_is_large_enough() -> None:
    assert len(CASES) >= 30
