"""Read the flat identifier configs of checkpoints written before the config had parts.

A flat config (``{"pre_layers": ..., "solver_iterations": ..., "calibration": "pairwise",
...}``) becomes the nested ``{"encoder": {...}, "features": {...}, "solver": {...},
"calibration": {...}}`` of :class:`identifier.IdentifierConfig`, field by field; the solver's
``solver_compiled`` (False, True, "cpp") becomes ``method`` ("auto", "compile", "cpp"), the
back-end each value selected. With the motion encoder, fields that did nothing there are reset
to their defaults (the model never read them, so its outputs are the same).
"""

from __future__ import annotations

from typing import Any

from identifier.config_parts import EncoderConfig

__all__ = ["FLAT", "nested"]

FLAT: dict[str, tuple[str, str]] = {
    "encoder": ("encoder", "kind"),
    "pre_layers": ("encoder", "pre_layers"),
    "pre_out_tanh": ("encoder", "pre_out_tanh"),
    "residual": ("encoder", "residual"),
    "center": ("encoder", "center"),
    "attention": ("encoder", "attention"),
    "post_layers": ("encoder", "post_layers"),
    "head_layers": ("encoder", "head_layers"),
    "head_out": ("encoder", "head_out"),
    "head_scale": ("encoder", "head_scale"),
    "motion": ("encoder", "motion"),
    "distance_power": ("features", "distance_power"),
    "standardize": ("features", "standardize"),
    "precision": ("features", "precision"),
    "precision_null_threshold": ("features", "precision_null_threshold"),
    "solver_iterations": ("solver", "iterations"),
    "solver_tol": ("solver", "tol"),
    "grad_iterations": ("solver", "grad_iterations"),
    "solver_knn": ("solver", "knn"),
    "solver_compiled": ("solver", "method"),
    "calibration": ("calibration", "kind"),
    "calibration_components": ("calibration", "components"),
}
"""Flat field -> (part, field)."""
PARTS = ("encoder", "features", "solver", "calibration")
_METHOD = {False: "auto", True: "compile", "cpp": "cpp"}
_MOTION_IGNORED = ("pre_out_tanh", "residual", "center", "attention", "post_layers", "head_out")


def nested(raw: dict[str, Any], source: str) -> dict[str, dict[str, Any]]:
    """``raw`` as ``{part: {field: value}}``: as stored, or converted from the flat layout.

    Raises:
        ValueError: for a key that is neither a part nor a flat field (naming ``source``).
    """
    if set(raw) <= set(PARTS) and all(isinstance(v, dict) for v in raw.values()):
        return {p: dict(raw.get(p, {})) for p in PARTS}
    unknown = set(raw) - set(FLAT)
    if unknown:
        raise ValueError(f"{source} has unknown identifier_config keys {sorted(unknown)}")
    out: dict[str, dict[str, Any]] = {p: {} for p in PARTS}
    for key, value in raw.items():
        part, name = FLAT[key]
        if key == "solver_compiled":
            if not any(value is k or (type(value) is type(k) and value == k) for k in _METHOD):
                raise ValueError(f"{source}: solver_compiled must be False, True or 'cpp', "
                                 f"got {value!r}")  # fmt: skip
            value = _METHOD[value]
        out[part][name] = value
    if out["encoder"].get("kind") == "motion":  # fields the motion encoder never read
        for name in _MOTION_IGNORED:
            out["encoder"].pop(name, None)
        layers = out["encoder"].get("pre_layers")
        if isinstance(layers, list | tuple) and layers:  # only the input size was read
            out["encoder"]["pre_layers"] = (layers[0], *EncoderConfig().pre_layers[1:])
        out["features"].pop("standardize", None)
    return out
