"""Frozen configuration of the identifier, by part, with the named presets in one place.

:class:`IdentifierConfig` holds four parts (:mod:`identifier.config_parts`): ``encoder`` (what
maps a window to distances and the solver's α, β), ``features`` (what the solver sees of those
distances), ``solver`` (Algorithm 1) and ``calibration`` (solver weights to edge weights).
Every field is checked at construction, and so is every combination where a field does nothing
(ValueError naming ``<part>.<field>`` and the value), instead of in a torch shape error at the
first forward. :meth:`IdentifierConfig.from_dict` also reads the flat configs of checkpoints
written before the parts existed (:mod:`identifier.config_legacy`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from identifier.config_legacy import nested
from identifier.config_parts import (
    CalibrationConfig,
    EncoderConfig,
    FeaturesConfig,
    SolverConfig,
    fail,
)
from identifier.motion_config import MotionConfig

__all__ = [
    "PRESETS",
    "CalibrationConfig",
    "EncoderConfig",
    "FeaturesConfig",
    "IdentifierConfig",
    "SolverConfig",
]

PARTS: dict[str, type] = {
    "encoder": EncoderConfig,
    "features": FeaturesConfig,
    "solver": SolverConfig,
    "calibration": CalibrationConfig,
}


@dataclass(frozen=True)
class IdentifierConfig:
    """Architecture and solver settings of :class:`identifier.GraphIdentifier`, by part.

    The default is our grown configuration for flocking windows (positions in metres); the
    named presets (:data:`PRESETS`) are the shipped models' and the paper's networks.
    """

    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    """The encoder: first-order (self-attention over feature trajectories) or motion-aware."""
    features: FeaturesConfig = field(default_factory=FeaturesConfig)
    """What the solver sees: a learned power of Y, unit-free input, the precision block."""
    solver: SolverConfig = field(default_factory=SolverConfig)
    """Algorithm 1: iteration cap, tolerance, gradient depth, kNN candidates, back-end."""
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)
    """The map from solver weights to edge weights: monotone or pairwise."""

    def __post_init__(self) -> None:
        """Check the parts' types and the combinations across parts.

        Raises:
            ValueError: naming the first field that cannot work or does nothing.
        """
        for name, cls in PARTS.items():
            if not isinstance(getattr(self, name), cls):
                fail(name, getattr(self, name), f"a {cls.__name__}")
        if self.encoder.kind == "motion" and self.features.standardize:
            rule = "left at False with encoder.kind='motion' (it does nothing there)"
            fail("features.standardize", True, rule)
        if self.encoder.motion.weight_head and self.calibration.kind != "pairwise":
            rule = "False unless calibration.kind='pairwise' (the head's term enters it)"
            fail("encoder.motion.weight_head", True, rule)

    @classmethod
    def from_dict(cls, raw: dict[str, object], *, source: str = "config") -> IdentifierConfig:
        """Rebuild a config from :func:`dataclasses.asdict` output (as checkpoints store it),
        nested by part or flat (checkpoints before the parts): lists become tuples.

        Raises:
            ValueError: for a key that is not a field (naming ``source``).
        """
        data = nested(raw, source)
        parts: dict[str, Any] = {}
        for name, part_cls in PARTS.items():
            values: dict[str, Any] = {
                k: tuple(v) if isinstance(v, list) else v for k, v in data[name].items()
            }
            known = {f.name for f in dataclasses.fields(part_cls)}
            unknown = set(values) - known
            if unknown:
                raise ValueError(f"{source} has unknown identifier_config keys "
                                 f"{sorted(f'{name}.{k}' for k in unknown)}")  # fmt: skip
            if isinstance(values.get("motion"), dict):
                values["motion"] = MotionConfig(**values["motion"])
            parts[name] = part_cls(**values)
        return cls(**parts)

    def replace(self, **parts: dict[str, Any]) -> IdentifierConfig:
        """A copy with some fields of some parts replaced, checked like a new config:
        ``cfg.replace(solver={"iterations": 60}, calibration={"kind": "pairwise"})``.

        Raises:
            ValueError: for a part that does not exist, or a value the part refuses.
        """
        unknown = set(parts) - set(PARTS)
        if unknown:
            raise ValueError(f"parts must be among {sorted(PARTS)}, got {sorted(unknown)}")
        new = {name: dataclasses.replace(getattr(self, name), **v) for name, v in parts.items()}
        return dataclasses.replace(self, **new)

    @property
    def state_dim(self) -> int:
        """Input state dimension s."""
        return self.encoder.state_dim

    # ----- the named presets (one place) --------------------------------------------------
    @classmethod
    def preset(cls, name: str) -> IdentifierConfig:
        """The preset called ``name`` (one of :data:`PRESETS`)."""
        if name not in PRESETS:
            raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
        return PRESETS[name]()

    @classmethod
    def flocking(cls) -> IdentifierConfig:
        """The default with the pairwise calibration φ(w, Y): the online flocking default
        (docs/results.md: held-out F1@|E| 0.88 → 0.99 over the monotone calibration)."""
        return cls(calibration=CalibrationConfig(kind="pairwise"))

    @classmethod
    def formation(cls) -> IdentifierConfig:
        """Our formation configuration (``checkpoints/formation.pt``): the grown encoder without
        attention (at d = 10⁴ samples the softmax over robots is the identity, and its sharpness
        would change between training d and test d), wide per-state features, unit-free input,
        the second-order spectral-precision block, learned distance power and the pairwise
        calibration φ(w, Z); 300 solver iterations."""
        return cls(
            encoder=EncoderConfig(
                pre_layers=(2, 16, 16, 4), attention=False, post_layers=(4, 16, 4)
            ),
            features=FeaturesConfig(standardize=True, precision=True),
            solver=SolverConfig(iterations=300, grad_iterations=20),
            calibration=CalibrationConfig(kind="pairwise"),
        )

    @classmethod
    def motion_aware(cls) -> IdentifierConfig:
        """The motion-aware identifier (``checkpoints/motion.pt``): positions only, any units,
        any frame spacing; motion evidence (per-robot, reciprocal and attractive regressions,
        learned local messages), the spectral-precision statistic on windows of at least 20
        frames per robot, the distance statistics, a pair network whose correction (±4 logits)
        adds to a fixed prior (the attractive acceleration regression's evidence), Algorithm 1
        and the pairwise calibration φ(w, Y). The equal-gain channels (``equal_gain``,
        ``equal_gain_prior``) and the contact mask of the local regression (``contact_margin``)
        are off: models trained with them did not beat it (results.md)."""
        return cls(
            encoder=EncoderConfig(
                kind="motion",
                motion=MotionConfig(
                    reciprocal=True,
                    attractive=True,
                    global_ridge=1e-10,
                    correction_bound=4.0,
                    precision_min_ratio=20.0,
                ),
            ),
            features=FeaturesConfig(distance_power=None),
            solver=SolverConfig(iterations=300, grad_iterations=20),
            calibration=CalibrationConfig(kind="pairwise"),
        )

    @classmethod
    def paper_formation(cls) -> IdentifierConfig:
        """The paper's formation encoder: [2,5,10,5,1] + [1,2,1], sigmoid heads [1,2,1], b = 5."""
        return cls(
            encoder=EncoderConfig(
                pre_layers=(2, 5, 10, 5, 1),
                pre_out_tanh=True,
                residual=False,
                center=False,
                post_layers=(1, 2, 1),
                head_layers=(1, 2, 1),
                head_out="sigmoid",
                head_scale=5.0,
            ),
            features=FeaturesConfig(distance_power=None),
            solver=SolverConfig(iterations=2000, grad_iterations=None),
            calibration=CalibrationConfig(components=0),
        )

    @classmethod
    def paper_flocking(cls) -> IdentifierConfig:
        """The paper's flocking encoder: [2,4,4,1], no post MLP, tanh heads [1,2,1], b = 3."""
        return cls(
            encoder=EncoderConfig(
                pre_layers=(2, 4, 4, 1),
                pre_out_tanh=True,
                residual=False,
                center=False,
                post_layers=None,
                head_layers=(1, 2, 1),
                head_out="tanh",
                head_scale=3.0,
            ),
            features=FeaturesConfig(distance_power=None),
            solver=SolverConfig(iterations=2000, grad_iterations=None),
            calibration=CalibrationConfig(components=0),
        )


PRESETS: dict[str, Callable[[], IdentifierConfig]] = {
    "default": IdentifierConfig,
    "flocking": IdentifierConfig.flocking,
    "formation": IdentifierConfig.formation,
    "motion_aware": IdentifierConfig.motion_aware,
    "paper_formation": IdentifierConfig.paper_formation,
    "paper_flocking": IdentifierConfig.paper_flocking,
}
"""Every named configuration: the default, the shipped models' and the paper's networks."""
