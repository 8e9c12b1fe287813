r"""External joint disturbances ``d(t, q, q̇)`` [N·m] entering ``M q̈ + C q̇ + G = u + d``."""

from __future__ import annotations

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
        d = np.array([5.0 * math.cos(2.0 * t) + 2.0 * math.sin(2.0 * math.pi * t),
                      3.0 * math.sin(2.0 * t) + 2.0 * math.sin(math.pi * t)])
        n = q.shape[0]
        if n != 2:
            d = np.resize(d, n)
        return self.scale * d

    def sample(self, t: np.ndarray, n: int) -> np.ndarray:
        """``(len(t), n)``: d at each time (state-independent)."""
        t = np.asarray(t, dtype=float)
        d = np.stack([5.0 * np.cos(2.0 * t) + 2.0 * np.sin(2.0 * np.pi * t),
                      3.0 * np.sin(2.0 * t) + 2.0 * np.sin(np.pi * t)], axis=1)
        if n != 2:
            d = d[:, np.arange(n) % 2]
        return self.scale * d

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "scale": self.scale}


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
    """``None`` → :class:`NoDisturbance`; ``"paper"`` / ``"none"``; a disturbance; or any callable."""
    if d is None or d == "none":
        return NoDisturbance()
    if isinstance(d, str):
        if d == "paper":
            return PaperDisturbance()
        raise UnknownNameError("disturbance", d, ["none", "paper"])
    if isinstance(d, dict):
        dd = dict(d)
        kind = dd.pop("kind", None)
        if kind == "none":
            return NoDisturbance()
        if kind == "paper":
            return PaperDisturbance(**dd)
        raise UnknownNameError("disturbance kind", kind, ["none", "paper"])
    if isinstance(d, (NoDisturbance, PaperDisturbance, CallableDisturbance)):
        return d
    return CallableDisturbance(d)


__all__ = ["CallableDisturbance", "NoDisturbance", "PaperDisturbance", "as_disturbance"]
