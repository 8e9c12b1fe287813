"""The closed-form references: analytic ``(qd, q̇d, q̈d)(t)``, the registry of reference kinds
(:data:`KINDS`, which the planned kinds join where they are defined) and :func:`reference_from_dict`."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .. import _validate as _v
from ..errors import ParameterError


@runtime_checkable
class Reference(Protocol):
    """What the simulator needs of a reference."""

    nv: int

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...


#: joint positions and amplitudes beyond this [rad] are rejected (they only overflow)
MAX_ANGLE = 1e6


def _as_tuple(name: str, value: Any, n: int | None = None, limit: float = MAX_ANGLE) -> tuple[float, ...]:
    arr = _v.vector(name, value, n, broadcast=True)
    if arr.size == 0:
        raise ParameterError(name, "hold one value per joint (at least one)", arr.tolist())
    if np.any(np.abs(arr) > limit):
        raise ParameterError(name, f"contain only values with |x| <= {limit:g}", arr.tolist())
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class PaperExponential:
    r"""The paper's reference D(k) for the two-link arm (64)–(65).

    .. math:: q_{1d} = 0.5 e^{-4t} - 1.2 e^{-t} + k,\qquad q_{2d} = e^{-t} - 0.5 e^{-4t} + k

    Args:
        k: offset [rad]; D1..D4 are k = 1.25, 2, 3, 5.
    """

    k: float = 1.25
    kind: str = field(default="paper_exponential", init=False)

    def __post_init__(self) -> None:
        k = _v.real("k", self.k)
        if abs(k) > MAX_ANGLE:
            raise ParameterError("k", f"lie in [-{MAX_ANGLE:g}, {MAX_ANGLE:g}] [rad]", self.k)
        object.__setattr__(self, "k", k)

    @property
    def nv(self) -> int:
        return 2

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, b = math.exp(-4.0 * t), math.exp(-t)
        qd = np.array([0.5 * a - 1.2 * b + self.k, b - 0.5 * a + self.k])
        dqd = np.array([-2.0 * a + 1.2 * b, -b + 2.0 * a])
        ddqd = np.array([8.0 * a - 1.2 * b, b - 8.0 * a])
        return qd, dqd, ddqd

    def sample(self, t: np.ndarray) -> np.ndarray:
        """``(len(t), 3, 2)``: qd, q̇d, q̈d at each time."""
        t = np.asarray(t, dtype=float)
        a, b = np.exp(-4.0 * t), np.exp(-t)
        ha, tb, da, ea = 0.5 * a, 1.2 * b, 2.0 * a, 8.0 * a  # each product once (the same values)
        out = np.empty((t.size, 3, 2))  # the loop's layout, written in place (no transposed copy)
        np.add(ha - tb, self.k, out=out[:, 0, 0])
        np.add(b - ha, self.k, out=out[:, 0, 1])
        np.add(-da, tb, out=out[:, 1, 0])
        np.add(-b, da, out=out[:, 1, 1])
        np.subtract(ea, tb, out=out[:, 2, 0])
        np.subtract(b, ea, out=out[:, 2, 1])
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "k": self.k}


@dataclass(frozen=True)
class Sinusoid:
    r"""Per-joint sinusoid ``qd = offset + amplitude · sin(2π f t + phase)``.

    Args:
        offset: [rad] per joint; amplitude: [rad] per joint; frequency: [Hz] per joint
        (scalars broadcast when ``nv`` is given); phase: [rad] per joint.
    """

    offset: tuple[float, ...]
    amplitude: tuple[float, ...]
    frequency: tuple[float, ...] | float = 0.5
    phase: tuple[float, ...] | float = 0.0
    kind: str = field(default="sinusoid", init=False)

    def __post_init__(self) -> None:
        off = _as_tuple("offset", self.offset)
        n = len(off)
        object.__setattr__(self, "offset", off)
        object.__setattr__(self, "amplitude", _as_tuple("amplitude", self.amplitude, n, 1e3))
        freq = _as_tuple("frequency", self.frequency, n, 1e3)
        if any(f < 0 for f in freq):
            raise ParameterError("frequency", "contain only values in [0, 1000] [Hz]", list(freq))
        object.__setattr__(self, "frequency", freq)
        object.__setattr__(self, "phase", _as_tuple("phase", self.phase, n))

    @property
    def nv(self) -> int:
        return len(self.offset)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 2.0 * np.pi * np.asarray(self.frequency)
        arg = w * t + np.asarray(self.phase)
        amp = np.asarray(self.amplitude)
        s, c = np.sin(arg), np.cos(arg)
        return np.asarray(self.offset) + amp * s, amp * w * c, -amp * w * w * s

    def sample(self, t: np.ndarray) -> np.ndarray:
        # joint by joint on contiguous vectors, written into the (samples, 3, nv) layout the loop reads:
        # the values of the broadcast form to the bit (each element the same operations), 3x faster
        t = np.asarray(t, dtype=float).ravel()
        w = 2.0 * np.pi * np.asarray(self.frequency)
        phase, amp, off = np.asarray(self.phase), np.asarray(self.amplitude), np.asarray(self.offset)
        out = np.empty((t.size, 3, w.size))
        for j in range(w.size):
            arg = w[j] * t + phase[j]
            s = np.sin(arg)
            np.add(off[j], amp[j] * s, out=out[:, 0, j])
            np.multiply(amp[j] * w[j], np.cos(arg), out=out[:, 1, j])
            np.multiply(-amp[j] * w[j] * w[j], s, out=out[:, 2, j])
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **{k: list(v) for k, v in asdict(self).items() if k != "kind"}}


@dataclass(frozen=True)
class Quintic:
    r"""Smooth point-to-point motion from ``start`` to ``goal`` over ``[t0, t0 + duration]``.

    .. math:: q_d = q_s + (q_g - q_s)(10\tau^3 - 15\tau^4 + 6\tau^5),\quad \tau = (t - t_0)/T

    Zero velocity and acceleration at both ends; constant outside the interval.

    Args:
        start, goal: joint positions [rad]; duration: T [s] > 0; t0: start time [s].
    """

    start: tuple[float, ...]
    goal: tuple[float, ...]
    duration: float = 2.0
    t0: float = 0.0
    kind: str = field(default="quintic", init=False)

    def __post_init__(self) -> None:
        st = _as_tuple("start", self.start)
        object.__setattr__(self, "start", st)
        object.__setattr__(self, "goal", _as_tuple("goal", self.goal, len(st)))
        object.__setattr__(self, "duration", _v.positive("duration", self.duration, 1e6, 1e-3))
        object.__setattr__(self, "t0", _v.real("t0", self.t0))

    @property
    def nv(self) -> int:
        return len(self.start)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self.duration
        tau = min(max((t - self.t0) / T, 0.0), 1.0)
        p = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        dp = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        ddp = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        a, b = np.asarray(self.start), np.asarray(self.goal)
        d = b - a
        return a + d * p, d * dp, d * ddp

    def sample(self, t: np.ndarray) -> np.ndarray:
        T = self.duration
        tau = np.clip((np.asarray(t, dtype=float).ravel() - self.t0) / T, 0.0, 1.0)
        p = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        dp = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        ddp = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        a, b = np.asarray(self.start), np.asarray(self.goal)
        d = b - a
        out = np.empty((tau.size, 3, d.size))  # the loop's layout, joint by joint (the same values)
        for j in range(d.size):
            np.add(a[j], d[j] * p, out=out[:, 0, j])
            np.multiply(d[j], dp, out=out[:, 1, j])
            np.multiply(d[j], ddp, out=out[:, 2, j])
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "start": list(self.start),
            "goal": list(self.goal),
            "duration": self.duration,
            "t0": self.t0,
        }


@dataclass(frozen=True)
class Constant:
    """A set point held forever."""

    value: tuple[float, ...]
    kind: str = field(default="constant", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _as_tuple("value", self.value))

    @property
    def nv(self) -> int:
        return len(self.value)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.zeros(self.nv)
        return np.asarray(self.value), z, z.copy()

    def sample(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros((np.size(t), 3, self.nv))
        out[:, 0, :] = np.asarray(self.value)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "value": list(self.value)}


@dataclass(frozen=True)
class Fourier:
    r"""A finite Fourier series per joint (Swevers et al., "Optimal robot excitation and identification",
    IEEE Trans. Robotics and Automation 13(5), 1997), the excitation ``ftsmc excite`` designs:

    .. math:: q_{d,j}(t) = o_j + \sum_{l=1}^{L} \frac{a_{jl}}{ω_f l}\sin(ω_f l t)
              - \frac{b_{jl}}{ω_f l}\cos(ω_f l t),\qquad ω_f = 2π f_b

    periodic with period ``1 / f_b``; with ``Σ_l a_jl = 0`` and ``Σ_l l b_jl = 0`` (as ``ftsmc excite``
    writes it) it starts and ends each period at rest with zero acceleration.

    Args:
        base_frequency: ``f_b`` [Hz] in (0, 1000].
        offset: ``o_j`` [rad] per joint.
        a, b: the coefficients [rad/s], one row of ``L`` harmonics per joint.
    """

    base_frequency: float
    offset: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[tuple[float, ...], ...]
    kind: str = field(default="fourier", init=False)

    def __post_init__(self) -> None:
        f = _v.positive("base_frequency", self.base_frequency, upper=1e3)
        off = _as_tuple("offset", self.offset)
        object.__setattr__(self, "base_frequency", f)
        object.__setattr__(self, "offset", off)
        for key in ("a", "b"):
            raw = getattr(self, key)
            try:
                arr = np.array(raw, dtype=float)
            except (TypeError, ValueError):
                raise ParameterError(
                    key, f"be {len(off)} rows (one per joint) of harmonics' coefficients", raw
                ) from None
            if arr.ndim != 2 or arr.shape[0] != len(off) or arr.shape[1] < 1:
                raise ParameterError(key, f"be {len(off)} rows (one per joint) of at least one coefficient", raw)
            if not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > MAX_ANGLE):
                raise ParameterError(key, f"hold finite coefficients with |x| <= {MAX_ANGLE:g} [rad/s]", raw)
            object.__setattr__(self, key, tuple(tuple(float(x) for x in row) for row in arr))
        if len(self.a[0]) != len(self.b[0]):
            raise ParameterError("b", f"have as many harmonics as a ({len(self.a[0])})", [len(r) for r in self.b])

    @property
    def nv(self) -> int:
        return len(self.offset)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = self.sample(np.array([float(t)]))[0]
        return out[0], out[1], out[2]

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).ravel()
        w = 2.0 * np.pi * self.base_frequency
        a, b = np.asarray(self.a), np.asarray(self.b)
        L = a.shape[1]
        wl = w * np.arange(1, L + 1)  # (L,)
        s, c = np.sin(np.outer(t, wl)), np.cos(np.outer(t, wl))  # (N, L)
        out = np.empty((t.size, 3, self.nv))
        out[:, 0, :] = np.asarray(self.offset) + s @ (a / wl).T - c @ (b / wl).T
        out[:, 1, :] = c @ a.T + s @ b.T
        out[:, 2, :] = -s @ (a * wl).T + c @ (b * wl).T
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "base_frequency": self.base_frequency,
            "offset": list(self.offset),
            "a": [list(r) for r in self.a],
            "b": [list(r) for r in self.b],
        }


KINDS = {
    "fourier": Fourier,
    "paper_exponential": PaperExponential,
    "sinusoid": Sinusoid,
    "quintic": Quintic,
    "constant": Constant,
}


def sample_reference(reference: Any, t: np.ndarray, nv: int) -> np.ndarray:
    """``(len(t), 3, nv)`` samples of any reference (vectorised when it has ``sample``).

    Raises:
        OutputError: the reference returned something other than ``(qd, q̇d, q̈d)``, three finite
            arrays of ``nv`` values, naming the reference, the instant and what it returned.
    """
    from .. import _validate as _v
    from ..errors import OutputError

    name = getattr(reference, "kind", None) or getattr(reference, "__qualname__", type(reference).__name__)
    who = f"reference {name!r}"
    sample = getattr(reference, "sample", None)
    if callable(sample):
        out = np.ascontiguousarray(sample(t), dtype=float)
        if not (math.isfinite(out.sum()) or np.all(np.isfinite(out))):  # a finite sum: every value finite
            i = int(np.flatnonzero(~np.all(np.isfinite(out.reshape(len(t), -1)), axis=1))[0])
            raise OutputError(f"{who} returned non-finite values {out[i].tolist()} at t = {t[i]:.6g} s")
        return out
    out = np.empty((len(t), 3, nv))
    for i, ti in enumerate(t):
        val = reference(float(ti))
        if not isinstance(val, (tuple, list)) or len(val) != 3:
            raise OutputError(
                f"{who} returned {type(val).__name__} {val!r} at t = {ti:.6g} s; expected (qd, dqd, ddqd), three arrays"
            )
        for k, name in enumerate(("qd", "dqd", "ddqd")):
            out[i, k] = _v.returned(who, name, val[k], nv, float(ti))
    return out


def reference_from_dict(d: dict[str, Any]):
    """Rebuild a reference from :meth:`to_dict` output."""
    from ..errors import UnknownNameError

    d = dict(d)
    kind = d.pop("kind", None)
    if kind not in KINDS:
        raise UnknownNameError("reference kind", kind, sorted(KINDS))
    return KINDS[kind](**d)


__all__ = [
    "KINDS",
    "Constant",
    "Fourier",
    "PaperExponential",
    "Quintic",
    "Reference",
    "Sinusoid",
    "reference_from_dict",
    "sample_reference",
]
