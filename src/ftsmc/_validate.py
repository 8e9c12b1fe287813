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


#: upper limit of gains: beyond it double precision overflows for ordinary states
MAX_GAIN = 1e6
#: upper limit of exponents (|x|^r overflows for |x| ~ 1e30 at r = 10)
MAX_EXPONENT = 10.0


#: lower limit of gains that appear as divisors or under negative powers
MIN_GAIN = 1e-6


def positive(name: str, value: Any, upper: float | None = None, lower: float | None = None) -> float:
    v = real(name, value)
    if lower is not None:
        if not lower <= v <= (upper if upper is not None else math.inf):
            raise ParameterError(name, f"lie in [{lower:g}, {upper:g}]" if upper is not None else f"be >= {lower:g}",
                                 value)
        return v
    if v <= 0.0 or (upper is not None and v > upper):
        raise ParameterError(name, "be > 0" if upper is None else f"lie in (0, {upper:g}]", value)
    return v


def nonnegative(name: str, value: Any, upper: float | None = None) -> float:
    v = real(name, value)
    if v < 0.0 or (upper is not None and v > upper):
        raise ParameterError(name, "be >= 0" if upper is None else f"lie in [0, {upper:g}]", value)
    return v


def exponent_above(name: str, value: Any, lo: float, why: str = "") -> float:
    """An exponent in (lo, MAX_EXPONENT]."""
    v = real(name, value)
    if not lo < v <= MAX_EXPONENT:
        raise ParameterError(name, f"lie in ({lo:g}, {MAX_EXPONENT:g}]", value, why)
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


def vector(name: str, value: Any, n: int | None = None, what: str = "values",
           broadcast: bool = False) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array (of length ``n`` when given; a scalar is
    repeated ``n`` times only with ``broadcast``)."""
    if isinstance(value, (str, bytes, dict)):
        raise ParameterTypeError(name, "an array of real numbers", value)
    try:
        if np.iscomplexobj(value):
            raise TypeError
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ParameterTypeError(name, "an array of real numbers", value) from None
    if arr.ndim == 0 and n is not None and broadcast:
        arr = np.full(n, float(arr))
    if arr.ndim != 1:
        raise ShapeError(name, f"a 1-D array of {n if n is not None else 'some'}", f"shape {arr.shape}",
                         what)
    if n is not None and arr.shape[0] != n:
        raise ShapeError(name, n, arr.shape[0], what)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, "contain only finite numbers", value)
    return arr
