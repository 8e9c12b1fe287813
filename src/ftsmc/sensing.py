r"""What a real arm measures and what its motors deliver: the ``sensing`` and ``actuator`` run options.

**Sensing** (``RunOptions.sensing``, a Scenario's ``[sensing]`` table). The law reads the state
through the arm's sensors, sampled at the control rate (``control_period``, or every RK4 step
without one):

- ``encoder_counts``: the joint encoders' counts per revolution: each angle the law reads is
  rounded to the nearest multiple of ``2π / encoder_counts`` rad (after any noise).
- ``velocity``: where the law's q̇ comes from: ``"measured"`` (default: the state's own q̇, plus
  any noise), or an estimate made from the measured angles alone by one of :data:`ESTIMATORS`,
  each with its parameters beside it (see :class:`Estimator`):

  ``"difference"``: the backward difference ``(q_k − q_{k−1})/h`` through a first-order low-pass
  ``1/(T s + 1)``, ``T = 1/(2π cutoff)``, discretised by backward Euler:
  ``v_k = v_{k−1} + α ((q_k − q_{k−1})/h − v_{k−1})``, ``α = h/(h + T)``, that is
  ``V(z)/Q(z) = (α/h)(1 − z⁻¹)/(1 − (1 − α) z⁻¹)``.

  ``"levant"``: Levant's robust exact differentiator (A. Levant, "Robust exact differentiation via
  sliding mode technique", Automatica 34(3), 1998; gains of "Higher-order sliding modes,
  differentiation and output-feedback control", Int. J. Control 76(9–10), 2003) for angles whose
  second derivative is bounded by ``lipschitz`` = L [rad/s²]:
  ``ż0 = z1 − λ1 √L |e|^½ sign e``, ``ż1 = −λ0 L sign e``, ``e = z0 − q``; exact after a finite time
  that grows with the initial error.

  ``"fixed_time"``: the uniform robust exact differentiator of E. Cruz-Zavala, J. A. Moreno and
  L. M. Fridman ("Uniform robust exact differentiator", IEEE Trans. Automatic Control 56(11), 2011):
  ``ż0 = z1 − k1 φ1(e)``, ``ż1 = −k2 φ2(e)`` with ``φ1 = |e|^½ sign e + β |e|^{3/2} sign e`` and
  ``φ2 = φ1' φ1 = ½ sign e + 2β e + (3/2) β² |e|² sign e``; its convergence time is bounded
  uniformly in the initial error (fixed time). Here ``k1 = λ1 √L`` and ``k2 = 2 λ0 L``: at
  ``β = 0`` it is Levant's differentiator with the same gains; the conditions the paper states on
  ``(k1, k2, β)`` are not checked.

  The differentiators run in discrete time at the sample period ``h`` (explicit Euler, one update
  per sample, as they are implemented on a controller); each starts at the first measured angle and
  zero velocity, and the law reads the updated ``z1`` (the filtered difference's ``v_k``). The
  logged state stays the true one; the estimate is logged beside it (``Result.dq_est``).

**Actuators** (``RunOptions.actuator``, a Scenario's ``[actuator]`` table), in the plant and unknown
to the law: the commanded torque (after ``torque_limit``) goes through a slew-rate limiter
(``slew_rate`` [N·m/s]: per RK4 step ``u_k = u_{k−1} + clip(τ_k − u_{k−1}, ±slew_rate·dt)``) and a
first-order lag (``bandwidth`` [Hz]: ``τ̇_m = 2π·bandwidth·(u − τ_m)``, solved exactly over each step,
its value at the RK4 stages); the motor starts at the law's first command. The logged torque is
the motor's. Either option makes the law run at the control rate (zero-order hold over every RK4
step without a ``control_period``), as a digital controller does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _validate as _v
from .errors import ParameterError

#: the most counts per revolution an encoder may have (2^40: 5.7e-12 rad per count)
MAX_ENCODER_COUNTS = 2**40


@dataclass(frozen=True)
class EstimatorParam:
    """One parameter of a velocity estimator: its default (``None``: it must be given), its open
    lower and closed upper bound, unit and meaning."""

    name: str
    default: float | None
    lo: float
    hi: float
    unit: str
    doc: str


@dataclass(frozen=True)
class Estimator:
    """A velocity estimator the loop runs: its code in the compiled loop, its parameters and where
    it comes from."""

    name: str
    code: int
    params: tuple[EstimatorParam, ...]
    source: str

    def defaults(self) -> dict[str, float | None]:
        return {p.name: p.default for p in self.params}


_L = EstimatorParam("lipschitz", None, 0.0, 1e9, "rad/s²", "a bound L on |q̈| of every joint")
_LAMBDA1 = EstimatorParam("lambda1", 1.5, 0.0, 100.0, "", "λ1, the gain of |e|^½ (Levant 2003: 1.5)")
_LAMBDA0 = EstimatorParam("lambda0", 1.1, 0.0, 100.0, "", "λ0, the gain of sign e (Levant 2003: 1.1)")

#: the velocity estimators by name (``sensing.velocity``); "measured" is the state's own q̇
ESTIMATORS: dict[str, Estimator] = {
    e.name: e
    for e in (
        Estimator(
            "difference",
            1,
            (EstimatorParam("cutoff", 50.0, 0.0, 1e6, "Hz", "the low-pass filter's cutoff frequency"),),
            "backward difference through a first-order low-pass (backward Euler)",
        ),
        Estimator("levant", 2, (_L, _LAMBDA1, _LAMBDA0), "Levant, Automatica 34(3), 1998; Int. J. Control 76, 2003"),
        Estimator(
            "fixed_time",
            3,
            (
                _L,
                _LAMBDA1,
                _LAMBDA0,
                EstimatorParam("beta", 1.0, 0.0, 1e6, "1/rad", "β, the weight of the high-degree terms"),
            ),
            "Cruz-Zavala, Moreno and Fridman, IEEE TAC 56(11), 2011 (uniform robust exact differentiator)",
        ),
    )
}
VELOCITY_SOURCES = ("measured", *ESTIMATORS)


def _count(name: str, c: Any) -> int:
    if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or not 4 <= c <= MAX_ENCODER_COUNTS:
        raise ParameterError(name, "be an integer in [4, 2^40] [counts per revolution]", c)
    return int(c)


def sensing_table(s: Any) -> dict[str, Any]:
    """``RunOptions.sensing`` checked: ``encoder_counts``, ``velocity`` and the estimator's parameters
    (its defaults filled in), each named ``sensing.NAME`` in an error."""
    if not isinstance(s, dict):
        raise ParameterError("sensing", "be a table (keys: encoder_counts, velocity and its estimator's parameters)", s)
    velocity = s.get("velocity", "measured")
    if not isinstance(velocity, str) or velocity not in VELOCITY_SOURCES:
        raise ParameterError("sensing.velocity", f"be one of {', '.join(map(repr, VELOCITY_SOURCES))}", velocity)
    est = ESTIMATORS.get(velocity)
    own = [p.name for p in est.params] if est else []
    allowed = ["encoder_counts", "velocity", *own]
    for key in s:
        if key not in allowed:
            others = sorted({p.name for e in ESTIMATORS.values() for p in e.params})
            why = (
                f"with velocity = {velocity!r} (its parameters: {', '.join(own) or 'none'})"
                if key in others
                else f"(keys: encoder_counts, velocity; the estimators' parameters: {', '.join(others)})"
            )
            raise ParameterError(f"sensing.{key}", f"not be given {why}", s[key])
    out: dict[str, Any] = {}
    if "encoder_counts" in s:
        out["encoder_counts"] = _count("sensing.encoder_counts", s["encoder_counts"])
    if est is None:
        if "velocity" in s:
            out["velocity"] = "measured"
        return out
    out["velocity"] = velocity
    for p in est.params:
        if p.name not in s:
            if p.default is None:
                raise ParameterError(
                    f"sensing.{p.name}", f"be given with velocity = {velocity!r} ({p.doc} [{p.unit}])", None
                )
            out[p.name] = p.default
            continue
        v = _v.real(f"sensing.{p.name}", s[p.name])
        if not p.lo < v <= p.hi:
            unit = f" [{p.unit}]" if p.unit else ""
            raise ParameterError(f"sensing.{p.name}", f"lie in ({p.lo:g}, {p.hi:g}]{unit}", s[p.name])
        out[p.name] = v
    return out


def estimator_vector(sensing: dict[str, Any] | None, h: float) -> tuple[int, list[float]]:
    """The loop's ``(code, parameters)`` of the estimator ``sensing`` names, at sample period ``h``
    [s]: ``[α, 1/h]`` for the filtered difference, ``[h, k1, k2, β]`` for the differentiators
    (``k1 = λ1 √L``, ``k2 = 2 λ0 L``; Levant's with ``β = 0``); ``(0, [])`` for measured q̇."""
    s = sensing or {}
    est = ESTIMATORS.get(s.get("velocity", "measured"))
    if est is None:
        return 0, []
    if est.name == "difference":
        T = 1.0 / (2.0 * math.pi * s["cutoff"])
        return est.code, [h / (h + T), 1.0 / h]
    L = s["lipschitz"]
    k1, k2 = s["lambda1"] * math.sqrt(L), 2.0 * s["lambda0"] * L
    return est.code, [h, k1, k2, s.get("beta", 0.0)]


def check_sample_rate(sensing: dict[str, Any] | None, h: float) -> None:
    """The filtered difference's cutoff below the Nyquist frequency ``1/(2h)`` of the sample period ``h``."""
    s = sensing or {}
    if s.get("velocity") == "difference" and not s["cutoff"] < 0.5 / h:
        raise ParameterError(
            "sensing.cutoff",
            f"be below the Nyquist frequency 1/(2h) = {0.5 / h:g} Hz of the sample period h = {h:g} s [Hz]",
            s["cutoff"],
        )


def _per_joint(name: str, value: Any, hi: float, unit: str) -> list[float]:
    arr = np.atleast_1d(_v.vector(name, value, None, f"values [{unit}]") if np.ndim(value) else [_v.real(name, value)])
    if arr.size == 0 or not np.all((arr > 0) & (arr <= hi)):
        raise ParameterError(
            name, f"contain only values in (0, {hi:g}] [{unit}]", arr.tolist() if arr.size != 1 else float(arr[0])
        )
    return [float(x) for x in arr]


def actuator_table(a: Any) -> dict[str, Any]:
    """``RunOptions.actuator`` checked: ``bandwidth`` [Hz] and ``slew_rate`` [N·m/s], each one value
    or one per joint."""
    if not isinstance(a, dict):
        raise ParameterError("actuator", "be a table of bandwidth [Hz], slew_rate [N·m/s]", a)
    unknown = sorted(set(a) - {"bandwidth", "slew_rate"})
    if unknown:
        raise ParameterError(f"actuator.{unknown[0]}", "not be given (keys: bandwidth, slew_rate)", a[unknown[0]])
    out: dict[str, Any] = {}
    if "bandwidth" in a:
        out["bandwidth"] = _per_joint("actuator.bandwidth", a["bandwidth"], 1e6, "Hz")
    if "slew_rate" in a:
        out["slew_rate"] = _per_joint("actuator.slew_rate", a["slew_rate"], 1e12, "N·m/s")
    return out


def actuator_vectors(
    actuator: dict[str, Any] | None, nv: int, dt: float
) -> tuple[list[float], list[float], list[float]]:
    """The loop's per-joint ``(slew_step, lag_half, lag_full)`` of an ``nv``-joint plant at step ``dt``:
    ``slew_rate·dt``, ``exp(−2π·bandwidth·dt/2)``, ``exp(−2π·bandwidth·dt)`` (empty where not given)."""
    a = actuator or {}

    def joints(key: str) -> list[float]:
        v = a.get(key)
        if v is None:
            return []
        if len(v) not in (1, nv):
            raise ParameterError(f"actuator.{key}", f"have 1 value or one per joint ({nv})", v)
        return list(v) * nv if len(v) == 1 else list(v)

    slew = [x * dt for x in joints("slew_rate")]
    bw = joints("bandwidth")
    return slew, [math.exp(-math.pi * f * dt) for f in bw], [math.exp(-2.0 * math.pi * f * dt) for f in bw]


__all__ = [
    "ESTIMATORS",
    "MAX_ENCODER_COUNTS",
    "VELOCITY_SOURCES",
    "Estimator",
    "EstimatorParam",
    "actuator_table",
    "actuator_vectors",
    "check_sample_rate",
    "estimator_vector",
    "sensing_table",
]
