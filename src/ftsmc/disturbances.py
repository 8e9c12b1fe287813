r"""External joint disturbances ``d(t, q, q̇)`` [N·m] entering ``M q̈ + C q̇ + G = u + d``.

By ``kind`` (in a scenario's ``[disturbance]`` table, a sweep, or :func:`as_disturbance`):
``"none"``; ``"paper"`` (Section 5's pattern, ``scale``); ``"sinusoid"`` (per-joint
``amplitude`` [N·m], ``frequency`` [Hz], ``phase`` [rad], ``offset`` [N·m]); ``"step"``
(``amplitude`` [N·m] from ``t0`` [s], a pulse of ``duration`` [s] if given: an impact);
``"random"`` (band-limited, ``std`` [N·m] up to ``bandwidth`` [Hz], ``seed``); ``"sum"``
(``parts``: a list of these). Every value is one number for all joints or one per joint.
Joint friction is the plant's (:class:`ftsmc.options.RunOptions` ``friction``), not a disturbance.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from . import _validate as _v
from .errors import UnknownNameError


@dataclass(frozen=True)
class NoDisturbance:
    """``d = 0``."""

    kind: str = field(default="none", init=False)
    time_only = True

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.zeros_like(q)

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        return np.zeros((np.size(t), n))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind}


@dataclass(frozen=True)
class PaperDisturbance:
    r"""The paper's disturbance (Section 5), scaled by ``scale``.

    .. math:: d(t) = [5\cos 2t + 2\sin 2\pi t,\; 3\sin 2t + 2\sin \pi t]^T \;[\mathrm{N\,m}]

    On an arm with more than two joints the pattern repeats over the joints.
    """

    scale: float = 1.0
    kind: str = field(default="paper", init=False)
    time_only = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "scale", _v.real("scale", self.scale))

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        d = np.array(
            [
                5.0 * math.cos(2.0 * t) + 2.0 * math.sin(2.0 * math.pi * t),
                3.0 * math.sin(2.0 * t) + 2.0 * math.sin(math.pi * t),
            ]
        )
        n = q.shape[0]
        if n != 2:
            d = np.resize(d, n)
        return self.scale * d

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        """``(len(t), n)``: d at each time (state-independent)."""
        t = np.asarray(t, dtype=float).ravel()
        d = np.empty((t.size, n))  # the pattern over the joints, each column written in place
        np.add(5.0 * np.cos(2.0 * t), 2.0 * np.sin(2.0 * np.pi * t), out=d[:, 0])
        if n > 1:
            np.add(3.0 * np.sin(2.0 * t), 2.0 * np.sin(np.pi * t), out=d[:, 1])
        for j in range(2, n):
            d[:, j] = d[:, j % 2]
        return d if self.scale == 1.0 else self.scale * d  # 1.0 · d is d, to the bit

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "scale": self.scale}


def _per_joint(name: str, v: Any, what: str, *, lo: float | None = None, lo_open: bool = False) -> tuple[float, ...]:
    """A number or a list of numbers (one per joint), finite, checked against ``lo``."""
    arr = np.atleast_1d(np.asarray(_v.vector(name, v, None, what) if np.ndim(v) else [_v.real(name, v)], float))
    if arr.size == 0:
        raise _v.ParameterError(name, f"be a number or a list of {what}", v)
    if lo is not None and (np.any(arr <= lo) if lo_open else np.any(arr < lo)):
        raise _v.ParameterError(
            name,
            f"contain only {what} {'>' if lo_open else '>='} {lo:g}",
            arr.tolist() if arr.size > 1 else float(arr[0]),
        )
    return tuple(float(x) for x in arr)


def _spread(values: tuple[float, ...], n: int, name: str) -> np.ndarray:
    """One value per joint: a single value for every joint, or exactly ``n`` of them."""
    if len(values) == 1:
        return np.full(n, values[0])
    if len(values) != n:
        raise _v.ParameterError(name, f"have 1 value or one per joint ({n})", list(values))
    return np.asarray(values)


class _TimeOnly:
    """A disturbance of time alone: sampled in chunks ahead of the loop (:meth:`sample`), and
    ``d(t, q, q̇)`` the same value at one instant."""

    time_only = True

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.sample(np.array([t]), q.shape[0])[0]  # type: ignore[attr-defined]


@dataclass(frozen=True)
class SinusoidDisturbance(_TimeOnly):
    r"""Per-joint sinusoids :math:`d_i(t) = o_i + A_i \sin(2\pi f_i t + \varphi_i)`.

    Each of ``amplitude`` [N·m], ``frequency`` [Hz] (≥ 0), ``phase`` [rad] and ``offset`` [N·m]
    is one number for every joint or a list with one per joint.
    """

    amplitude: Any = 1.0
    frequency: Any = 1.0
    phase: Any = 0.0
    offset: Any = 0.0
    kind: str = field(default="sinusoid", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _per_joint("amplitude", self.amplitude, "torques [N·m]"))
        object.__setattr__(self, "frequency", _per_joint("frequency", self.frequency, "frequencies [Hz]", lo=0.0))
        object.__setattr__(self, "phase", _per_joint("phase", self.phase, "phases [rad]"))
        object.__setattr__(self, "offset", _per_joint("offset", self.offset, "torques [N·m]"))

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
        a, f, ph, o = (_spread(getattr(self, k), n, k) for k in ("amplitude", "frequency", "phase", "offset"))
        return o + a * np.sin(2.0 * np.pi * f * t + ph)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **{k: list(getattr(self, k)) for k in ("amplitude", "frequency", "phase", "offset")}}


@dataclass(frozen=True)
class StepDisturbance(_TimeOnly):
    r"""A torque ``amplitude`` [N·m] (one number or one per joint) switched on at ``t0`` [s]; with
    ``duration`` [s] > 0 it is a pulse (an impact) that ends at ``t0 + duration``."""

    amplitude: Any = 1.0
    t0: float = 0.0
    duration: float | None = None
    kind: str = field(default="step", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", _per_joint("amplitude", self.amplitude, "torques [N·m]"))
        object.__setattr__(self, "t0", _v.real("t0", self.t0))
        if self.duration is not None:
            object.__setattr__(self, "duration", _v.positive("duration", self.duration))

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
        on = t >= self.t0
        if self.duration is not None:
            on = on & (t < self.t0 + self.duration)
        return on * _spread(self.amplitude, n, "amplitude")

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "amplitude": list(self.amplitude), "t0": self.t0, "duration": self.duration}


@dataclass(frozen=True)
class RandomDisturbance(_TimeOnly):
    r"""Band-limited random torque, seeded: per joint a sum of ``components`` sinusoids with
    frequencies drawn uniformly in (0, ``bandwidth``] [Hz] and random phases, scaled so its
    standard deviation is ``std`` [N·m] (one number or one per joint). A smooth function of time
    (the same at every RK4 stage of a step and on every worker), near Gaussian by the central
    limit theorem; ``seed`` ≥ 0 fixes it."""

    std: Any = 1.0
    bandwidth: float = 5.0
    seed: int = 0
    components: int = 64
    kind: str = field(default="random", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "std", _per_joint("std", self.std, "standard deviations [N·m]", lo=0.0))
        object.__setattr__(self, "bandwidth", _v.positive("bandwidth", self.bandwidth))
        for name, lo in (("seed", 0), ("components", 1)):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, np.integer))
                or v < lo
                or (name == "components" and v > 4096)
            ):
                raise _v.ParameterError(
                    name, f"be an integer >= {lo}" + (" and <= 4096" if name == "components" else ""), v
                )
        object.__setattr__(self, "_tables", {})

    def _table(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tab = self._tables.get(n)  # type: ignore[attr-defined]
        if tab is None:
            rng = np.random.default_rng(self.seed)
            f = rng.uniform(0.0, self.bandwidth, (self.components, n))
            f = np.where(f == 0.0, self.bandwidth, f)
            ph = rng.uniform(0.0, 2.0 * np.pi, (self.components, n))
            amp = _spread(self.std, n, "std") * np.sqrt(2.0 / self.components)
            tab = self._tables[n] = (f, ph, amp)  # type: ignore[attr-defined]
        return tab

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        f, ph, amp = self._table(n)
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((t.size, n))
        for k in range(0, t.size, 512):  # (times, components, joints) a block at a time
            tt = t[k : k + 512, None, None]
            out[k : k + 512] = amp * np.sin(2.0 * np.pi * f * tt + ph).sum(axis=1)
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "std": list(self.std),
            "bandwidth": self.bandwidth,
            "seed": int(self.seed),
            "components": int(self.components),
        }


@dataclass(frozen=True)
class SumDisturbance(_TimeOnly):
    """The sum of several time-only disturbances (``parts``: a list of their tables)."""

    parts: tuple = ()
    kind: str = field(default="sum", init=False)

    def __post_init__(self) -> None:
        if isinstance(self.parts, (str, bytes, dict)) or not isinstance(self.parts, (list, tuple)) or not self.parts:
            raise _v.ParameterError("parts", "be a non-empty list of disturbance tables", self.parts)
        parts = tuple(as_disturbance(p) for p in self.parts)
        for p in parts:
            if not getattr(p, "time_only", False):
                raise _v.ParameterError("parts", "hold only disturbances of time alone (not a Python callable)", p)
        object.__setattr__(self, "parts", parts)

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        return sum(p.sample(t, n) for p in self.parts)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "parts": [p.to_dict() for p in self.parts]}


#: disturbances a table (TOML, a scenario, a sweep) can name by ``kind``
KINDS = {
    "none": NoDisturbance,
    "paper": PaperDisturbance,
    "sinusoid": SinusoidDisturbance,
    "step": StepDisturbance,
    "random": RandomDisturbance,
    "sum": SumDisturbance,
}


class CallableDisturbance:
    """Wraps any ``f(t, q, q̇) -> d`` [N·m] (not serialisable)."""

    kind = "callable"
    time_only = False

    def __init__(self, f: Callable[[float, np.ndarray, np.ndarray], Any]) -> None:
        if not callable(f):
            raise _v.ParameterTypeError("disturbance", "callable as f(t, q, dq)", f)
        self.f = f

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> Any:
        """What ``f`` returns (the simulator checks it: finite, shape (nv,))."""
        return self.f(t, q, v)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "repr": repr(self.f)}


def as_disturbance(d: Any):
    """``None`` → :class:`NoDisturbance`; ``"paper"`` / ``"none"``; a table ``{kind = …, …}`` of
    :data:`KINDS`; a disturbance; or any callable ``f(t, q, q̇)``."""
    if d is None or (isinstance(d, str) and d == "none"):
        return NoDisturbance()
    if isinstance(d, str):
        if d == "paper":
            return PaperDisturbance()
        raise UnknownNameError("disturbance", d, ["none", "paper"])
    if isinstance(d, dict):
        dd = dict(d)
        kind = dd.pop("kind", None)
        if kind not in KINDS:
            raise UnknownNameError("disturbance kind", kind, list(KINDS))
        cls = KINDS[kind]
        names = [f.name for f in dataclasses.fields(cls) if f.init]
        unknown = sorted(set(dd) - set(names))
        if unknown:
            raise _v.ParameterError(
                unknown[0],
                f"be a key of a {kind!r} disturbance (" + (", ".join(names) if names else "none") + ")",
                dd[unknown[0]],
            )
        if kind == "sum":
            dd["parts"] = tuple(dd.get("parts", ()) if isinstance(dd.get("parts"), (list, tuple)) else dd.get("parts"))  # type: ignore[arg-type]
        return cls(**dd)
    if isinstance(
        d,
        (
            NoDisturbance,
            PaperDisturbance,
            SinusoidDisturbance,
            StepDisturbance,
            RandomDisturbance,
            SumDisturbance,
            CallableDisturbance,
        ),
    ):
        return d
    return CallableDisturbance(d)


__all__ = [
    "CallableDisturbance",
    "KINDS",
    "NoDisturbance",
    "PaperDisturbance",
    "RandomDisturbance",
    "SinusoidDisturbance",
    "StepDisturbance",
    "SumDisturbance",
    "as_disturbance",
]
