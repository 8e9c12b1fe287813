r"""Performance metrics of a run: IAE, ITAE, settling and reaching times, torque measures."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _validate as _v


def _trapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Trapezoid rule along axis 0 (time-major arrays)."""
    dt = np.diff(t)
    return (0.5 * (y[1:] + y[:-1]) * dt.reshape((-1,) + (1,) * (y.ndim - 1))).sum(axis=0)


def iae(t: np.ndarray, e: np.ndarray) -> np.ndarray:
    r"""Integral of the absolute error per joint, :math:`\int |e|\,dt` [rad·s]."""
    return _trapz(np.abs(e), t)


def itae(t: np.ndarray, e: np.ndarray) -> np.ndarray:
    r"""Integral of time times absolute error per joint, :math:`\int t|e|\,dt` [rad·s²]."""
    return _trapz(t[:, None] * np.abs(e), t)


def settling_time(t: np.ndarray, x: np.ndarray, tol: float) -> np.ndarray:
    """Per column, the first time after which ``|x| <= tol`` holds for every later sample [s].

    ``nan`` where the signal is still outside the band at the last sample.
    """
    tol = _v.positive("tol", tol)
    x = np.asarray(x)
    if x.ndim == 1:
        x = x[:, None]
    outside = ~(np.abs(x) <= tol)  # nan (no such signal, e.g. a Python law's s) is never settled
    n = len(t)
    last = n - 1 - np.argmax(outside[::-1], axis=0)  # the last sample outside the band, per column
    ever = outside.any(axis=0)
    out = np.where(ever, np.nan, t[0])
    inside_at_end = ever & (last < n - 1)
    out[inside_at_end] = np.asarray(t)[last[inside_at_end] + 1]
    return out


@dataclass(frozen=True)
class Metrics:
    """Metrics of one run (per-joint lists; times in [s], torques in [N·m]).

    Attributes:
        iae: ∫|e|dt per joint [rad·s]; itae: ∫t|e|dt per joint [rad·s²];
        settling_time: per joint, |e| ≤ ``error_tol`` from then on [s] (nan: not settled);
        reaching_time: per joint, |s| ≤ ``sliding_tol`` from then on [s];
        peak_torque: max |τ| per joint [N·m]; torque_energy: ∫τ²dt per joint [N²·m²·s].
    """

    iae: list[float]
    itae: list[float]
    settling_time: list[float]
    reaching_time: list[float]
    peak_torque: list[float]
    torque_energy: list[float]
    error_tol: float
    sliding_tol: float

    @property
    def total_settling_time(self) -> float:
        """Latest per-joint settling time (nan if any joint has not settled) [s]."""
        return float(np.max(self.settling_time))

    @property
    def total_reaching_time(self) -> float:
        return float(np.max(self.reaching_time))

    def to_dict(self) -> dict[str, Any]:
        d = {f: (list(v) if isinstance(v, list) else v) for f, v in self.__dict__.items()}
        d["total_settling_time"] = self.total_settling_time
        d["total_reaching_time"] = self.total_reaching_time
        return d


def compute_metrics(t: np.ndarray, e: np.ndarray, s: np.ndarray, tau: np.ndarray,
                    error_tol: float = 1e-2, sliding_tol: float = 1e-2) -> Metrics:
    """All metrics from time-major arrays ``t (N,)``, ``e, s, tau (N, nv)``."""
    return Metrics(
        iae=iae(t, e).tolist(),
        itae=itae(t, e).tolist(),
        settling_time=settling_time(t, e, error_tol).tolist(),
        reaching_time=settling_time(t, s, sliding_tol).tolist(),
        peak_torque=np.max(np.abs(tau), axis=0).tolist(),
        torque_energy=_trapz(tau * tau, t).tolist(),
        error_tol=float(error_tol),
        sliding_tol=float(sliding_tol),
    )


__all__ = ["Metrics", "compute_metrics", "iae", "itae", "settling_time"]
