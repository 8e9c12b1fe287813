"""Small validators shared by the parameter objects (internal)."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .errors import OutputError, ParameterError, ParameterTypeError, ShapeError, UnknownNameError  # noqa: F401


def real(name: str, value: Any) -> float:
    """Return ``value`` as a finite float or raise naming ``name``."""
    kind = type(value)
    if kind is not float and kind is not int and (isinstance(value, bool) or not isinstance(value, numbers.Real)):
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
            raise ParameterError(
                name, f"lie in [{lower:g}, {upper:g}]" if upper is not None else f"be >= {lower:g}", value
            )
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


def vector(name: str, value: Any, n: int | None = None, what: str = "values", broadcast: bool = False) -> np.ndarray:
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
        raise ShapeError(name, f"a 1-D array of {n if n is not None else 'some'}", f"shape {arr.shape}", what)
    if n is not None and arr.shape[0] != n:
        raise ShapeError(name, n, arr.shape[0], what)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, "contain only finite numbers", value)
    return arr


#: default memory budget of one simulation's logs [bytes]; FTSMC_MEMORY_BUDGET overrides it
DEFAULT_MEMORY_BUDGET = 2e9


def _budget(name: str, env: str, unit: str, default: float, budget: float | None) -> float:
    """``budget``, else the environment variable ``env`` (a number of ``unit`` > 0), else ``default``."""
    import os

    if budget is None:
        text = os.environ.get(env)
        if text is None:
            return default
        try:
            budget = float(text)
        except ValueError:
            raise ParameterError(env, f"be a number of {unit} > 0", text) from None
    return positive(name, budget)


def memory_budget(budget: float | None = None) -> float:
    """``budget`` [bytes], else ``$FTSMC_MEMORY_BUDGET``, else 2 GB."""
    return _budget("memory_budget", "FTSMC_MEMORY_BUDGET", "bytes", DEFAULT_MEMORY_BUDGET, budget)


def check_log_size(n_steps: int, log_every: int, runs: int, nv: int, n_states: int, budget: float | None = None) -> int:
    """The number of logged instants, or a :class:`ResourceError` when the logs of ``runs`` runs
    (state, reference, sliding variable and torque at each logged instant, kept twice while the
    results are built) would exceed the memory budget; the message gives the estimate and the remedy."""
    from .errors import ResourceError

    n_log = n_steps // log_every + 1 + (1 if n_steps % log_every else 0)
    per_instant = runs * (2 * nv + n_states + 2 * nv) + 3 * nv + 1
    need = 2.0 * 8.0 * n_log * per_instant
    cap = memory_budget(budget)
    if need > cap:
        k = int(math.ceil(log_every * need / cap))
        raise ResourceError(
            f"this job would keep {need / 1e9:.3g} GB of logs ({n_log:.3g} logged instants x {runs} "
            f"run(s) x {per_instant // max(runs, 1)} values), beyond the memory budget of "
            f"{cap / 1e9:.3g} GB: log every k-th step (log_every >= {k}), shorten T, or raise the "
            "budget (memory_budget=, FTSMC_MEMORY_BUDGET)"
        )
    return n_log


#: default time budget of one simulation [s]; FTSMC_TIME_BUDGET overrides it
DEFAULT_TIME_BUDGET = 24 * 3600.0
#: run-steps below which a job's duration is not estimated (well under a minute on any machine)
ESTIMATE_FROM_STEPS = 5e7


def time_budget(budget: float | None = None) -> float:
    """``budget`` [s], else ``$FTSMC_TIME_BUDGET``, else one day."""
    return _budget("time_budget", "FTSMC_TIME_BUDGET", "seconds", DEFAULT_TIME_BUDGET, budget)


def check_duration(n_steps: int, runs: int, threads: int, step_us: float, budget: float | None = None) -> float:
    """The estimated wall time [s] of ``runs`` runs of ``n_steps`` RK4 steps at ``step_us`` µs a step
    (the machine's measured floor, times the loop's overhead), spread over ``threads``; a
    :class:`ResourceError` when it exceeds the time budget, with the estimate and the remedy."""
    from .errors import ResourceError

    wall = n_steps * runs * step_us * 1e-6 / max(1, min(threads, runs))
    cap = time_budget(budget)
    if wall > cap:

        def human(x: float) -> str:
            if x >= 86400:
                return f"{x / 86400:.3g} day" + ("" if f"{x / 86400:.3g}" == "1" else "s")
            return f"{x / 3600:.3g} h" if x >= 3600 else f"{x:.3g} s"

        raise ResourceError(
            f"this job would take about {human(wall)} here ({n_steps:.3g} RK4 steps x {runs} run(s) at "
            f"~{step_us:.3g} µs a step), beyond the time budget of {human(cap)}: shorten T, raise dt, or "
            "raise the budget (FTSMC_TIME_BUDGET=seconds)"
        )
    return wall


def returned(who: str, what: str, value: Any, n: int, t: float, error: type = OutputError) -> np.ndarray:
    """``value`` returned by a user's callable as a finite float array of shape ``(n,)``, or an
    ``error`` naming ``who`` (e.g. ``controller 'pd'``), ``what`` it returned, the instant and the value."""
    if value is None:
        raise error(
            f"{who} returned None for {what} at t = {t:.6g} s; expected an array of {n} real numbers "
            "(a missing return statement?)"
        )
    kind = getattr(np.asarray(value) if not isinstance(value, np.ndarray) else value, "dtype", None)
    if kind is not None and kind.kind == "c":
        raise error(
            f"{who} returned {what} as complex numbers {np.asarray(value).tolist()} at t = {t:.6g} s; "
            f"expected {n} real numbers"
        )
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        shown = repr(value)
        shown = shown if len(shown) <= 160 else shown[:160] + " …"
        raise error(
            f"{who} returned {what} as {type(value).__name__} {shown} at t = {t:.6g} s; expected an "
            f"array of {n} real numbers (finite floats)"
        ) from None
    if arr.shape != (n,):
        raise error(f"{who} returned {what} as an array of shape {arr.shape} at t = {t:.6g} s; expected shape ({n},)")
    if not np.all(np.isfinite(arr)):
        raise error(f"{who} returned {what} as non-finite values {arr.tolist()} at t = {t:.6g} s")
    return arr
