"""One way to check a value where it enters: a one-line error naming it, its value and what is allowed.

Every public entry point (the ``__post_init__`` of the parameter dataclasses, ``SmoothRamp``,
``CraneModel`` and ``simulate`` arguments, environment arguments, reset options, actions) checks
its values with these helpers, so the rules are the same everywhere:

* booleans are not numbers (``True`` is refused where a number is asked for);
* numpy scalars (``np.int64(5)``, ``np.float32(0.01)``) are numbers and come back as Python floats
  (or ints);
* NaN, inf and integers too large for a float are refused as "not finite";
* a value outside its range is refused, never clamped.

Wrong types raise ``TypeError``, wrong values ``ValueError``; the message is always one line:
``"<name> = <value> <unit> is outside the allowed range [lo, hi] <unit>"`` and the like.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["InputTypeError", "number", "interval", "number_pair", "float_array", "instance", "mapping", "show"]


class InputTypeError(TypeError, ValueError):
    """A value of the wrong type (a TypeError; also a ValueError, as these were before)."""


def show(value: Any, limit: int = 60) -> str:
    """A short one-line repr of ``value`` for an error message."""
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**18:
        return f"{'-' if value < 0 else ''}1e{len(str(abs(value))) - 1} (an integer with {len(str(abs(value)))} digits)"
    text = repr(value).replace("\n", " ")
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _bound(v: float) -> str:
    return f"{v:.6g}" if math.isfinite(v) else ("inf" if v > 0 else "-inf")


def interval(lo: float = -math.inf, hi: float = math.inf, unit: str = "", lo_open: bool = False,
             hi_open: bool = False) -> str:
    """``"[lo, hi] unit"`` with round brackets for open ends (and infinite ones)."""
    unit = "" if unit == "-" else unit
    left = "(" if lo_open or not math.isfinite(lo) else "["
    right = ")" if hi_open or not math.isfinite(hi) else "]"
    return f"{left}{_bound(lo)}, {_bound(hi)}{right}" + (f" {unit}" if unit else "")


def _is_number(value: Any) -> bool:
    return (isinstance(value, (numbers.Real, np.floating, np.integer))
            and not isinstance(value, (bool, np.bool_)))


def number(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf, *, unit: str = "",
           lo_open: bool = False, hi_open: bool = False, integer: bool = False) -> float | int:
    """``value`` as a float (an int with ``integer=True``) after checking it lies in the range.

    Raises InputTypeError (a TypeError and a ValueError) for a non-number (a bool, a string, None, a
    complex, a list) and ValueError for NaN, inf, an overflowing integer, a value outside ``lo .. hi``
    or (``integer``) a fraction.
    """
    allowed = interval(lo, hi, unit, lo_open, hi_open)
    kind = "whole number" if integer else "number"
    if not _is_number(value):
        raise InputTypeError(f"{name} must be a {kind}, got {show(value)} ({type(value).__name__}); "
                        f"allowed: {allowed}")
    try:
        x = float(value)
    except OverflowError:
        raise ValueError(f"{name} = {show(value)} is not finite (too large for a float); allowed: {allowed}") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} = {x} is not finite; allowed: {allowed}")
    below = x <= lo if lo_open else x < lo
    above = x >= hi if hi_open else x > hi
    if below or above:
        u = f" {unit}" if unit not in ("", "-") else ""
        raise ValueError(f"{name} = {x:.10g}{u} is outside the allowed range {allowed}")
    if integer:
        if x != int(x):
            raise ValueError(f"{name} = {x:.10g} must be a whole number; allowed: {allowed}")
        return int(x)
    return x


def number_pair(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf, *, unit: str = "",
                lo_open: bool = False) -> tuple[float, float]:
    """A range ``(a, b)`` with ``lo <= a <= b <= hi`` (``lo < a`` with ``lo_open``), as floats."""
    allowed = interval(lo, hi, unit, lo_open)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__") or len(value) != 2:
        raise InputTypeError(f"{name} must be a range (low, high) of two numbers in {allowed}, got {show(value)}")
    a = number(f"{name}[0]", value[0], lo, hi, unit=unit, lo_open=lo_open)
    b = number(f"{name}[1]", value[1], lo, hi, unit=unit, lo_open=lo_open)
    if a > b:
        raise ValueError(f"{name} = ({a:.10g}, {b:.10g}) must have low <= high; allowed: ranges in {allowed}")
    return (a, b)


def float_array(name: str, value: Any, lo: float = -math.inf, hi: float = math.inf, *, unit: str = "",
                lo_open: bool = False, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """A float64 copy of a number or an array of numbers (no bools, strings or objects), all finite and
    inside the range; ``shape`` (when given) is required exactly."""
    allowed = interval(lo, hi, unit, lo_open)
    if _is_number(value):
        a = np.array(number(name, value, lo, hi, unit=unit, lo_open=lo_open))
    else:
        try:
            raw = np.asarray(value)
        except (ValueError, TypeError):  # ragged nested sequences
            raw = np.asarray(value, dtype=object)
        if raw.dtype.kind not in "iuf":
            raise InputTypeError(f"{name} must be a number or an array of numbers, got {show(value)} "
                            f"(dtype {raw.dtype}); allowed: {allowed}")
        a = raw.astype(np.float64)
    if shape is not None and a.shape != tuple(shape):
        raise ValueError(f"{name} must have shape {tuple(shape)}, got {a.shape}")
    if a.size and not np.isfinite(a).all():
        bad = a[~np.isfinite(a)].flat[0]
        raise ValueError(f"{name} contains a value that is not finite ({bad}); allowed: {allowed}")
    if a.size:
        below = a <= lo if lo_open else a < lo
        bad = below | (a > hi)
        if bad.any():
            v = float(a[bad].flat[0])
            u = f" {unit}" if unit not in ("", "-") else ""
            raise ValueError(f"{name} = {v:.10g}{u} is outside the allowed range {allowed}")
    return a


def instance(name: str, value: Any, cls: type, *, from_dict: bool = True) -> Any:
    """``value`` if it is a ``cls``; a dict of ``cls``'s fields becomes one (``from_dict``); None gives
    the default ``cls()``. Anything else raises TypeError naming the argument."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if from_dict and isinstance(value, Mapping):
        import dataclasses

        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(value) - known)
        if unknown:
            raise ValueError(f"{name}: unknown field(s) {unknown} of {cls.__name__}; "
                             f"allowed: {', '.join(sorted(known))}")
        return cls(**value)
    also = ", a dict of its fields" if from_dict else ""
    raise InputTypeError(f"{name} must be a {cls.__name__}{also} or None, got {show(value)} ({type(value).__name__})")


def mapping(name: str, value: Any) -> dict:
    """A dict copy of a mapping (None gives ``{}``); anything else raises TypeError."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise InputTypeError(f"{name} must be a dict or None, got {show(value)} ({type(value).__name__})")
    return dict(value)
