"""The one rule for numbers at every public entry of :mod:`envs` (and the packages above it).

A float takes any real number, Python or numpy (``np.float32(0.04)``, ``1``), and is stored as
a Python ``float``; an int takes any integral number (``np.int64(8)``) and is stored as an
``int``. Bools, complex numbers, strings and arrays are refused, as is a float where an int is
needed (``2.0``).
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

__all__ = ["finite", "integer", "is_integer", "is_real", "normalise_numbers", "real", "require"]


def require(condition: bool, name: str, value: object, requirement: str) -> None:
    """Raise ``ValueError("<name> must be <requirement>, got <value>")`` unless ``condition``."""
    if not condition:
        raise ValueError(f"{name} must be {requirement}, got {value!r}")


def is_real(value: object) -> bool:
    """A real number: Python or numpy, int or float; not a bool, complex, string or array."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def is_integer(value: object) -> bool:
    """An integral number: Python or numpy int; not a bool, float, string or array."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)


def real(name: str, value: object) -> float:
    """``value`` as a Python float; ValueError naming ``name`` unless :func:`is_real`."""
    require(is_real(value), name, value, "a real number (not a bool, complex or string)")
    return float(value)  # type: ignore[arg-type]


def integer(name: str, value: object, low: int | None = None) -> int:
    """``value`` as a Python int (>= ``low``); ValueError naming ``name`` otherwise."""
    ok = is_integer(value) and (low is None or value >= low)  # type: ignore[operator]
    require(ok, name, value, "an int" if low is None else f"an int >= {low}")
    return int(value)  # type: ignore[call-overload]


def finite(value: float) -> bool:
    """A real number (:func:`is_real`) that is finite."""
    return is_real(value) and math.isfinite(value)


def normalise_numbers(cfg: object) -> None:
    """Store every float and int field of ``cfg`` as a Python number, refusing non-numbers."""
    for f in dataclasses.fields(cfg):  # type: ignore[arg-type]
        value = getattr(cfg, f.name)
        if f.type == "float":
            object.__setattr__(cfg, f.name, real(f.name, value))
        elif f.type == "int":
            object.__setattr__(cfg, f.name, integer(f.name, value))
        elif f.type == "tuple[float, float]":
            ok = isinstance(value, tuple | list) and len(value) == 2 and all(map(is_real, value))
            require(ok, f.name, value, "a pair of real numbers")
            object.__setattr__(cfg, f.name, (float(value[0]), float(value[1])))
