"""The four parts of :class:`identifier.IdentifierConfig`: encoder, features, solver, calibration.

Each part checks its own fields at construction (ValueError naming ``<part>.<field>`` and the
value), including a field set where it does nothing. Numbers follow the one rule of the project:
Python or numpy ints and floats are accepted (and stored as Python numbers); bools, complex
numbers and strings are refused.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Literal

from identifier.motion_config import MotionConfig

__all__ = ["CalibrationConfig", "EncoderConfig", "FeaturesConfig", "SolverConfig", "fail"]

SolverMethod = Literal["auto", "cpp", "eager", "compile"]


def fail(name: str, value: object, rule: str) -> None:
    """Raise ``ValueError("<name> must be <rule>, got <value>")``."""
    raise ValueError(f"{name} must be {rule}, got {value!r}")


def _is_int(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_real(value: object) -> bool:
    """A Python or numpy int or float; numpy bools are not numbers.Real, Python bools are."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _int(name: str, value: Any, low: int) -> int:
    if not (_is_int(value) and value >= low):
        fail(name, value, f"an int >= {low}")
    return int(value)


def _real(name: str, value: Any, low: float, strict: bool = True) -> float:
    ok = _is_real(value) and math.isfinite(value) and (value > low if strict else value >= low)
    if not ok:
        fail(name, value, f"a finite float {'>' if strict else '>='} {low:g}")
    return float(value)


def _layers(name: str, value: Any) -> tuple[int, ...]:
    ok = isinstance(value, tuple | list) and len(value) >= 2
    if not (ok and all(_is_int(v) and v >= 1 for v in value)):
        fail(name, value, "a tuple of at least 2 layer sizes, each an int >= 1")
    return tuple(int(v) for v in value)


def _choice(name: str, value: Any, options: tuple[object, ...]) -> Any:
    if type(value).__module__ == "numpy" and type(value).__name__ in ("bool", "bool_"):
        value = bool(value)  # numpy's bool: the same choice
    if not any(value is o or (type(value) is type(o) and value == o) for o in options):
        fail(name, value, " or ".join(repr(o) for o in options))
    return value


def _unused(part: object, names: tuple[str, ...], why: str) -> None:
    """Refuse any of ``names`` set away from its default: it would silently do nothing."""
    for f in dataclasses.fields(part):  # type: ignore[arg-type]
        if f.name not in names:
            continue
        default = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
        value = getattr(part, f.name)
        if value != default:
            prefix = type(part).__name__.removesuffix("Config").lower()
            fail(f"{prefix}.{f.name}", value, f"left at {default!r} {why} (it does nothing there)")


@dataclass(frozen=True)
class EncoderConfig:
    """What maps a window to the solver's distances Y and its α, β."""

    kind: Literal["first-order", "motion"] = "first-order"
    """first-order: the self-attention encoder of feature distances (the paper's, grown);
    motion: the motion-aware encoder (:mod:`identifier.motion_encoder`, configured by
    ``motion``; the first-order fields below but ``pre_layers[0]``, the heads and their scale
    do nothing there)."""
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
    motion: MotionConfig = field(default_factory=MotionConfig)
    """The motion encoder's parts (``kind = "motion"`` only)."""

    FIRST_ORDER_ONLY = ("pre_out_tanh", "residual", "center", "attention", "post_layers",
                        "head_out")  # fmt: skip
    """Fields the motion encoder does not read (and ``pre_layers`` beyond its input size)."""

    def __post_init__(self) -> None:
        """Check every field and how they chain (ValueError naming the first that cannot)."""
        put = object.__setattr__
        put(self, "kind", _choice("encoder.kind", self.kind, ("first-order", "motion")))
        for name in ("pre_out_tanh", "residual", "center", "attention"):
            put(self, name, _choice(f"encoder.{name}", getattr(self, name), (True, False)))
        pre = _layers("encoder.pre_layers", self.pre_layers)
        put(self, "pre_layers", pre)
        if self.post_layers is not None:
            post = _layers("encoder.post_layers", self.post_layers)
            if post[0] != pre[-1]:
                fail("encoder.post_layers", post, f"a tuple starting at pre_layers[-1] = {pre[-1]}")
            if self.residual and post[-1] != post[0]:
                fail("encoder.post_layers", post,
                     f"a tuple ending at its input size {post[0]} (residual)")  # fmt: skip
            put(self, "post_layers", post)
        heads = _layers("encoder.head_layers", self.head_layers)
        if heads[0] != 1 or heads[-1] != 1:
            fail("encoder.head_layers", heads, "a tuple from 1 input to 1 output (log mean Y -> g)")
        put(self, "head_layers", heads)
        put(self, "head_out", _choice("encoder.head_out", self.head_out, ("sigmoid", "tanh")))
        put(self, "head_scale", _real("encoder.head_scale", self.head_scale, 0.0))
        if not isinstance(self.motion, MotionConfig):
            fail("encoder.motion", self.motion, "a MotionConfig")
        if self.kind == "first-order":
            _unused(self, ("motion",), "with encoder.kind='first-order'")
        else:
            _unused(self, self.FIRST_ORDER_ONLY, "with encoder.kind='motion'")
            default = EncoderConfig().pre_layers
            if pre[1:] != default[1:]:
                fail("encoder.pre_layers", pre, f"(s, {', '.join(map(str, default[1:]))}) with "
                     "encoder.kind='motion' (only its input size s is read: it does nothing "
                     "there)")  # fmt: skip

    @property
    def state_dim(self) -> int:
        """Input state dimension s."""
        return self.pre_layers[0]


@dataclass(frozen=True)
class FeaturesConfig:
    """What the solver sees of the encoder's distances Y: a power, unit-free input, precision."""

    distance_power: float | None = 4.0
    """Initial exponent p of a learned monotone map ``Y ↦ Y^p`` (p > 1 learned) applied to Y
    before the solver, which makes the log-degree solution closer to a fixed-radius graph;
    None feeds Y unchanged (the paper)."""
    standardize: bool = False
    """Centre every window on its mean state and divide it by its RMS deviation from it before
    anything else (:func:`identifier.model.standardize`), so the model is unit-free (formation
    errors in cm and Gaussian signals in m look alike). Off for flocking, where the interaction
    range is an absolute distance. First-order encoder only."""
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

    def __post_init__(self) -> None:
        """Check every field (ValueError naming the first that cannot work)."""
        put = object.__setattr__
        for name in ("standardize", "precision"):
            put(self, name, _choice(f"features.{name}", getattr(self, name), (True, False)))
        p = self.distance_power
        if p is not None:
            if not (_is_real(p) and math.isfinite(p) and p > 1):
                fail("features.distance_power", p, "a finite float > 1, or None")
            put(self, "distance_power", float(p))
        thr = _real("features.precision_null_threshold", self.precision_null_threshold, 0.0)
        put(self, "precision_null_threshold", thr)
        if not self.precision:
            _unused(self, ("precision_null_threshold",), "with features.precision=False")


@dataclass(frozen=True)
class SolverConfig:
    """Algorithm 1 as the model runs it (:func:`identifier.solve_graph`)."""

    iterations: int = 500
    """Iteration cap K of Algorithm 1."""
    tol: float = 1e-5
    """Stopping tolerance ε on the relative KKT residual (:mod:`identifier.solver`)."""
    grad_iterations: int | None = 20
    """Final solver iterations that carry gradient (None, or more than K: all K)."""
    knn: int | None = None
    """Learn only edges among each robot's k′ nearest candidates (:func:`identifier
    .solve_graph_knn`; O(n·k′) solver work); None (default) runs the full solver."""
    method: SolverMethod = "auto"
    """The solver back-end (:mod:`identifier.solver`): auto (native kernels on CPU where
    built, else eager), cpp, eager or compile (``torch.compile``'d blocks)."""

    def __post_init__(self) -> None:
        """Check every field (ValueError naming the first that cannot work)."""
        put = object.__setattr__
        put(self, "iterations", _int("solver.iterations", self.iterations, 1))
        put(self, "tol", _real("solver.tol", self.tol, 0.0, strict=False))
        for name in ("grad_iterations", "knn"):
            if getattr(self, name) is not None:
                put(self, name, _int(f"solver.{name}", getattr(self, name), 1))
        put(self, "method", _choice("solver.method", self.method, ("auto", "cpp", "eager",
                                                                   "compile")))  # fmt: skip


@dataclass(frozen=True)
class CalibrationConfig:
    """The learned map from solver weights to edge weights."""

    kind: Literal["monotone", "pairwise"] = "monotone"
    """monotone: an elementwise map φ(w) of ``components`` sigmoids (``φ(0) = 0``, values in
    [0, 1)); pairwise: ``φ(w_ij, Y_ij)``, a small MLP on the pair's log solver weight and log
    feature distance (:class:`identifier.model.PairwiseCalibration`), which can undo the
    per-robot cut-offs of the log-degree solution."""
    components: int = 4
    """Sigmoids of the monotone map; 0 returns the solver weights unchanged (the paper)."""

    def __post_init__(self) -> None:
        """Check every field (ValueError naming the first that cannot work)."""
        object.__setattr__(self, "kind", _choice("calibration.kind", self.kind,
                                                 ("monotone", "pairwise")))  # fmt: skip
        object.__setattr__(self, "components", _int("calibration.components", self.components, 0))
        if self.kind == "pairwise":
            _unused(self, ("components",), "with calibration.kind='pairwise'")
