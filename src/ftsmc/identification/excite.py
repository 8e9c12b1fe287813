r"""An excitation for identification: a finite Fourier series per joint (:class:`ftsmc.references.Fourier`,
Swevers et al. 1997) whose coefficients are optimised so that the joint-level regressor
``[q̈_j, q̇_j, sign q̇_j]`` of every joint is well conditioned, within the arm's limits.

The series starts and ends each period at rest with zero acceleration (``Σ_l a_jl = 0``,
``Σ_l l b_jl = 0``) about the arm's home pose (:meth:`ftsmc.Robot.home`). The objective, over one period
sampled at :data:`SAMPLES` instants: the sum over joints of ``log cond`` of the regressor (columns scaled to unit
RMS), less ``0.5 log`` of each joint's RMS speed (a motion that uses the speeds allowed excites damping
and friction best), plus a penalty on every excursion beyond the limits: positions within ``margin`` of
the URDF's range, speeds within ``speed_fraction`` of its velocity limits, and the torque the arm's own
description needs (RNEA with its rotor inertia, damping and friction) within ``effort_fraction`` of its
effort limits. L-BFGS-B from ``starts`` random starts (seeded), each result scaled down to the largest multiple within
every limit (the motion scales with its coefficients); the best is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .. import _validate as _v
from ..errors import FtsmcError
from ..references import Fourier
from ..robots import Robot

#: the instants of one period the design is evaluated at
SAMPLES = 100
#: ... and the instants of one period its limits are checked at last
FINE = 2000


@dataclass
class Excitation:
    """A designed excitation: the reference, the limits it was held to and how it uses them.

    Attributes:
        reference: the :class:`~ftsmc.references.Fourier` series.
        T: the horizon it is meant for [s]; q0: its start (the arm at rest there) [rad].
        condition: per joint, the condition number of ``[q̈_j, q̇_j, sign q̇_j]`` over one period.
        usage: per joint, the largest fraction of its position range, velocity and effort limit it uses.
    """

    reference: Fourier
    T: float
    q0: np.ndarray
    condition: np.ndarray
    usage: dict[str, np.ndarray]

    def samples(self, rate: float) -> np.ndarray:
        """``(t, q, q̇, q̈)`` at ``rate`` [Hz] over ``[0, T]``: one row per instant, ``1 + 3 n`` columns."""
        t = np.arange(0.0, self.T + 0.5 / rate, 1.0 / rate)
        t = t[t <= self.T + 1e-12]
        s = self.reference.sample(t)
        return np.column_stack([t, s[:, 0], s[:, 1], s[:, 2]])


def _limits(
    robot: Robot, speed_fraction: float, margin: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    lim = robot.limits()
    home = robot.home()
    lo = np.array([-math.inf if x is None else x + margin for x in lim["lower"]])
    hi = np.array([math.inf if x is None else x - margin for x in lim["upper"]])
    lo, hi = np.minimum(lo, home - 0.05), np.maximum(hi, home + 0.05)
    vmax = np.array([2.0 if x is None else speed_fraction * x for x in lim["velocity"]])
    effort = np.array([math.inf if x is None else x for x in lim["effort"]])
    return lo, hi, vmax, effort


def excite(
    robot: Robot,
    T: float = 30.0,
    *,
    base_frequency: float = 0.1,
    harmonics: int = 5,
    speed_fraction: float = 0.8,
    effort_fraction: float = 0.8,
    margin: float = 0.1,
    starts: int = 2,
    seed: int = 0,
) -> Excitation:
    """Design an excitation for ``robot`` (the method of this module's docstring).

    Args:
        robot: the arm (its limits and description).
        T: the log's length [s] > 0 (a whole number of periods is best).
        base_frequency: the series' base frequency [Hz] in (0, 10]; its period ``1/base_frequency``.
        harmonics: harmonics per joint, 2 … 20.
        speed_fraction: of the velocity limits, in (0, 1]; effort_fraction: of the effort limits, in (0, 1].
        margin: distance kept from the position limits [rad] ≥ 0.
        starts: random starts of the optimiser, 1 … 64; seed: their seed.
    """
    from scipy.optimize import minimize

    T = _v.positive("T", T, upper=1e5)
    f0 = _v.positive("base_frequency", base_frequency, upper=10.0)
    L = int(_v.real("harmonics", harmonics))
    if not 2 <= L <= 20 or L != harmonics:
        raise FtsmcError(f"harmonics must be an integer in [2, 20]; got {harmonics!r}")
    sf = _v.open_interval("speed_fraction", speed_fraction, 0.0, 1.0 + 1e-12)
    ef = _v.open_interval("effort_fraction", effort_fraction, 0.0, 1.0 + 1e-12)
    margin = _v.nonnegative("margin", margin, upper=1.0)
    starts = int(starts)
    n = robot.nv
    lo, hi, vmax, effort = _limits(robot, sf, margin)
    home = robot.home()
    t = np.linspace(0.0, 1.0 / f0, SAMPLES, endpoint=False)
    w = 2 * math.pi * f0
    wl = w * np.arange(1, L + 1)
    S, C = np.sin(np.outer(t, wl)), np.cos(np.outer(t, wl))
    model, data = robot.model, robot.model.createData()
    damping, friction = robot.damping, robot.coulomb_friction
    simple = model.nq == model.nv

    def coeffs(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = np.zeros((n, L))
        b = np.zeros((n, L))
        a[:, :-1] = x[: n * (L - 1)].reshape(n, L - 1)
        b[:, :-1] = x[n * (L - 1) :].reshape(n, L - 1)
        a[:, -1] = -a[:, :-1].sum(axis=1)
        b[:, -1] = -(b[:, :-1] * np.arange(1, L)).sum(axis=1) / L
        return a, b

    def motion(x: np.ndarray, S=S, C=C) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, b = coeffs(x)
        q = S @ (a / wl).T - C @ (b / wl).T
        q = q - q[0] + home
        v = C @ a.T + S @ b.T
        acc = -S @ (a * wl).T + C @ (b * wl).T
        return q, v, acc

    def torques(q: np.ndarray, v: np.ndarray, acc: np.ndarray) -> np.ndarray:
        out = np.empty_like(q)
        for k in range(q.shape[0]):
            cfg = q[k] if simple else robot.configuration(q[k])
            out[k] = pin.rnea(model, data, cfg, v[k], acc[k])
        return out + damping * v + friction * np.sign(v)

    def breaches(q, v, tau) -> np.ndarray:
        pos = np.maximum(q - hi, 0) + np.maximum(lo - q, 0)
        vel = np.maximum(np.abs(v) - vmax, 0) / vmax
        eff = np.where(
            np.isfinite(effort), np.maximum(np.abs(tau) - ef * effort, 0) / np.where(np.isfinite(effort), effort, 1), 0
        )
        return np.stack([pos.max(0), vel.max(0), eff.max(0)])

    def objective(x: np.ndarray) -> float:
        q, v, acc = motion(x)
        tau = torques(q, v, acc)
        total = 0.0
        for j in range(n):
            X = np.column_stack([acc[:, j], v[:, j], np.tanh(v[:, j] / 0.02)])
            rms = np.sqrt(np.mean(X**2, axis=0)) + 1e-12
            total += math.log(np.linalg.cond(X / rms)) - 0.5 * math.log(rms[1])
        return total + 1e3 * float(np.sum(breaches(q, v, tau) ** 2))

    rng = np.random.default_rng(seed)
    best, best_val = None, math.inf
    for _ in range(max(1, min(starts, 64))):
        scale = 0.3 * vmax.repeat(L - 1)
        x0 = np.concatenate([rng.uniform(-1, 1, n * (L - 1)) * scale, rng.uniform(-1, 1, n * (L - 1)) * scale])
        res = minimize(objective, x0, method="L-BFGS-B", options={"maxiter": 40})
        # the motion scales with its coefficients: the largest scale within every limit (bisection)
        lo_s, hi_s = 0.0, 1.0
        for _ in range(30):
            mid = hi_s if lo_s == 0.0 and _ == 0 else 0.5 * (lo_s + hi_s)
            q, v, acc = motion(mid * res.x)
            if float(np.max(breaches(q, v, torques(q, v, acc)))) <= 1e-12:
                lo_s = mid
                if mid == 1.0:
                    break
            else:
                hi_s = mid
        if lo_s > 0.0:
            x = lo_s * res.x
            val = objective(x)
            if val < best_val:
                best, best_val = x, val
    if best is None:
        raise FtsmcError(
            f"no excitation of {robot.name} within its limits was found from {starts} starts (speed_fraction "
            f"{sf:g}, effort_fraction {ef:g}, margin {margin:g} rad): raise the fractions, lower base_frequency, "
            "or try more starts"
        )
    # the limits checked on a fine grid (FINE instants a period), the design scaled down to keep them there too
    tf = np.linspace(0.0, 1.0 / f0, FINE, endpoint=False)
    Sf, Cf = np.sin(np.outer(tf, wl)), np.cos(np.outer(tf, wl))
    scale_f = 1.0
    for _ in range(40):
        q, v, acc = motion(scale_f * best, Sf, Cf)
        if float(np.max(breaches(q, v, torques(q, v, acc)))) <= 0.0:
            break
        scale_f *= 0.995
    best = scale_f * best
    a, b = coeffs(best)
    offset = home - (-(b / wl).sum(axis=1))  # q(0) = offset − Σ_l b_jl/(ω l) = home
    ref = Fourier(f0, tuple(offset.tolist()), tuple(map(tuple, a.tolist())), tuple(map(tuple, b.tolist())))
    q, v, acc = motion(best, Sf, Cf)
    tau = torques(q, v, acc)
    cond = np.array([
        np.linalg.cond((X := np.column_stack([acc[:, j], v[:, j], np.sign(v[:, j])])) / np.sqrt(np.mean(X**2, axis=0)))
        for j in range(n)
    ])  # fmt: skip
    lim = robot.limits()
    rng_q = np.array(
        [math.nan if lo_ is None or hi_ is None else hi_ - lo_ for lo_, hi_ in zip(lim["lower"], lim["upper"])]
    )
    usage = {
        "position_range": np.ptp(q, axis=0) / rng_q,
        "velocity": np.abs(v).max(0) / np.array([math.nan if x is None else x for x in lim["velocity"]]),
        "effort": np.abs(tau).max(0) / np.array([math.nan if x is None else x for x in lim["effort"]]),
    }
    return Excitation(ref, T, ref.sample(np.array([0.0]))[0, 0].copy(), cond, usage)


def scenario_table(ex: Excitation, arm: str, dt: float = 1e-3) -> dict[str, Any]:
    """A scenario (TOML table) that runs the excitation on ``arm`` under computed torque at ``dt`` [s]."""
    return {
        "name": f"excitation of {Path(arm).stem if arm.endswith('.toml') or arm.endswith('.urdf') else arm}",
        "robot": arm,
        "controller": "computed_torque",
        "q0": ex.q0.tolist(),
        "T": ex.T,
        "dt": dt,
        "params": {"kp": 2500.0, "kd": 100.0},
        "reference": ex.reference.to_dict(),
    }


__all__ = ["Excitation", "excite", "scenario_table"]
