"""Frozen configuration of the identifier (encoder + solver), with the paper's presets.

Every field is checked at construction (`IdentifierConfig.__post_init__`), so a bad value,
layer sizes that do not chain, or a combination where a field does nothing fails there,
naming the field and the value, instead of in a torch shape error at the first forward.
Numbers follow the one rule of the project: Python or numpy ints and floats are accepted
(and stored as Python numbers); bools, complex numbers and strings are refused.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Literal

from identifier.motion_config import MotionConfig


def _fail(name: str, value: object, rule: str) -> None:
    raise ValueError(f"{name} must be {rule}, got {value!r}")


def _numpy_bool(value: object) -> bool:
    return type(value).__module__ == "numpy" and type(value).__name__ in ("bool", "bool_")


def _is_int(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_real(value: object) -> bool:
    """A Python or numpy int or float; numpy bools are not numbers.Real, Python bools are."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _int(name: str, value: Any, low: int) -> int:
    if not (_is_int(value) and value >= low):
        _fail(name, value, f"an int >= {low}")
    return int(value)


def _layers(name: str, value: Any) -> tuple[int, ...]:
    ok = isinstance(value, tuple | list) and len(value) >= 2
    if not (ok and all(_is_int(v) and v >= 1 for v in value)):
        _fail(name, value, "a tuple of at least 2 layer sizes, each an int >= 1")
    return tuple(int(v) for v in value)


def _choice(name: str, value: Any, options: tuple[object, ...]) -> None:
    if not any(value is o or (type(value) is type(o) and value == o) for o in options):
        _fail(name, value, " or ".join(repr(o) for o in options))


@dataclass(frozen=True)
class IdentifierConfig:
    """Architecture and solver settings of :class:`identifier.GraphIdentifier`.

    The default is our grown configuration for flocking windows (positions in metres); the
    paper's networks are :meth:`paper_formation` and :meth:`paper_flocking`.
    """

    pre_layers: tuple[int, ...] = (2, 16, 16, 2)
    """Per-state MLP layer sizes, input (state dim s) to output (feature dim c), tanh between."""
    pre_out_tanh: bool = False
    """Apply tanh after the last per-state layer too (the paper's networks do)."""
    residual: bool = True
    """Identity-initialised skip connections: features start as the (centred) states and the
    MLPs (zero-initialised last layers) and the attention (zero-initialised gate) learn
    corrections. False gives the paper's plain feed-forward blocks."""
    center: bool = True
    """Subtract the robots' mean state at every time step (translation invariance)."""
    attention: bool = True
    """Self-attention across robots, ``softmax(X'X'ᵀ/√(d·c)) X'`` with X' as query, key, value."""
    post_layers: tuple[int, ...] | None = (2, 16, 2)
    """Per-robot MLP applied after attention to each feature state, or None for none."""
    head_layers: tuple[int, ...] = (1, 8, 1)
    """Layer sizes of each of the α and β heads (input: log of the mean of Y)."""
    head_out: Literal["sigmoid", "tanh"] = "tanh"
    """Squashing of the head output g before ``α = exp(b·g_α)``, ``β = exp(−b·g_β)``."""
    head_scale: float = 6.0
    """The scale b of the heads: α ∈ (e^{−b}, e^{b}) for tanh, (1, e^{b}) for sigmoid."""
    distance_power: float | None = 4.0
    """Initial exponent p of a learned monotone map ``Y ↦ Y^p`` (p > 1 learned) applied to Y
    before the solver, which makes the log-degree solution closer to a fixed-radius graph;
    None feeds Y unchanged (the paper)."""
    calibration_components: int = 4
    """Sigmoids in the learned monotone map from solver weights to edge weights
    (``φ(0) = 0``, values in [0, 1)); 0 returns the solver weights unchanged (the paper)."""
    calibration: Literal["monotone", "pairwise"] = "monotone"
    """monotone: the elementwise map φ(w) above (``calibration_components`` sigmoids);
    pairwise: ``φ(w_ij, Y_ij)``, a small MLP on the pair's log solver weight and log feature
    distance (:class:`identifier.model.PairwiseCalibration`), which can undo the per-robot
    cut-offs of the log-degree solution; ``calibration_components`` is then unused."""
    standardize: bool = False
    """Centre every window on its mean state and divide it by its RMS deviation from it before
    anything else (:func:`identifier.model.standardize`), so the model is unit-free (formation
    errors in cm and Gaussian signals in m look alike). Off for flocking, where the interaction
    range is an absolute distance."""
    precision: bool = False
    """Add the second-order block (:func:`identifier.precision.spectral_precision`): the solver
    sees ``Z_ij = Y_ij^p · exp(−κ·tanh(q̃_ij/q₀))`` with q̃ the spectral precision scores
    normalised per window (:func:`identifier.precision.normalized_scores`) and κ, q₀ learned;
    the pairwise calibration sees ``Y_ij · exp(−κ·tanh(q̃_ij/q₀))``. For long windows of a
    noisy linear team (the formation protocols, d ≫ n). The block abstains (q̃ = 0) where the
    spectrum cannot tell the graph's modes from noise: short windows (a 10-step flocking
    window), and graphs so dense or σ so large that 1/λ_max + σ is within sampling noise of σ."""
    precision_null_threshold: float = 8.0
    """Width of the block's null-mode test (extra connected components), in sampling spreads."""
    solver_iterations: int = 500
    """Iteration cap K of Algorithm 1."""
    solver_tol: float = 1e-5
    """Tolerance ε of Algorithm 1's stopping test: the relative KKT residual in degree space
    (scale-free; see identifier.solver)."""
    grad_iterations: int | None = 20
    """Final solver iterations that carry gradient (None, or more than K: all K)."""
    solver_knn: int | None = None
    """Learn only edges among each robot's k′ nearest candidates (identifier.solver_knn;
    O(n·k′) solver work); None (default) runs the full solver."""
    encoder: Literal["first-order", "motion"] = "first-order"
    """first-order: the self-attention encoder of feature distances (the paper's, grown);
    motion: the motion-aware encoder (:mod:`identifier.motion_encoder`, configured by
    ``motion``). With motion the first-order fields (pre_layers' inner sizes, residual, center,
    attention, post_layers, distance_power, calibration_components, standardize, precision)
    are unused: :meth:`motion_aware` sets them off."""
    motion: MotionConfig = field(default_factory=MotionConfig)
    """The motion encoder's parts (used with ``encoder = "motion"`` only)."""
    solver_compiled: bool | Literal["cpp"] = False
    """Run the no-grad solver iterations as torch.compile'd fused blocks (True; fast at large n,
    the first call per dtype compiles for tens of seconds) or in the C++ kernel ("cpp"; full
    solver only, built once on first use; the kNN solver then runs its eager loop)."""

    @classmethod
    def from_dict(cls, raw: dict[str, object], *, source: str = "config") -> IdentifierConfig:
        """Rebuild a config from :func:`dataclasses.asdict` output (as checkpoints store it):
        lists become tuples and the ``motion`` dict a :class:`MotionConfig`.

        Raises:
            ValueError: for a key that is not a field (naming ``source``).
        """
        data = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"{source} has unknown identifier_config keys {sorted(unknown)}")
        if isinstance(data.get("motion"), dict):
            data["motion"] = MotionConfig(**data["motion"])  # type: ignore[arg-type]
        return cls(**data)  # type: ignore[arg-type]

    def __post_init__(self) -> None:
        """Check every field and the combinations; store numbers as Python numbers.

        Raises:
            ValueError: naming the first field (or pair of fields) that cannot work.
        """
        put = object.__setattr__
        for name in ("pre_out_tanh", "residual", "center", "attention", "standardize", "precision"):
            value = getattr(self, name)
            if _numpy_bool(value):  # numpy's bool: the same choice
                value = bool(value)
            _choice(name, value, (True, False))
            put(self, name, value)
        pre = _layers("pre_layers", self.pre_layers)
        put(self, "pre_layers", pre)
        if self.post_layers is not None:
            post = _layers("post_layers", self.post_layers)
            if post[0] != pre[-1]:
                _fail("post_layers", post, f"a tuple starting at pre_layers[-1] = {pre[-1]}")
            if self.residual and post[-1] != post[0]:
                _fail("post_layers", post, f"a tuple ending at its input size {post[0]} (residual)")
            put(self, "post_layers", post)
        heads = _layers("head_layers", self.head_layers)
        if heads[0] != 1 or heads[-1] != 1:
            _fail("head_layers", heads, "a tuple from 1 input to 1 output (log mean Y -> g)")
        put(self, "head_layers", heads)
        _choice("head_out", self.head_out, ("sigmoid", "tanh"))
        _choice("calibration", self.calibration, ("monotone", "pairwise"))
        _choice("solver_compiled", self.solver_compiled, (False, True, "cpp"))
        _choice("encoder", self.encoder, ("first-order", "motion"))
        if not isinstance(self.motion, MotionConfig):
            _fail("motion", self.motion, "a MotionConfig")
        self._check_numbers(put)
        self._check_combinations()

    def _check_numbers(self, put: Any) -> None:
        for name, low in (("head_scale", 0.0), ("precision_null_threshold", 0.0)):
            value = getattr(self, name)
            if not (_is_real(value) and math.isfinite(value) and value > low):
                _fail(name, value, f"a finite float > {low:g}")
            put(self, name, float(value))
        p = self.distance_power
        if p is not None:
            if not (_is_real(p) and math.isfinite(p) and p > 1):
                _fail("distance_power", p, "a finite float > 1, or None")
            put(self, "distance_power", float(p))
        tol = self.solver_tol
        if not (_is_real(tol) and math.isfinite(tol) and tol >= 0):
            _fail("solver_tol", tol, "a finite float >= 0")
        put(self, "solver_tol", float(tol))
        put(
            self,
            "calibration_components",
            _int("calibration_components", self.calibration_components, 0),
        )
        put(self, "solver_iterations", _int("solver_iterations", self.solver_iterations, 1))
        for name in ("grad_iterations", "solver_knn"):
            if getattr(self, name) is not None:
                put(self, name, _int(name, getattr(self, name), 1))

    def _check_combinations(self) -> None:
        """Refuse a field set where it does nothing (it would silently be ignored)."""
        default = {f.name: f.default for f in dataclasses.fields(self)}
        if self.calibration == "pairwise" and (
            self.calibration_components != default["calibration_components"]
        ):
            _fail(
                "calibration_components",
                self.calibration_components,
                f"left at {default['calibration_components']} with calibration='pairwise' "
                "(it does nothing there: only the monotone calibration uses it)",
            )
        if not self.precision and (
            self.precision_null_threshold != default["precision_null_threshold"]
        ):
            _fail(
                "precision_null_threshold",
                self.precision_null_threshold,
                f"left at {default['precision_null_threshold']} with precision=False "
                "(it does nothing there: only the precision block uses it)",
            )
        if self.solver_knn is not None and self.solver_compiled == "cpp":
            _fail(
                "solver_compiled",
                "cpp",
                "False or True with solver_knn (cpp does nothing there: it runs the full solver)",
            )

    @property
    def state_dim(self) -> int:
        """Input state dimension s."""
        return self.pre_layers[0]

    @property
    def feature_dim(self) -> int:
        """Feature dimension c of the trajectories the distances are computed from."""
        return self.pre_layers[-1] if self.post_layers is None else self.post_layers[-1]

    @classmethod
    def flocking(cls) -> IdentifierConfig:
        """The default with the pairwise calibration φ(w, Y): the online flocking default
        (docs/results.md: held-out F1@|E| 0.88 → 0.99 over the monotone calibration)."""
        return cls(calibration="pairwise")

    @classmethod
    def formation(cls) -> IdentifierConfig:
        """Our formation configuration (``checkpoints/formation.pt``): the grown encoder without
        attention (at d = 10⁴ samples the softmax over robots is the identity, and its sharpness
        would change between training d and test d), wide per-state features, unit-free input,
        the second-order spectral-precision block, learned distance power and the pairwise
        calibration φ(w, Z); 300 solver iterations."""
        return cls(
            pre_layers=(2, 16, 16, 4),
            attention=False,
            post_layers=(4, 16, 4),
            standardize=True,
            precision=True,
            calibration="pairwise",
            solver_iterations=300,
            grad_iterations=20,
        )

    @classmethod
    def motion_aware(cls) -> IdentifierConfig:
        """The motion-aware identifier (``checkpoints/motion.pt``): positions only, any units,
        any frame spacing; motion evidence (acceleration regressions, learned local messages),
        the spectral-precision and distance statistics, a pair network, Algorithm 1 and the
        pairwise calibration φ(w, Y)."""
        return cls(
            distance_power=None,
            calibration="pairwise",
            encoder="motion",
            solver_iterations=300,
            grad_iterations=20,
        )

    @classmethod
    def paper_formation(cls) -> IdentifierConfig:
        """The paper's formation encoder: [2,5,10,5,1] + [1,2,1], sigmoid heads [1,2,1], b = 5."""
        return cls(
            pre_layers=(2, 5, 10, 5, 1),
            pre_out_tanh=True,
            residual=False,
            center=False,
            post_layers=(1, 2, 1),
            head_layers=(1, 2, 1),
            head_out="sigmoid",
            head_scale=5.0,
            distance_power=None,
            calibration_components=0,
            solver_iterations=2000,
            grad_iterations=None,
        )

    @classmethod
    def paper_flocking(cls) -> IdentifierConfig:
        """The paper's flocking encoder: [2,4,4,1], no post MLP, tanh heads [1,2,1], b = 3."""
        return cls(
            pre_layers=(2, 4, 4, 1),
            pre_out_tanh=True,
            residual=False,
            center=False,
            post_layers=None,
            head_layers=(1, 2, 1),
            head_out="tanh",
            head_scale=3.0,
            distance_power=None,
            calibration_components=0,
            solver_iterations=2000,
            grad_iterations=None,
        )
