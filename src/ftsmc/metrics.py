r"""Performance metrics of a run: IAE, ITAE, settling and reaching times, torque measures, chattering.

**Chattering** is measured on the second half of the analysed window (the *late* part, where a
run that has converged only holds the reference), per joint:

- ``torque_variation``: the total variation of the logged torque per second,
  :math:`\frac{1}{t_1 - t_h}\sum_k |\tau_{k+1} - \tau_k|` [N·m/s];
- ``torque_hf_share``: the share of the torque's power above :data:`CHATTER_CUTOFF_HZ`, from the
  periodogram of the late samples with their least-squares line removed, Hann-windowed (in [0, 1];
  nan where the window is shorter than 10 periods of the cutoff, or the samples too sparse to see
  that frequency: a sample rate ≤ twice the cutoff).

Both read the logged samples: with ``log_every`` > 1 they see less of the torque than was applied
(lower bounds)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _validate as _v

#: the frequency above which torque power counts as chattering [Hz]
CHATTER_CUTOFF_HZ = 50.0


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
        iae: ``∫|e|dt`` per joint [rad·s]; itae: ``∫t|e|dt`` per joint [rad·s²];
        settling_time: per joint, ``|e| ≤ error_tol`` from then on [s] (nan: not settled);
        reaching_time: per joint, ``|s| ≤ sliding_tol`` from then on [s];
        peak_torque: ``max |τ|`` per joint [N·m]; torque_energy: ``∫τ²dt`` per joint [N²·m²·s];
        torque_variation: total variation of τ per second over the second half, per joint [N·m/s];
        torque_hf_share: share of τ's power above :data:`CHATTER_CUTOFF_HZ` over the second half,
            per joint (nan: too few samples).
        velocity_error_rms: with a velocity estimator, the RMS over time of the estimate's error
            ``q̇_est − q̇`` per joint [rad/s] (``velocity_error_late_rms``: over the second half);
            ``None`` for measured q̇.
    """

    iae: list[float]
    itae: list[float]
    settling_time: list[float]
    reaching_time: list[float]
    peak_torque: list[float]
    torque_energy: list[float]
    torque_variation: list[float]
    torque_hf_share: list[float]
    error_tol: float
    sliding_tol: float
    velocity_error_rms: list[float] | None = None
    velocity_error_late_rms: list[float] | None = None

    @property
    def total_settling_time(self) -> float:
        """Latest per-joint settling time (nan if any joint has not settled) [s]."""
        return float(np.max(self.settling_time))

    @property
    def total_reaching_time(self) -> float:
        return float(np.max(self.reaching_time))

    @property
    def worst_torque_variation(self) -> float:
        """The largest per-joint torque variation over the second half [N·m/s]."""
        return float(np.max(self.torque_variation))

    @property
    def worst_torque_hf_share(self) -> float:
        """The largest per-joint share of torque power above the cutoff (nan if not measurable)."""
        v = np.asarray(self.torque_hf_share, dtype=float)
        return float(np.max(v)) if np.isfinite(v).all() else float("nan")

    def to_dict(self) -> dict[str, Any]:
        d = {f: (list(v) if isinstance(v, list) else v) for f, v in self.__dict__.items()}
        d["total_settling_time"] = self.total_settling_time
        d["total_reaching_time"] = self.total_reaching_time
        d["worst_torque_variation"] = self.worst_torque_variation
        d["worst_torque_hf_share"] = self.worst_torque_hf_share
        return d


def _instants(t: Any, least: int = 1) -> np.ndarray:
    """``t`` as increasing, finite sample instants [s] (at least ``least`` of them), or an error naming it."""
    arr = np.asarray(t)
    if arr.ndim != 1 or arr.dtype.kind not in "fiu":
        raise _v.ParameterError("t", "be a 1-D array of sample instants [s]", f"shape {arr.shape}, {arr.dtype}")
    if arr.size < least:
        raise _v.ParameterError("t", f"hold at least {least} sample(s)", f"{arr.size}")
    if not np.all(np.isfinite(arr)) or (arr.size > 1 and not np.all(np.diff(arr) > 0)):
        raise _v.ParameterError("t", "be finite and increasing [s]", f"{arr[:3].tolist()} …")
    return arr


def _samples(name: str, x: Any, n: int) -> np.ndarray:
    """``x`` as a (samples, joints) array of ``n`` samples (one per instant of ``t``)."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 2 or arr.shape[0] != n:
        raise _v.ShapeError(
            name, f"an array of shape ({n}, joints), one row per instant of t", f"shape {arr.shape}", ""
        )
    return arr


def late_start(t: np.ndarray) -> int:
    """The index of the first sample of the second half of ``t`` (the *late* window)."""
    t = _instants(t)
    return int(np.searchsorted(t, t[0] + 0.5 * (t[-1] - t[0]), side="left"))


def chattering(t: np.ndarray, tau: np.ndarray, cutoff: float = CHATTER_CUTOFF_HZ) -> tuple[np.ndarray, np.ndarray]:
    """``(torque_variation, torque_hf_share)`` of runs ``tau (runs, N, nv)`` on ``t (N,)`` over its
    second half, each ``(runs, nv)`` (see the module docstring)."""
    t = _instants(t)
    tau = np.asarray(tau, dtype=float)
    if tau.ndim != 3 or tau.shape[1] != t.size:
        raise _v.ShapeError("tau", f"an array of shape (runs, {t.size}, joints)", f"shape {tau.shape}", "")
    B, N, n = tau.shape
    k0 = late_start(t)
    m = N - k0
    span = float(t[-1] - t[k0]) if N else 0.0
    if m < 2 or not span > 0:
        nan = np.full((B, n), np.nan)
        return nan, nan.copy()
    rate = (m - 1) / span  # samples per second (a uniform grid: fixed steps, logged every k-th)
    tv = np.empty((B, n))
    share = np.full((B, n), np.nan)
    # a spectrum needs samples past the cutoff's Nyquist rate and a window of 10 of its periods
    spectrum = m >= 8 and rate > 2.0 * cutoff and span >= 10.0 / cutoff
    if spectrum:
        window, s_, s_norm, high_bins, n_fft = _spectrum_grid(m, rate, cutoff)
    for b in range(B):  # run by run: each run's figures bitwise what it gets alone
        x = np.ascontiguousarray(tau[b, k0:].T)  # (nv, m): each joint's samples contiguous, reduced fast
        tv[b] = np.abs(np.diff(x, axis=1)).sum(axis=1) / span
        if spectrum:  # the least-squares line through the samples removed (a ramp is not chattering)
            c = x - x.mean(axis=1, keepdims=True)
            c = c - ((c * s_).sum(axis=1) / s_norm)[:, None] * s_
            power = np.abs(np.fft.rfft(c * window, n=n_fft, axis=1)) ** 2
            total = power[:, 1:].sum(axis=1)
            high = power[:, high_bins].sum(axis=1)
            share[b] = np.where(total > 0, np.minimum(high / np.where(total > 0, total, 1.0), 1.0), 0.0)
    return tv, share


@functools.lru_cache(maxsize=16)
def _spectrum_grid(m: int, rate: float, cutoff: float) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, int]:
    """The Hann window of ``m`` samples, the line ``s`` over them (and ``Σ s²``), the bins above
    ``cutoff`` and the FFT length: zero-padded to a length FFTPACK factors well (30,001 late samples:
    12 ms → 0.9 ms; the window tapers the samples to zero at both ends, so the padding only
    interpolates the spectrum). Made once per grid, read-only."""
    from scipy.fft import next_fast_len  # here: scipy.fft is not needed to import ftsmc

    n_fft = next_fast_len(m, real=True)
    window, s_ = np.hanning(m), np.linspace(-1.0, 1.0, m)
    high = np.fft.rfftfreq(n_fft, d=1.0 / rate) > cutoff
    for a in (window, s_, high):
        a.flags.writeable = False
    return window, s_, float((s_ * s_).sum()), high, n_fft


def batch_metrics(
    t: np.ndarray, e: np.ndarray, s: np.ndarray, tau: np.ndarray, error_tol: float = 1e-2, sliding_tol: float = 1e-2
) -> dict[str, np.ndarray]:
    """The metrics of many runs on one time grid at once: ``t (N,)``, ``e, s, tau (runs, N, nv)``
    (each run's samples contiguous) give per-joint arrays ``(runs, nv)`` named as :class:`Metrics`'
    fields. Each run's figures are bitwise those of :func:`compute_metrics` on it alone (which
    calls this with one run; numpy sums each run's samples in the same order either way)."""
    t = np.asarray(t)
    B, N, n = e.shape
    ae = np.abs(e)

    def columns(x):  # (N, runs · nv), for settling_time
        return x.transpose(1, 0, 2).reshape(N, B * n)

    return {
        "iae": _trapz(ae, t, 1),
        "itae": _trapz(t[None, :, None] * ae, t, 1),
        "settling_time": settling_time(t, columns(e), error_tol).reshape(B, n),
        "reaching_time": settling_time(t, columns(s), sliding_tol).reshape(B, n),
        "peak_torque": np.max(np.abs(tau), axis=1),
        "torque_energy": _trapz(tau * tau, t, 1),
        **dict(zip(("torque_variation", "torque_hf_share"), chattering(t, tau))),
    }


def rms(t: np.ndarray, x: np.ndarray) -> np.ndarray:
    r"""Per column, the root mean square over time, :math:`\sqrt{\frac{1}{t_1 - t_0}\int x^2 dt}`
    (the sample RMS for a single sample)."""
    t, x = np.asarray(t), np.asarray(x)
    span = float(t[-1] - t[0]) if len(t) else 0.0
    if len(t) < 2 or not span > 0:
        return np.sqrt(np.mean(x * x, axis=0))
    return np.sqrt(_trapz(x * x, t) / span)


def compute_metrics(
    t: np.ndarray,
    e: np.ndarray,
    s: np.ndarray,
    tau: np.ndarray,
    error_tol: float = 1e-2,
    sliding_tol: float = 1e-2,
    velocity_error: np.ndarray | None = None,
) -> Metrics:
    """All metrics from time-major arrays ``t (N,)``, ``e, s, tau (N, nv)`` (and the velocity
    estimate's error ``q̇_est − q̇ (N, nv)`` of a run that estimated it)."""
    t = _instants(t, 2)
    e, s, tau = (_samples(name, x, t.size) for name, x in (("e", e), ("s", s), ("tau", tau)))
    m = batch_metrics(t, e[None], s[None], tau[None], error_tol, sliding_tol)
    extra: dict[str, Any] = {}
    if velocity_error is not None:
        k0 = late_start(t)
        extra["velocity_error_rms"] = rms(t, velocity_error).tolist()
        extra["velocity_error_late_rms"] = rms(np.asarray(t)[k0:], np.asarray(velocity_error)[k0:]).tolist()
    return Metrics(
        **{k: v[0].tolist() for k, v in m.items()},
        error_tol=float(error_tol),
        sliding_tol=float(sliding_tol),
        **extra,
    )


__all__ = [
    "CHATTER_CUTOFF_HZ",
    "Metrics",
    "batch_metrics",
    "chattering",
    "compute_metrics",
    "iae",
    "itae",
    "late_start",
    "rms",
    "settling_time",
]
