"""Configuration of the motion-aware encoder (:class:`identifier.motion_encoder.MotionEncoder`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["MotionConfig"]


def _check_int(name: str, value: object, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"motion.{name} must be an int >= {low}, got {value!r}")


def _check_float(name: str, value: object, *, positive: bool) -> None:
    """A finite real number, > 0 (``positive``) or >= 0."""
    real = isinstance(value, int | float) and not isinstance(value, bool)
    number = float(value) if real else math.nan  # type: ignore[arg-type]
    if not math.isfinite(number) or number < 0 or (positive and number == 0):
        bound = "> 0" if positive else ">= 0"
        raise ValueError(f"motion.{name} must be a finite float {bound}, got {value!r}")


_REQUIRES = (
    ("reciprocal", "use_global", "the reciprocal regressions are global regressions"),
    ("attractive", "use_global", "the attractive regressions are global regressions"),
    ("equal_gain", "attractive", "the posterior starts from the attractive fits"),
)
"""(field, the field it needs, why): a part switched on without the part it builds on."""


@dataclass(frozen=True)
class MotionConfig:
    """The motion encoder's parts: fixed regressions, the learned local basis, the pair network.

    Every field is validated at construction (ValueError naming the field and the value).
    """

    neighbours: int = 16
    """k: candidates per robot (nearest by window-mean distance) of the learned local
    regression; ``min(k, n − 1)`` are used."""
    basis: int = 1
    """K: learned messages ``g_k(r_ij)Δx_ij + h_k(r_ij)Δv_ij`` per candidate j in the local
    regression of robot i's acceleration (one gain each); 0: the fixed linear messages
    ``Δx_ij, Δv_ij`` instead."""
    basis_hidden: int = 16
    """Hidden width of the message-function network (inputs: log distances)."""
    local_samples: int = 256
    """At most this many frames (evenly spaced) enter the local regression (its cost is
    linear in them; the global regressions always use every frame)."""
    local_ridge: float = 1e-3
    """Tikhonov weight of the local regression (on its normalised Gram matrix)."""
    prior_weight: float = 1.0
    """Fixed (not learned) weight of the acceleration regression's pooled evidence
    ``slog(t_ij + t_ji)`` in the pair logit; the pair network learns corrections on top, so
    windows unlike the training mix fall back to the regression's ranking (0: no prior)."""
    hidden: int = 64
    """Width of the pair network."""
    node_rounds: int = 1
    """Rounds of pair → robot → pair aggregation in the pair network (0: pairs alone)."""
    use_global: bool = True
    """Feed the global acceleration and velocity regressions' t-statistics (fixed statistics)."""
    use_local: bool = True
    """Feed the learned local regression (learned message functions)."""
    use_precision: bool = True
    """Feed the spectral-precision scores (fixed statistic, for i.i.d. or slow signals)."""
    precision_min_ratio: float = 0.0
    """Feed them only on windows of at least this many frames per robot (d >= ratio × n), zeros
    elsewhere: a covariance of n robots from fewer frames is noise (0: every window, as the
    checkpoints before it)."""
    use_distance: bool = True
    """Feed the window-mean distances (in units of the window's nearest-neighbour distance)."""
    reciprocal: bool = False
    """Also feed the reciprocal regressions (every robot's equation solved jointly with
    ``c_ij = c_ji``, :mod:`identifier.motion_reciprocal`) and take the fixed prior from the
    reciprocal acceleration regression; needs ``use_global``. False: the first checkpoints."""
    attractive: bool = False
    """Also feed the attractive reciprocal regressions (the joint solve with ``c_ij = c_ji >= 0``,
    :mod:`identifier.motion_attractive`) and take the fixed prior from the attractive
    acceleration regression; needs ``use_global``. False: the checkpoints before it."""
    equal_gain: bool = False
    """Also feed the equal-gain posteriors (the attractive fits' edge log-odds when every edge
    shares one gain, :mod:`identifier.motion_equal_gain`), acceleration and first order; needs
    ``attractive``. False: the checkpoints before it."""
    equal_gain_prior: bool = False
    """Take the fixed prior from the equal-gain acceleration log-odds, ``slog(logit_ij)``,
    instead of the attractive fit's ``slog(t_ij)`` (needs ``equal_gain``): on formation
    windows it is within 0.015 AUROC of the Bayes bound (benchmarks/physical_bound.py)."""
    global_ridge: float = 1e-6
    """Tikhonov weight of the global regressions (on their normalised Gram matrices)."""
    contact_margin: float = 0.0
    """m > 1: drop from robot i's local regression every frame at which i touches another robot
    (:func:`identifier.motion_local.contact_frames`: a nearest distance below m × the window's
    smallest pair distance, at any of the three frames of a second difference): contact
    impulses are pairwise forces no message carries, and on flocking windows with link outages
    they dominate the accelerations (scripts/flocking_outage_oracle.py); 0: every frame."""
    correction_bound: float = 0.0
    """c > 0: the pair network's output enters the logit as ``c·tanh(net / c)``, a correction of
    at most ±c to the fixed prior, so strong fixed evidence (a noise-free window's regression)
    cannot be overturned by the network extrapolating; 0: unbounded (the first checkpoints)."""
    weight_head: bool = False
    """A learned per-pair term r_ij (a linear read-out of the pair network's embedding, which
    sees the distances and the window context) added inside the pairwise calibration,
    ``σ(a·log(w + ε) + c + MLP(log(w + ε), log y) + r_ij)``: the output weight may then depend
    on the pair's geometry, not only on its solver weight and logit (flocking truths are graded
    by distance, and Algorithm 1's degree barrier shrinks every weight of a dense window); it
    starts at 0, so the model starts as without it. Needs the pairwise calibration. False: the
    checkpoints before it."""

    def __post_init__(self) -> None:
        """Validate every field (ValueError naming the field and the value)."""
        _check_int("neighbours", self.neighbours, 1)
        _check_int("basis", self.basis, 0)
        _check_int("basis_hidden", self.basis_hidden, 1)
        _check_int("local_samples", self.local_samples, 3)
        _check_int("hidden", self.hidden, 1)
        _check_int("node_rounds", self.node_rounds, 0)
        for name in ("contact_margin", "correction_bound", "precision_min_ratio", "prior_weight"):
            _check_float(name, getattr(self, name), positive=False)
        for name in ("local_ridge", "global_ridge"):
            _check_float(name, getattr(self, name), positive=True)
        margin = self.contact_margin
        if margin != 0 and not margin > 1:
            raise ValueError(f"motion.contact_margin must be 0 (off) or > 1, got {margin!r}")
        if margin > 0 and not self.use_local:
            raise ValueError(
                f"motion.contact_margin = {margin} does nothing with use_local = False; set "
                "contact_margin = 0"
            )
        weight = self.prior_weight
        if weight > 0 and not self.use_global:
            raise ValueError(
                f"motion.prior_weight = {weight} does nothing with use_global = False; set "
                "prior_weight = 0"
            )
        for name in (
            "use_global",
            "use_local",
            "use_precision",
            "use_distance",
            "reciprocal",
            "attractive",
            "equal_gain",
            "equal_gain_prior",
            "weight_head",
        ):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"motion.{name} must be a bool, got {getattr(self, name)!r}")
        if not (self.use_global or self.use_local or self.use_precision or self.use_distance):
            raise ValueError(
                "motion: at least one of use_global, use_local, use_precision, "
                "use_distance must be True, got all False"
            )
        for name, needs, why in _REQUIRES:
            if getattr(self, name) and not getattr(self, needs):
                raise ValueError(
                    f"motion.{name} = True needs {needs} = True ({why}), got {needs} = False"
                )
        if self.equal_gain_prior and not self.equal_gain:
            raise ValueError(
                "motion.equal_gain_prior = True does nothing with equal_gain = False; set "
                "equal_gain = True"
            )
        if self.basis > 0 and not self.use_local:
            raise ValueError(
                f"motion.basis = {self.basis} does nothing with use_local = False; set basis = 0"
            )
