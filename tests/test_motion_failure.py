"""Updates that go wrong: one whose gradient is not finite applies nothing, and one of
`swarmgraph train-motion` that raises leaves its batch and the last checkpoint and says which
update, which source and where the batch is."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import pytest
import torch

from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import load_checkpoint
from training.core.step import train_step
from training.motion import MixtureConfig, MotionTrainConfig, run, train_motion


def tiny_motion(tmp_path: Path) -> MotionTrainConfig:
    """Four updates on 2 Gaussian windows of 5-6 robots (every source's pool kept tiny)."""
    mix = MixtureConfig(
        weights=(0.0, 0.0, 0.0, 1.0), physical_robots=(5,), physical_episodes=1,
        physical_steps=120, transient_robots=(5,), transient_episodes=1, transient_steps=60,
        flocking_robots=(5,), flocking_episodes=1, flocking_steps=20, flocking_window=(5, 8),
        gaussian_robots=(5, 6), gaussian_samples=(50, 60),
    )  # fmt: skip
    return MotionTrainConfig(
        steps=4, batch_size=2, warm_batches=0, progress=False, seed=5, mixture=mix,
        out=str(tmp_path / "m.pt"), checkpoint_every=1, log_every=1,
        identifier=IdentifierConfig.motion_aware().replace(solver={"iterations": 20}),
    )  # fmt: skip


@pytest.mark.parametrize("error", [ValueError, FloatingPointError])
def test_a_failed_update_saves_its_batch_and_names_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error: type[Exception]
) -> None:
    real = run.train_step
    seen: list[tuple[torch.Tensor, torch.Tensor]] = []

    def third_fails(model: Any, optimizer: Any, x: torch.Tensor, y: torch.Tensor, **kw: Any) -> Any:
        seen.append((x.clone(), y.clone()))
        if len(seen) == 3:
            raise error("dist must be finite, got a tensor containing nan")
        return real(model, optimizer, x, y, **kw)

    monkeypatch.setattr(run, "train_step", third_fails)
    cfg = tiny_motion(tmp_path)
    pattern = (
        r"update 3 failed on a gaussian batch of shape \(2, \d+, \d+, \d+\) \(batch, weights "
        r"and optimiser state saved to .*, replayed by training.motion.run.replay_failed_update; "
        r"the checkpoint of update 2 is "
    )
    with pytest.raises(error, match=pattern) as info:
        train_motion(cfg)
    assert "dist must be finite" in str(info.value)  # the cause is kept in the message
    assert isinstance(info.value.__cause__, error)
    saved = torch.load(run.failed_update_path(cfg), weights_only=True)
    x, y = seen[2]
    assert saved["update"] == 3 and saved["source"] == "gaussian"
    assert torch.equal(saved["states"], x)  # the very batch that failed
    assert torch.equal(saved["target"].float(), y)
    assert load_checkpoint(cfg.out)["steps_done"] == 2  # the updates before it are kept
    # the weights and Adam's state it started from: replayed, the update gives the loss that
    # update 3 of the same run without the failure logs
    monkeypatch.setattr(run, "train_step", real)
    replayed = run.replay_failed_update(cfg)
    clean = dataclasses.replace(cfg, out=str(tmp_path / "clean" / "m.pt"))
    train_motion(clean)
    rows = [json.loads(line) for line in Path(f"{clean.out}.log.jsonl").read_text().splitlines()]
    assert replayed == pytest.approx(rows[2]["gaussian"], rel=1e-6)


def test_another_error_keeps_its_type_and_gets_the_context_as_a_note(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def fails(*args: Any, **kw: Any) -> Any:
        raise RuntimeError("linalg.eigh: the algorithm failed to converge")

    monkeypatch.setattr(run, "train_step", fails)
    cfg = tiny_motion(tmp_path)
    with pytest.raises(RuntimeError, match="failed to converge") as info:
        train_motion(cfg)
    assert any("update 1 failed" in note and "no checkpoint yet" in note
               for note in info.value.__notes__)  # fmt: skip
    assert run.failed_update_path(cfg).is_file()


def test_a_run_without_failure_leaves_no_failure_file(tmp_path: Path) -> None:
    cfg = tiny_motion(tmp_path)
    run.failed_update_path(cfg).write_bytes(b"an earlier run's")  # replaced like the log
    train_motion(cfg)
    assert not run.failed_update_path(cfg).exists()
    assert load_checkpoint(cfg.out)["steps_done"] == 4


@pytest.mark.parametrize("grad_clip", [0.0, 10.0])
def test_a_non_finite_gradient_from_a_finite_loss_changes_nothing(grad_clip: float) -> None:
    """Seed 2 of train-motion: one NaN gradient, Adam-stepped, turned every weight into NaN and
    the next update died elsewhere; now the update that made it raises, nothing applied."""
    torch.manual_seed(0)
    model = GraphIdentifier(IdentifierConfig.motion_aware().replace(solver={"iterations": 20}))
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-2)
    gen = torch.Generator().manual_seed(1)
    x = torch.cumsum(torch.randn(2, 6, 40, 2, generator=gen, dtype=torch.float64), dim=2)
    y = (torch.rand(2, 6, 6, generator=gen) < 0.4).float()
    y = torch.triu(y, 1) + torch.triu(y, 1).transpose(1, 2)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    hook = next(model.parameters()).register_hook(lambda g: g * float("nan"))
    with pytest.raises(FloatingPointError, match=r"non-finite gradient \(global norm nan\)"):
        train_step(model, optimizer, x, y, grad_clip=grad_clip, aux_weight=3.0)
    after = model.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)  # bit for bit
    assert not optimizer.state  # Adam's moments were never touched
    hook.remove()
    train_step(model, optimizer, x, y, grad_clip=grad_clip, aux_weight=3.0)  # then it learns
    assert any(not torch.equal(before[k], model.state_dict()[k]) for k in before)
