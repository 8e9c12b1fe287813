r"""The closed loop: fixed-step RK4 over ``[q, q̇, x_c]`` and the :class:`Result` it returns.

The plant's forward dynamics come from Pinocchio's ``aba``; the controller is evaluated
inside every RK4 stage (continuous control), or, with ``control_period``, once per period
with its torque held (zero-order hold) and its states advanced at the control rate by
forward Euler, as a sampled-data controller on hardware would.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from . import _validate as _v
from .controllers.base import Controller
from .disturbances import as_disturbance
from .errors import ParameterError, ResultFileError, ShapeError, SimulationDivergedError
from .metrics import Metrics, compute_metrics
from .robots import Robot

_ARRAYS = ("t", "q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc")
FORMAT_VERSION = 1


@dataclass
class Result:
    """A closed-loop run as time-major arrays.

    Attributes:
        t: times [s], shape (N,).
        q, dq: joint positions [rad] and velocities [rad/s], (N, nv).
        qd, dqd: desired positions and velocities, (N, nv).
        e, de: tracking error ``q − qd`` and its rate, (N, nv).
        s: the controller's sliding variable, (N, nv).
        tau: the torque the integrator applied at each logged instant [N·m], (N, nv)
            (after saturation; at the last instant, the torque the controller asks for).
        xc: controller states (e.g. adaptive gains), (N, n_states).
        meta: the inputs that produced the run (JSON-serialisable).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    dqd: np.ndarray
    e: np.ndarray
    de: np.ndarray
    s: np.ndarray
    tau: np.ndarray
    xc: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __iter__(self) -> Iterator[np.ndarray]:
        """Unpacks like a tuple: ``t, q, tau = result``."""
        return iter((self.t, self.q, self.tau))

    @property
    def nv(self) -> int:
        return self.q.shape[1]

    def metrics(self, error_tol: float = 1e-2, sliding_tol: float = 1e-2,
                t_end: float | None = None) -> Metrics:
        """Metrics over ``[t0, t_end]`` (default: the whole run); tolerances in [rad] and units of s."""
        sl = slice(None)
        if t_end is not None:
            sl = slice(0, int(np.searchsorted(self.t, t_end, side="right")))
        return compute_metrics(self.t[sl], self.e[sl], self.s[sl], self.tau[sl], error_tol, sliding_tol)

    def plot(self, **kwargs: Any):
        """Standard figure (positions, errors, sliding variables, torques); see :mod:`ftsmc.viz.plots`."""
        from .viz.plots import plot_result

        return plot_result(self, **kwargs)

    # -- files -------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write an ``.npz`` (no pickle) atomically: the old file or the complete new one."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
        arrays = {k: np.ascontiguousarray(getattr(self, k), dtype=float) for k in _ARRAYS}
        arrays["meta_json"] = np.array(json.dumps(self.meta, default=_json_default))
        arrays["format_version"] = np.array(FORMAT_VERSION)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **arrays)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            raise
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Result":
        """Read a file written by :meth:`save`; refuses pickled objects and malformed files."""
        path = Path(path)
        if not path.is_file():
            raise ResultFileError(f"result file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in (*_ARRAYS, "meta_json") if k not in z.files]
                if missing:
                    raise ResultFileError(f"{path} is not an ftsmc result: missing arrays {missing}")
                arrays = {k: np.array(z[k], dtype=float) for k in _ARRAYS}
                meta = json.loads(str(z["meta_json"][()]))
        except ResultFileError:
            raise
        except ValueError as exc:
            if "pickle" in str(exc).lower():
                raise ResultFileError(f"{path} holds pickled objects; ftsmc never loads pickle") from None
            raise ResultFileError(f"{path} is malformed or truncated: {exc}") from None
        except (OSError, EOFError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
            raise ResultFileError(f"{path} is malformed or truncated: {exc}") from None
        n = arrays["t"].shape[0]
        for k in _ARRAYS[1:]:
            if arrays[k].ndim != 2 or arrays[k].shape[0] != n:
                raise ResultFileError(f"{path}: array {k} has shape {arrays[k].shape}, expected ({n}, ·)")
        return cls(**arrays, meta=meta)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return repr(o)


def _describe(obj: Any) -> Any:
    to_dict = getattr(obj, "to_dict", None)
    return to_dict() if callable(to_dict) else repr(obj)


def simulate(plant: Robot, controller: Controller, reference: Any, q0: Any, dq0: Any = None, *,
             T: float = 6.0, dt: float = 1e-4, disturbance: Any = None, t0: float = 0.0,
             control_period: float | None = None, torque_limit: Any = None,
             noise_std: tuple[float, float] | None = None, seed: int = 0, log_every: int = 1,
             max_abs_state: float = 1e6, progress: bool | Callable[[int, int], None] = False,
             meta: dict[str, Any] | None = None) -> Result:
    r"""Run the closed loop ``M(q)q̈ + C(q,q̇)q̇ + G(q) = τ + d`` with fixed-step RK4.

    Args:
        plant: the true robot (integrated with ``aba``).
        controller: any :class:`~ftsmc.controllers.Controller` (holding the nominal model).
        reference: callable ``t -> (qd, q̇d, q̈d)`` with ``nv`` joints.
        q0: initial joint positions [rad], ``nv`` values.
        dq0: initial joint velocities [rad/s] (default zeros).
        T: horizon [s] > 0.
        dt: RK4 step [s] > 0, at most ``T``.
        disturbance: ``None``, ``"paper"``, or a callable ``d(t, q, q̇)`` [N·m].
        t0: start time [s].
        control_period: zero-order-hold period [s], an integer multiple of ``dt``; ``None``
            evaluates the controller in every RK4 stage.
        torque_limit: symmetric saturation ``|τ| ≤ limit`` [N·m], scalar or per joint.
        noise_std: ``(σ_q [rad], σ_q̇ [rad/s])`` of Gaussian measurement noise, seeded by ``seed``,
            drawn once per step (or per control period).
        log_every: keep every k-th step (the last instant is always kept).
        max_abs_state: a state component beyond this counts as divergence.
        progress: ``True`` for a tqdm bar, or a callback ``(step, n_steps)``.
        meta: extra JSON-serialisable data stored with the result.

    Returns:
        the :class:`Result`.

    Raises:
        ShapeError: ``q0``/``dq0`` of the wrong length (``expected 6 joint values, got 3``).
        ParameterError: a bad step, horizon, period, limit or noise level.
        SimulationDivergedError: the state stopped being finite or exceeded ``max_abs_state``.
    """
    if not isinstance(plant, Robot):
        raise _v.ParameterTypeError("plant", "an ftsmc.Robot", plant)
    if not isinstance(controller, Controller):
        raise _v.ParameterTypeError("controller", "an ftsmc controller", controller)
    nv = plant.nv
    if controller.nv != nv:
        raise ShapeError("controller", f"a controller for {nv} joints (the plant's)",
                         f"one for {controller.nv}", "")
    ref_nv = getattr(reference, "nv", nv)
    if not callable(reference):
        raise _v.ParameterTypeError("reference", "callable as reference(t) -> (qd, dqd, ddqd)", reference)
    if ref_nv != nv:
        raise ShapeError("reference", f"{nv} joints (the plant's)", ref_nv, "joints")
    q0 = plant.check_q(q0, "q0")
    dq0 = np.zeros(nv) if dq0 is None else plant.check_q(dq0, "dq0")
    T = _v.positive("T", T)
    dt = _v.positive("dt", dt)
    t0 = _v.real("t0", t0)
    if dt > T:
        raise ParameterError("dt", f"be <= T = {T:g} s", dt)
    n_steps = int(round(T / dt))
    if abs(n_steps * dt - T) > 1e-9 * max(T, 1.0):
        raise ParameterError("dt", f"divide T = {T:g} s into a whole number of steps", dt)
    if isinstance(log_every, bool) or not isinstance(log_every, (int, np.integer)) or log_every < 1:
        raise ParameterError("log_every", "be an integer >= 1", log_every)
    hold = 1
    if control_period is not None:
        cp = _v.positive("control_period", control_period)
        hold = int(round(cp / dt))
        if hold < 1 or abs(hold * dt - cp) > 1e-9 * cp:
            raise ParameterError("control_period", f"be a whole multiple of dt = {dt:g} s", control_period)
    limit = None
    if torque_limit is not None:
        limit = _v.vector("torque_limit", torque_limit, nv, "limits [N·m]")
        if np.any(limit <= 0):
            raise ParameterError("torque_limit", "contain only limits > 0 [N·m]", limit.tolist())
    sq = sdq = 0.0
    if noise_std is not None:
        ns = _v.vector("noise_std", noise_std, 2, "standard deviations (q, dq)")
        if np.any(ns < 0):
            raise ParameterError("noise_std", "contain only values >= 0", ns.tolist())
        sq, sdq = float(ns[0]), float(ns[1])
    max_abs_state = _v.positive("max_abs_state", max_abs_state)
    dist = as_disturbance(disturbance)
    rng = np.random.default_rng(seed)
    noisy = sq > 0.0 or sdq > 0.0

    nc = controller.n_states
    ref0 = reference(t0)
    xc = np.asarray(controller.initial_state(t0, q0, dq0, ref0), dtype=float).copy()
    if xc.shape != (nc,):
        raise ShapeError("controller.initial_state", nc, xc.shape, "states")

    log_idx = list(range(0, n_steps + 1, log_every))
    if log_idx[-1] != n_steps:
        log_idx.append(n_steps)
    n_log = len(log_idx)
    L = {k: np.empty((n_log, nv)) for k in ("q", "dq", "qd", "dqd", "s", "tau")}
    L_t = np.empty(n_log)
    L_xc = np.empty((n_log, nc))

    aba = plant.forward_dynamics

    def clip(tau: np.ndarray) -> np.ndarray:
        return np.clip(tau, -limit, limit) if limit is not None else tau

    def measure(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if not noisy:
            return q, v
        return q + sq * rng.standard_normal(nv), v + sdq * rng.standard_normal(nv)

    q, v = q0.copy(), dq0.copy()
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_steps, unit="step", leave=False, mininterval=0.5)
    cb = progress if callable(progress) else None
    tick = max(1, n_steps // 200)
    li = 0
    held_tau = None
    nq_noise = (q, v)
    for k in range(n_steps + 1):
        t = t0 + k * dt
        # --- sample instant: what is applied now
        if k % hold == 0:
            nq_noise = measure(q, v)
        qm, vm = nq_noise if noisy else (q, v)
        ref = reference(t)
        if hold > 1:
            if k % hold == 0:
                tau_c, dxc_c = controller(t, qm, vm, ref, xc)
                held_tau = clip(np.asarray(tau_c, dtype=float))
                held_dxc = dxc_c
            tau1, dxc1 = held_tau, held_dxc
        else:
            tau_c, dxc1 = controller(t, qm, vm, ref, xc)
            tau1 = clip(tau_c)
        if li < n_log and log_idx[li] == k:
            L_t[li] = t
            L["q"][li], L["dq"][li] = q, v
            L["qd"][li], L["dqd"][li] = ref[0], ref[1]
            L["s"][li] = controller.sliding_variable(t, qm, vm, ref, xc)
            L["tau"][li] = tau1
            L_xc[li] = xc
            li += 1
        if k == n_steps:
            break
        # --- RK4 step over [q, v, (xc)]
        a1 = aba(q, v, tau1 + dist(t, q, v))
        if hold > 1:
            th = t + 0.5 * dt
            q2, v2 = q + 0.5 * dt * v, v + 0.5 * dt * a1
            a2 = aba(q2, v2, tau1 + dist(th, q2, v2))
            q3, v3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2
            a3 = aba(q3, v3, tau1 + dist(th, q3, v3))
            q4, v4 = q + dt * v3, v + dt * a3
            a4 = aba(q4, v4, tau1 + dist(t + dt, q4, v4))
            if (k + 1) % hold == 0:
                xc = xc + (hold * dt) * held_dxc
        else:
            th = t + 0.5 * dt
            refh = reference(th)
            q2, v2, x2 = q + 0.5 * dt * v, v + 0.5 * dt * a1, xc + 0.5 * dt * dxc1
            tau2, dxc2 = controller(th, *_meas(noisy, q2, v2, q, v, qm, vm), refh, x2)
            a2 = aba(q2, v2, clip(tau2) + dist(th, q2, v2))
            q3, v3, x3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2, xc + 0.5 * dt * dxc2
            tau3, dxc3 = controller(th, *_meas(noisy, q3, v3, q, v, qm, vm), refh, x3)
            a3 = aba(q3, v3, clip(tau3) + dist(th, q3, v3))
            q4, v4, x4 = q + dt * v3, v + dt * a3, xc + dt * dxc3
            ref4 = reference(t + dt)
            tau4, dxc4 = controller(t + dt, *_meas(noisy, q4, v4, q, v, qm, vm), ref4, x4)
            a4 = aba(q4, v4, clip(tau4) + dist(t + dt, q4, v4))
            xc = xc + (dt / 6.0) * (dxc1 + 2.0 * dxc2 + 2.0 * dxc3 + dxc4)
        q_new = q + (dt / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v_new = v + (dt / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        big = max(np.max(np.abs(q_new)), np.max(np.abs(v_new)))
        if not (big <= max_abs_state) or not np.all(np.isfinite(xc)):
            if bar is not None:
                bar.close()
            reason = ("the state is no longer finite" if not math.isfinite(big)
                      else f"a state component reached {big:.3g} > max_abs_state = {max_abs_state:g}")
            raise SimulationDivergedError(
                t + dt, np.concatenate([q, v, xc]), reason,
                f"use a smaller dt (now {dt:g} s), set torque_limit, or start closer to the reference")
        q, v = q_new, v_new
        if bar is not None and k % tick == 0:
            bar.update(tick)
        if cb is not None and k % tick == 0:
            cb(k, n_steps)
    if bar is not None:
        bar.close()
    if cb is not None:
        cb(n_steps, n_steps)

    info = {
        "plant": {"name": plant.name, "source": plant.source, "nv": nv},
        "controller": _describe(controller),
        "nominal": {"name": controller.nominal.name, "source": controller.nominal.source},
        "reference": _describe(reference),
        "disturbance": _describe(dist),
        "q0": q0.tolist(), "dq0": dq0.tolist(), "T": T, "dt": dt, "t0": t0,
        "control_period": control_period, "torque_limit": None if limit is None else limit.tolist(),
        "noise_std": None if noise_std is None else [sq, sdq], "seed": seed, "log_every": int(log_every),
        "state_names": controller.state_names(),
    }
    if meta:
        info["user"] = meta
    return Result(t=L_t, q=L["q"], dq=L["dq"], qd=L["qd"], dqd=L["dqd"], e=L["q"] - L["qd"],
                  de=L["dq"] - L["dqd"], s=L["s"], tau=L["tau"], xc=L_xc, meta=info)


def _meas(noisy: bool, qs: np.ndarray, vs: np.ndarray, q: np.ndarray, v: np.ndarray,
          qm: np.ndarray, vm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stage measurement: the stage state plus this step's noise sample."""
    if not noisy:
        return qs, vs
    return qs + (qm - q), vs + (vm - v)


__all__ = ["Result", "simulate"]
