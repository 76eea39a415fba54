"""Every job that writes a checkpoint records where it comes from, by code (no hand-edited keys):
the seed, the command line, the commit, a description of the data and the time."""

from __future__ import annotations

import dataclasses
import subprocess
from pathlib import Path
from typing import Any

import pytest
from test_motion_failure import tiny_motion
from test_run_dirs import _offline, tiny

from identifier.checkpoint import load_checkpoint
from training.core.provenance import ROOT, provenance
from training.gaussian import GaussianTrainConfig, train_gaussian
from training.motion import train_motion
from training.offline import train_offline
from training.online import train_online

KEYS = ("seed", "command", "commit", "data", "created")


def _head() -> str:
    out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                         text=True, check=False)  # fmt: skip
    return out.stdout.strip()


def _check(ckpt: dict[str, Any], seed: int, *words: str) -> None:
    assert all(key in ckpt for key in KEYS), sorted(ckpt)
    assert ckpt["seed"] == seed
    assert ckpt["command"]  # this process's command line (pytest here)
    if _head():
        assert ckpt["commit"].removesuffix("+dirty") == _head()
    for word in words:  # the description is generated from the run's own config
        assert word in ckpt["data"], ckpt["data"]


def test_provenance_names_the_command_and_the_seed() -> None:
    meta = provenance(seed=4, data="d", argv=["/x/swarmgraph", "train", "--seed", "4"])
    assert meta["command"] == "swarmgraph train --seed 4" and meta["seed"] == 4
    assert meta["data"] == "d" and meta["created"].endswith("+00:00")


def test_online_checkpoint(tmp_path: Path) -> None:
    result = train_online(tiny(tmp_path))
    _check(load_checkpoint(result.run_dir / "checkpoint.pt"), 3, "flocking", "n in [5]")


def test_offline_checkpoint(tmp_path: Path) -> None:
    result = train_offline(_offline(tmp_path))
    ckpt = load_checkpoint(result.run_dir / "checkpoint.pt")
    _check(ckpt, 0, "gaussian", "8 windows", "n=5: 8")


@pytest.mark.parametrize("recipe", ["ours", "paper"])
def test_gaussian_checkpoint(tmp_path: Path, recipe: str) -> None:
    cfg = GaussianTrainConfig(
        recipe=recipe, steps=1, samples=40, seed=2, out=str(tmp_path / "g.pt")
    )
    if recipe == "ours":
        cfg = dataclasses.replace(cfg, n_range=(5, 6), batch_size=2)
    train_gaussian(cfg)
    ckpt = load_checkpoint(cfg.out)
    _check(ckpt, 2, "d = 40", "n = 50" if recipe == "paper" else "n uniform in [5, 6]")
    assert ckpt["train_config"]["recipe"] == recipe


def test_gaussian_refuses_a_field_its_recipe_ignores(tmp_path: Path) -> None:
    cfg = GaussianTrainConfig(recipe="paper", batch_size=8, out=str(tmp_path / "g.pt"))
    with pytest.raises(ValueError, match=r"batch_size must be left at its default with "
                       r"recipe='paper' \(it does nothing there\), got 8"):  # fmt: skip
        train_gaussian(cfg)
    assert not (tmp_path / "g.pt").exists()


def test_motion_checkpoint(tmp_path: Path) -> None:
    cfg = dataclasses.replace(tiny_motion(tmp_path), steps=1)
    train_motion(cfg)
    # every source of the mix is named, the transients included (the shipped motion.pt's
    # description, written before this check, leaves them out)
    sources = ("physical formation", "formation transients", "flocking", "Gaussian sampler")
    _check(load_checkpoint(cfg.out), 5, *sources)
