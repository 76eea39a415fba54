"""Online training end to end at toy size: learning, recording, checkpoints and resume."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rc
import torch

import envs
from identifier import GraphIdentifier, IdentifierConfig
from training.core.checkpointing import load_training_state
from training.core.model import parameter_average, seeded_model
from training.core.runtime import episode_rng
from training.online import EvalConfig, OnlineConfig, train_online
from training.viewer import rerun_executable
from training.windows import EpisodeConfig, draw_episode, draw_team

ENTITIES = {
    "/world/robots",
    "/world/trails",
    "/world/edges/true",
    "/world/edges/identified",
    "/graph/identified",
    "/adjacency/true",
    "/adjacency/identified",
    "/adjacency/error",
    "/config",
}
SCALARS = {"loss", "mae", "f1", "alpha", "beta", "solver_iterations"}


def tiny_config(tmp_path: Path, **overrides: object) -> OnlineConfig:
    cfg = OnlineConfig(
        env="flocking",
        steps=6,
        seed=3,
        window=4,
        eval_every=3,
        checkpoint_every=3,
        log_every=1,
        rerun=f"save:{tmp_path / 'rec.rrd'}",
        run_root=str(tmp_path / "runs"),
        name="tiny",
        progress=False,
        device="cpu",
        episodes=EpisodeConfig(n_robots=(5,), max_cycles=40),
        evaluation=EvalConfig(n_robots=(6,), desired_distance=(0.7,), windows_per_episode=2),
        identifier=IdentifierConfig().replace(solver={"iterations": 60, "grad_iterations": 5}),
    )
    return dataclasses.replace(cfg, **overrides)


def _rows(run_dir: Path, split: str) -> list[dict]:
    lines = (run_dir / "metrics.jsonl").read_text().splitlines()
    return [r for r in map(json.loads, lines) if r["split"] == split]


def test_tiny_run_learns_something(tmp_path: Path) -> None:
    cfg = tiny_config(tmp_path)
    initial = seeded_model(cfg.identifier, cfg.seed).state_dict()
    result = train_online(cfg)
    train = _rows(result.run_dir, "train")
    assert [r["step"] for r in train] == list(range(1, 7))
    assert all(np.isfinite(r["loss"]) and r["loss"] >= 0 for r in train)
    final = GraphIdentifier.from_checkpoint(result.run_dir / "checkpoint.pt").state_dict()
    changed = [k for k in initial if not torch.equal(initial[k], final[k])]
    assert changed, "no parameter changed in 6 updates"
    evals = _rows(result.run_dir, "eval")
    assert [r["step"] for r in evals] == [3, 6]
    for key in ("mae", "l1_sum", "f1", "auroc", "l1_sum_empty"):
        assert np.isfinite(evals[-1][key]), key


def _chunks(path: Path) -> dict[str, list]:
    reader = rc.RrdReader(str(path))
    store = reader.recordings()[0]
    out: dict[str, list] = {}
    for chunk in reader.stream(store=store):
        out.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return out


def _column(batch, suffix: str) -> list:
    names = [n for n in batch.schema.names if n.endswith(suffix)]
    return batch.column(names[0]).to_pylist() if names else []


def test_recording_holds_every_entity_and_the_model_output(tmp_path: Path) -> None:
    """The edges logged at step S are the model's output at step S (θ after S−1 updates)."""
    steps = 5
    # A constant learning rate, so θ after S−1 updates is the same in a run of S−1 and of S.
    before = train_online(
        tiny_config(tmp_path / "a", steps=steps - 1, rerun="none", lr_final_fraction=1.0)
    )
    after = train_online(tiny_config(tmp_path / "b", steps=steps, lr_final_fraction=1.0))
    chunks = _chunks(after.recording)
    assert ENTITIES <= set(chunks)
    for name in SCALARS:
        assert f"/metrics/train/{name}" in chunks, name
    assert {"/metrics/eval/f1", "/metrics/eval/auroc", "/metrics/eval/mae"} <= set(chunks)

    # Reproduce step S by hand: θ and the warm start after S−1 updates, window S.
    cfg = tiny_config(tmp_path)
    model = seeded_model(cfg.identifier, cfg.seed)
    optimizer = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    average = parameter_average(model)
    _, solver_state, _ = load_training_state(before.run_dir, model, optimizer, average)
    team = draw_team(cfg.env, cfg.episodes, episode_rng(cfg.seed, 0), cfg.envs_per_update)
    windows = []
    for episode in team:
        env = envs.FlockingEnv(episode.n_robots, max_cycles=cfg.episodes.max_cycles)
        win = envs.TrajectoryWindow(env, length=cfg.window, target=cfg.target)
        win.reset(seed=episode.seed, options=episode.options)
        policy = envs.FlockingPolicy()
        for _ in range(steps + cfg.window - 2):  # the reset state is the window's first
            win.step(policy(env))
        windows.append(win.window()[0])
    # With grad enabled, as in the training step (the last grad_iterations always run).
    out = model.identify(torch.from_numpy(np.stack(windows)).float(), state=solver_state)
    adj = out.adj[0].detach().numpy()
    thr = cfg.evaluation.threshold
    expected = {
        (f"robot_{i}", f"robot_{j}")
        for i in range(adj.shape[0])
        for j in range(i + 1, adj.shape[0])
        if adj[i, j] > thr
    }
    logged = {}
    for batch in chunks["/graph/identified"]:
        for step, edges in zip(
            _column(batch, "step"), _column(batch, "GraphEdges:edges"), strict=True
        ):
            logged[step] = {tuple(sorted((e["first"], e["second"]))) for e in edges or []}
    assert logged[steps] == {tuple(sorted(e)) for e in expected}
    tensors = {}
    for batch in chunks["/adjacency/identified"]:
        for step, (t,) in zip(_column(batch, "step"), _column(batch, "Tensor:data"), strict=True):
            tensors[step] = np.array(t["buffer"], dtype=np.float64).reshape(t["shape"])
    np.testing.assert_allclose(tensors[steps], adj, atol=1e-6)
    assert not np.allclose(tensors[steps - 1], adj, atol=1e-6)  # the step is pinned exactly


def test_rrd_verify_passes(tmp_path: Path) -> None:
    result = train_online(tiny_config(tmp_path, steps=3))
    proc = subprocess.run(
        [rerun_executable(), "rrd", "verify", str(result.recording)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr


class _Crash(Exception):
    pass


def test_resume_equals_uninterrupted(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run that dies right after its step-3 checkpoint, resumed, equals a straight run."""
    import training.online.loop as online

    straight = train_online(tiny_config(tmp_path / "straight", rerun="none"))
    save = online.save_training_state

    def save_then_die(run_dir, model, optimizer, progress, **kw):
        save(run_dir, model, optimizer, progress, **kw)
        if progress.step == 3:
            raise _Crash

    monkeypatch.setattr(online, "save_training_state", save_then_die)
    cut = tiny_config(tmp_path / "cut", rerun="none")
    with pytest.raises(_Crash):
        train_online(cut)
    monkeypatch.setattr(online, "save_training_state", save)
    resumed = train_online(dataclasses.replace(cut, resume=str(tmp_path / "cut/runs/tiny")))
    assert resumed.step == 6
    a = GraphIdentifier.from_checkpoint(straight.run_dir / "checkpoint.pt").state_dict()
    b = GraphIdentifier.from_checkpoint(resumed.run_dir / "checkpoint.pt").state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert _rows(straight.run_dir, "train") == _rows(resumed.run_dir, "train")
    assert _rows(straight.run_dir, "eval") == _rows(resumed.run_dir, "eval")


def test_resume_of_a_folder_that_is_no_run_is_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    cfg = tiny_config(tmp_path, resume=str(tmp_path / "empty"))
    with pytest.raises(FileNotFoundError, match=re.escape("no config.json, not a run directory")):
        train_online(cfg)


def test_each_episode_is_a_fresh_draw(tmp_path: Path) -> None:
    """Episode e uses draw_episode(episode_rng(seed, e)): robot counts follow that sequence."""
    cfg = tiny_config(
        tmp_path,
        steps=100,
        eval_every=0,
        checkpoint_every=0,
        rerun="none",
        episodes=EpisodeConfig(n_robots=(4, 5, 6, 7), max_cycles=12),
    )
    rows = _rows(train_online(cfg).run_dir, "train")
    per_episode = cfg.episodes.max_cycles - cfg.window + 2  # updates once the window is full
    seen = [int(r["n_robots"]) for r in rows[::per_episode]]
    expected = [
        draw_episode(cfg.env, cfg.episodes, episode_rng(cfg.seed, e)).n_robots
        for e in range(len(seen))
    ]
    assert seen == expected
    assert len(set(seen)) > 1
