"""IdentifierConfig checks every field, and the combinations, at construction."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import load_checkpoint

BAD = {  # one value per field that must be refused, naming the field
    "pre_layers": (2, 0, 2),
    "pre_out_tanh": 1,
    "residual": "yes",
    "center": None,
    "attention": 0,
    "post_layers": (3, 8, 3),
    "head_layers": (2, 4, 1),
    "head_out": "relu",
    "head_scale": float("nan"),
    "distance_power": 1.0,
    "calibration_components": -1,
    "calibration": "isotonic",
    "standardize": np.array(True),
    "precision": "False",
    "precision_null_threshold": 0.0,
    "solver_iterations": 0,
    "solver_tol": 1j,
    "grad_iterations": 2.5,
    "solver_knn": True,
    "solver_compiled": "cuda",
    "encoder": "transformer",
    "motion": {"neighbours": 16},
}


def test_the_table_names_every_field() -> None:
    assert set(BAD) == {f.name for f in dataclasses.fields(IdentifierConfig)}


@pytest.mark.parametrize(("name", "value"), list(BAD.items()), ids=list(BAD))
def test_a_bad_value_of_any_field_is_refused_at_construction(name: str, value: object) -> None:
    extra = {"precision": True} if name == "precision_null_threshold" else {}
    with pytest.raises(ValueError, match=rf"^{name} must be .*got {re.escape(repr(value))}$"):
        IdentifierConfig(**{name: value, **extra})


def test_layers_that_do_not_chain_fail_at_construction_not_in_forward() -> None:
    with pytest.raises(ValueError, match=r"post_layers must be a tuple starting at .* = 2"):
        IdentifierConfig(post_layers=(3, 8, 3))
    with pytest.raises(ValueError, match=r"post_layers must be a tuple ending at its input size 2"):
        IdentifierConfig(post_layers=(2, 8, 3))  # the residual adds post(f) to f
    plain = IdentifierConfig(residual=False, post_layers=(2, 8, 3))  # no residual: may widen
    adj = GraphIdentifier(plain)(torch.randn(1, 5, 4, 2))
    assert adj.shape == (1, 5, 5)


@pytest.mark.parametrize(
    ("fields", "pattern"),
    [
        ({"calibration": "pairwise", "calibration_components": 2}, "only the monotone"),
        ({"precision_null_threshold": 4.0}, "only the precision block uses it"),
        ({"solver_knn": 8, "solver_compiled": "cpp"}, "cpp does nothing there"),
    ],
)
def test_a_field_that_would_do_nothing_is_an_error(fields: dict, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        IdentifierConfig(**fields)


def test_numbers_follow_the_one_rule() -> None:
    cfg = IdentifierConfig(
        head_scale=np.float32(4.0),
        solver_iterations=np.int64(30),
        grad_iterations=np.int32(5),
        pre_layers=np.array([2, 8, 2]).tolist(),
        residual=np.bool_(True),
    )
    assert type(cfg.head_scale) is float and type(cfg.solver_iterations) is int
    assert cfg.pre_layers == (2, 8, 2) and cfg.residual is True
    assert cfg == IdentifierConfig(
        head_scale=4.0, solver_iterations=30, grad_iterations=5, pre_layers=(2, 8, 2)
    )


def test_presets_and_shipped_checkpoints_are_valid() -> None:
    for preset in ("flocking", "formation", "paper_formation", "paper_flocking"):
        getattr(IdentifierConfig, preset)()
    for path in sorted(Path(__file__).resolve().parents[1].glob("checkpoints/*.pt")):
        raw = dict(load_checkpoint(path)["identifier_config"])
        IdentifierConfig(**raw)
