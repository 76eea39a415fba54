"""IdentifierConfig: four parts, every field and every idle combination checked at construction;
the named presets; the flat configs of older checkpoints read through the legacy path."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from identifier import GraphIdentifier, IdentifierConfig
from identifier.checkpoint import load_checkpoint
from identifier.config import (
    PRESETS,
    CalibrationConfig,
    EncoderConfig,
    FeaturesConfig,
    SolverConfig,
)
from identifier.config_legacy import FLAT, nested
from identifier.motion_config import MotionConfig

BAD = {  # one value per field of each part that must be refused, naming <part>.<field>
    "encoder": {
        "kind": "transformer",
        "pre_layers": (2, 0, 2),
        "pre_out_tanh": 1,
        "residual": "yes",
        "center": None,
        "attention": 0,
        "post_layers": (3, 8, 3),
        "head_layers": (2, 4, 1),
        "head_out": "relu",
        "head_scale": float("nan"),
        "motion": {"neighbours": 16},
    },
    "features": {
        "distance_power": 1.0,
        "standardize": np.array(True),
        "precision": "False",
        "precision_null_threshold": 0.0,
    },
    "solver": {
        "iterations": 0,
        "tol": 1j,
        "grad_iterations": 2.5,
        "knn": True,
        "method": "cuda",
    },
    "calibration": {"components": -1, "kind": "isotonic"},
}
PART = {"encoder": EncoderConfig, "features": FeaturesConfig, "solver": SolverConfig,
        "calibration": CalibrationConfig}  # fmt: skip
CASES = [(p, f, v) for p, fields in BAD.items() for f, v in fields.items()]


def test_the_table_names_every_field_of_every_part() -> None:
    assert set(BAD) == {f.name for f in dataclasses.fields(IdentifierConfig)}
    for part, cls in PART.items():
        assert set(BAD[part]) == {f.name for f in dataclasses.fields(cls)}, part


@pytest.mark.parametrize(("part", "name", "value"), CASES, ids=[f"{p}.{f}" for p, f, _ in CASES])
def test_a_bad_value_of_any_field_is_refused_at_construction(
    part: str, name: str, value: object
) -> None:
    extra = {"precision": True} if name == "precision_null_threshold" else {}
    pattern = rf"^{part}\.{name} must be .*got {re.escape(repr(value))}$"
    with pytest.raises(ValueError, match=pattern):
        PART[part](**{name: value, **extra})


def test_a_part_of_the_wrong_type_is_refused() -> None:
    with pytest.raises(ValueError, match=r"^solver must be a SolverConfig, got \{"):
        IdentifierConfig(solver={"iterations": 3})  # type: ignore[arg-type]


def test_layers_that_do_not_chain_fail_at_construction_not_in_forward() -> None:
    with pytest.raises(ValueError, match=r"post_layers must be a tuple starting at .* = 2"):
        EncoderConfig(post_layers=(3, 8, 3))
    with pytest.raises(ValueError, match=r"post_layers must be a tuple ending at its input size 2"):
        EncoderConfig(post_layers=(2, 8, 3))  # the residual adds post(f) to f
    plain = IdentifierConfig(encoder=EncoderConfig(residual=False, post_layers=(2, 8, 3)))
    adj = GraphIdentifier(plain)(torch.randn(1, 5, 4, 2))
    assert adj.shape == (1, 5, 5)


@pytest.mark.parametrize(
    ("build", "pattern"),
    [
        (lambda: CalibrationConfig(kind="pairwise", components=2), r"calibration\.components"),
        (lambda: FeaturesConfig(precision_null_threshold=4.0), r"features\.precision=False"),
        (lambda: EncoderConfig(kind="motion", attention=False), r"encoder\.attention .*motion"),
        (lambda: EncoderConfig(kind="motion", pre_layers=(2, 8, 2)), r"encoder\.pre_layers"),
        (
            lambda: EncoderConfig(motion=dataclasses.replace(EncoderConfig().motion, basis=2)),
            r"encoder\.motion .*first-order",
        ),
        (
            lambda: IdentifierConfig(
                encoder=EncoderConfig(kind="motion"), features=FeaturesConfig(standardize=True)
            ),
            r"features\.standardize .*motion",
        ),
    ],
)
def test_a_field_that_would_do_nothing_is_an_error(build, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern + r".*it does nothing there"):
        build()


def test_numbers_follow_the_one_rule() -> None:
    cfg = IdentifierConfig(
        encoder=EncoderConfig(
            head_scale=np.float32(4.0), pre_layers=np.array([2, 8, 2]).tolist(),
            residual=np.bool_(True), post_layers=(2, 8, 2),
        ),
        solver=SolverConfig(iterations=np.int64(30), grad_iterations=np.int32(5)),
    )  # fmt: skip
    assert type(cfg.encoder.head_scale) is float and type(cfg.solver.iterations) is int
    assert cfg.encoder.pre_layers == (2, 8, 2) and cfg.encoder.residual is True
    assert cfg == IdentifierConfig().replace(
        encoder={"head_scale": 4.0, "pre_layers": (2, 8, 2), "post_layers": (2, 8, 2)},
        solver={"iterations": 30, "grad_iterations": 5},
    )


def test_replace_checks_like_construction_and_names_a_missing_part() -> None:
    cfg = IdentifierConfig.motion_aware().replace(solver={"iterations": 7})
    assert cfg.solver.iterations == 7 and cfg.encoder == IdentifierConfig.motion_aware().encoder
    with pytest.raises(ValueError, match=r"solver\.iterations must be an int >= 1, got 0"):
        cfg.replace(solver={"iterations": 0})
    with pytest.raises(ValueError, match=r"parts must be among .* got \['heads'\]"):
        cfg.replace(heads={"scale": 1.0})


def test_presets_live_in_one_table_and_round_trip_through_dicts() -> None:
    assert set(PRESETS) == {"default", "flocking", "formation", "motion_aware",
                            "paper_formation", "paper_flocking"}  # fmt: skip
    for name, build in PRESETS.items():
        cfg = IdentifierConfig.preset(name)
        assert cfg == build() and IdentifierConfig.from_dict(dataclasses.asdict(cfg)) == cfg
    assert IdentifierConfig.preset("motion_aware") == IdentifierConfig.motion_aware()
    with pytest.raises(ValueError, match=r"preset must be one of .*got 'fast'"):
        IdentifierConfig.preset("fast")


def test_every_flat_field_has_one_place_and_the_back_end_keeps_its_meaning() -> None:
    places = list(FLAT.values())
    assert len(set(places)) == len(places)
    for part, name in places:
        assert name in {f.name for f in dataclasses.fields(PART[part])}, (part, name)
    for old, new in ((False, "auto"), (True, "compile"), ("cpp", "cpp")):
        assert nested({"solver_compiled": old}, "t")["solver"]["method"] == new
    with pytest.raises(ValueError, match=r"^old: solver_compiled must be False, True or 'cpp'"):
        nested({"solver_compiled": 1}, "old")
    with pytest.raises(ValueError, match=r"old has unknown identifier_config keys \['width'\]"):
        IdentifierConfig.from_dict({"width": 3}, source="old")


def test_shipped_flat_checkpoints_read_field_for_field() -> None:
    """Every field a shipped model reads keeps its value; with the motion encoder the fields
    it never read (first-order layers, standardize) are the only ones reset."""
    root = Path(__file__).resolve().parents[1]
    paths = sorted(root.glob("checkpoints/*.pt"))
    assert any(p.name == "motion.pt" for p in paths) and len(paths) >= 7
    unread = {*EncoderConfig.FIRST_ORDER_ONLY, "pre_layers", "standardize"}
    flat_free: list[str] = []
    for path in paths:
        raw = dict(load_checkpoint(path)["identifier_config"])
        cfg = IdentifierConfig.from_dict(raw)
        if "solver_iterations" not in raw:  # written by parts (retrained): it reads back whole
            for part, stored in raw.items():  # every stored field, every part, as loaded
                got = dataclasses.asdict(getattr(cfg, part))
                if part == "encoder" and isinstance(stored.get("motion"), dict):
                    # motion fields newer than the checkpoint load at the old behaviour
                    newer = {k: v for k, v in got["motion"].items() if k not in stored["motion"]}
                    assert newer == {k: v for k, v in dataclasses.asdict(MotionConfig()).items()
                                     if k in newer}, (path.name, newer)  # fmt: skip
                    got["motion"] = {k: v for k, v in got["motion"].items() if k not in newer}
                assert got == stored, (path.name, part)
            assert IdentifierConfig.from_dict(dataclasses.asdict(cfg)) == cfg
            flat_free.append(path.name)
            continue
        motion = raw.get("encoder") == "motion"
        assert motion == (cfg.encoder.kind == "motion")
        for key, (part, name) in FLAT.items():
            if key not in raw or key == "solver_compiled" or (motion and key in unread):
                continue
            got = getattr(getattr(cfg, part), name)
            want = tuple(raw[key]) if isinstance(raw[key], list) else raw[key]
            if key == "motion":  # fields newer than the checkpoint keep the old behaviour
                got = dataclasses.asdict(got)
                newer = {k: v for k, v in got.items() if k not in want}
                assert newer == {k: v for k, v in dataclasses.asdict(MotionConfig()).items()
                                 if k in newer}, (path.name, newer)  # fmt: skip
                got = {k: v for k, v in got.items() if k in want}
            assert got == want, (path.name, key, got, want)
        assert cfg.state_dim == raw["pre_layers"][0]
    assert flat_free == ["motion.pt"]  # the one checkpoint retrained since configs went by parts
