"""Small validators shared by the parameter objects (internal)."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .errors import ParameterError, ParameterTypeError, ShapeError, UnknownNameError  # noqa: F401


def real(name: str, value: Any) -> float:
    """Return ``value`` as a finite float or raise naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ParameterTypeError(name, "a real number", value)
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(name, "be finite", value)
    return v


def positive(name: str, value: Any) -> float:
    v = real(name, value)
    if v <= 0.0:
        raise ParameterError(name, "be > 0", value)
    return v


def nonnegative(name: str, value: Any) -> float:
    v = real(name, value)
    if v < 0.0:
        raise ParameterError(name, "be >= 0", value)
    return v


def open_interval(name: str, value: Any, lo: float, hi: float, why: str = "") -> float:
    v = real(name, value)
    if not lo < v < hi:
        hi_txt = "inf" if math.isinf(hi) else f"{hi:g}"
        raise ParameterError(name, f"lie in ({lo:g}, {hi_txt})", value, why)
    return v


def greater(name: str, value: Any, lo: float, why: str = "") -> float:
    v = real(name, value)
    if not v > lo:
        raise ParameterError(name, f"be > {lo:g}", value, why)
    return v


def vector(name: str, value: Any, n: int | None = None, what: str = "values") -> np.ndarray:
    """Return ``value`` as a finite 1-D float array (of length ``n`` when given)."""
    if isinstance(value, (str, bytes, dict)) or np.iscomplexobj(value):
        raise ParameterTypeError(name, "an array of real numbers", value)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterTypeError(name, "an array of real numbers", value) from None
    if arr.ndim == 0 and n is not None:
        arr = np.full(n, float(arr))
    if arr.ndim != 1:
        raise ShapeError(name, f"a 1-D array of {n if n is not None else 'some'}", f"shape {arr.shape}",
                         what)
    if n is not None and arr.shape[0] != n:
        raise ShapeError(name, n, arr.shape[0], what)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, "contain only finite numbers", value)
    return arr
