r"""Performance metrics of a run: IAE, ITAE, settling and reaching times, torque measures."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _validate as _v


def _trapz(y: np.ndarray, t: np.ndarray, axis: int = 0) -> np.ndarray:
    """Trapezoid rule along ``axis``, the time axis (0: time-major arrays; 1: a batch ``(runs, N, ·)``)."""
    dt = np.diff(t)
    head = (slice(None),) * axis
    shape = [1] * y.ndim
    shape[axis] = -1
    return (0.5 * (y[head + (slice(1, None),)] + y[head + (slice(None, -1),)]) * dt.reshape(shape)).sum(axis=axis)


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


def batch_metrics(t: np.ndarray, e: np.ndarray, s: np.ndarray, tau: np.ndarray,
                  error_tol: float = 1e-2, sliding_tol: float = 1e-2) -> dict[str, np.ndarray]:
    """The metrics of many runs on one time grid at once: ``t (N,)``, ``e, s, tau (runs, N, nv)``
    (each run's samples contiguous) give per-joint arrays ``(runs, nv)`` named as :class:`Metrics`'
    fields. Each run's figures are bitwise those of :func:`compute_metrics` on it alone (which
    calls this with one run; numpy sums each run's samples in the same order either way)."""
    t = np.asarray(t)
    B, N, n = e.shape
    ae = np.abs(e)
    columns = lambda x: x.transpose(1, 0, 2).reshape(N, B * n)  # (N, runs · nv), for settling_time
    return {
        "iae": _trapz(ae, t, 1),
        "itae": _trapz(t[None, :, None] * ae, t, 1),
        "settling_time": settling_time(t, columns(e), error_tol).reshape(B, n),
        "reaching_time": settling_time(t, columns(s), sliding_tol).reshape(B, n),
        "peak_torque": np.max(np.abs(tau), axis=1),
        "torque_energy": _trapz(tau * tau, t, 1),
    }


def compute_metrics(t: np.ndarray, e: np.ndarray, s: np.ndarray, tau: np.ndarray,
                    error_tol: float = 1e-2, sliding_tol: float = 1e-2) -> Metrics:
    """All metrics from time-major arrays ``t (N,)``, ``e, s, tau (N, nv)``."""
    m = batch_metrics(t, np.asarray(e)[None], np.asarray(s)[None], np.asarray(tau)[None], error_tol, sliding_tol)
    return Metrics(**{k: v[0].tolist() for k, v in m.items()}, error_tol=float(error_tol),
                   sliding_tol=float(sliding_tol))


__all__ = ["Metrics", "batch_metrics", "compute_metrics", "iae", "itae", "settling_time"]
