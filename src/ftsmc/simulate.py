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
    xc0 = np.asarray(controller.initial_state(t0, q0, dq0, ref0), dtype=float).copy()
    if xc0.shape != (nc,):
        raise ShapeError("controller.initial_state", nc, xc0.shape, "states")

    log_idx = np.arange(0, n_steps + 1, log_every)
    if log_idx[-1] != n_steps:
        log_idx = np.append(log_idx, n_steps)
    logs = _integrate(plant, controller, reference, dist, q0, dq0, xc0, t0, dt, n_steps, hold, limit,
                      (sq, sdq) if noisy else None, rng, log_idx, max_abs_state, progress)
    L_t, L_y, L_r, L_s, L_tau = logs
    L = {"q": L_y[:, :nv], "dq": L_y[:, nv:2 * nv], "qd": L_r[:, 0], "dqd": L_r[:, 1], "s": L_s, "tau": L_tau}
    L_xc = L_y[:, 2 * nv:]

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


_CHUNK = 2048


def _integrate(plant, controller, reference, dist, q0, dq0, xc0, t0, dt, n_steps, hold, limit, noise, rng,
               log_idx, max_abs_state, progress):
    """The RK4 loop. State ``y = [q, q̇, x_c]``; references (and time-only disturbances) are
    sampled in chunks ahead of the loop; the controller's compiled kernel writes
    ``[a_cmd, s, ẋ_c]``, the nominal RNEA turns ``a_cmd`` into τ, the plant's ABA gives q̈."""
    import pinocchio as pin

    from ._kernels import axpy, rk4_combine
    from .references import sample_reference

    nv = plant.nv
    nc = controller.n_states
    ny = 2 * nv + nc
    n2 = 2 * nv
    pm, pd = plant.model, plant.data
    nm, nd = controller.nominal.model, controller.nominal.data
    rnea, aba = pin.rnea, pin.aba
    evaluate = controller.evaluate
    time_only = bool(getattr(dist, "time_only", False)) and callable(getattr(dist, "sample", None))
    n_log = len(log_idx)
    L_t = np.empty(n_log)
    L_y = np.empty((n_log, ny))
    L_r = np.empty((n_log, 3, nv))
    L_s = np.empty((n_log, nv))
    L_tau = np.empty((n_log, nv))
    y = np.concatenate([q0, dq0, xc0])
    y_new = np.empty(ny)
    ys = np.empty(ny)
    ym = np.empty(ny)
    k = [np.empty(ny) for _ in range(4)]
    out = np.empty(2 * nv + nc)
    noise_vec = np.zeros(ny)
    lo = -limit if limit is not None else None
    half = 0.5 * dt
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_steps, unit="step", leave=False, mininterval=0.5)
    cb = progress if callable(progress) else None
    tick = max(1, n_steps // 200)
    li = 0
    next_log = log_idx[0]
    held_tau = np.zeros(nv)
    held_dxc = np.zeros(nc)
    s_now = np.zeros(nv)

    def stage(ts, yy, r, d_s, kk, control):
        """One RK4 stage at time ts and state yy: fills kk = [q̇, q̈, ẋ_c]; returns the applied τ."""
        if control:
            if noise is not None:
                np.add(yy, noise_vec, out=ym)
                yc = ym
            else:
                yc = yy
            evaluate(ts, yc, r, out)
            tau = rnea(nm, nd, yc[:nv], yc[nv:n2], out[:nv])
            if lo is not None:
                tau = np.clip(tau, lo, limit)
            else:
                tau = tau.copy()
            kk[n2:] = out[n2:]
        else:
            tau = held_tau
            kk[n2:] = 0.0
        if d_s is None:
            d_s = dist(ts, yy[:nv], yy[nv:n2])
        kk[nv:n2] = aba(pm, pd, yy[:nv], yy[nv:n2], tau + d_s)
        kk[:nv] = yy[nv:n2]
        return tau

    try:
        for c0 in range(0, n_steps + 1, _CHUNK):
            c1 = min(c0 + _CHUNK, n_steps + 1)
            ks = np.arange(c0, c1)
            tk = t0 + ks * dt
            th = tk + half
            tn = t0 + (ks + 1) * dt
            Rk = sample_reference(reference, tk, nv)
            Rh = sample_reference(reference, th, nv)
            Rn = sample_reference(reference, tn, nv)
            if time_only:
                Dk, Dh, Dn = dist.sample(tk, nv), dist.sample(th, nv), dist.sample(tn, nv)
            for j in range(c1 - c0):
                step = c0 + j
                t = tk[j]
                sample_instant = step % hold == 0
                if sample_instant and noise is not None:
                    noise_vec[:nv] = noise[0] * rng.standard_normal(nv)
                    noise_vec[nv:n2] = noise[1] * rng.standard_normal(nv)
                d1 = Dk[j] if time_only else None
                if hold == 1:
                    tau1 = stage(t, y, Rk[j], d1, k[0], True)
                    s_now = out[nv:n2].copy() if step == next_log else s_now
                else:
                    if sample_instant:
                        if noise is not None:
                            np.add(y, noise_vec, out=ym)
                            yc = ym
                        else:
                            yc = y
                        evaluate(t, yc, Rk[j], out)
                        tau = rnea(nm, nd, yc[:nv], yc[nv:n2], out[:nv])
                        held_tau = np.clip(tau, lo, limit) if lo is not None else tau.copy()
                        held_dxc = out[n2:].copy()
                        s_now = out[nv:n2].copy()
                    tau1 = stage(t, y, Rk[j], d1, k[0], False)
                if step == next_log:
                    L_t[li] = t
                    L_y[li] = y
                    L_r[li] = Rk[j]
                    L_s[li] = s_now
                    L_tau[li] = tau1
                    li += 1
                    next_log = log_idx[li] if li < n_log else -1
                if step == n_steps:
                    break
                dh = Dh[j] if time_only else None
                ctl = hold == 1
                axpy(y, half, k[0], ys)
                stage(th[j], ys, Rh[j], dh, k[1], ctl)
                axpy(y, half, k[1], ys)
                stage(th[j], ys, Rh[j], dh, k[2], ctl)
                axpy(y, dt, k[2], ys)
                stage(tn[j], ys, Rn[j], Dn[j] if time_only else None, k[3], ctl)
                big = rk4_combine(y, k[0], k[1], k[2], k[3], dt, n2, y_new)
                if hold > 1:
                    # sampled-data controller: states advance by forward Euler at the control rate
                    if (step + 1) % hold == 0:
                        y_new[n2:] = y[n2:] + (hold * dt) * held_dxc
                if not (big <= max_abs_state):
                    reason = ("the state is no longer finite" if math.isnan(big)
                              else f"a state component reached {big:.3g} > max_abs_state = {max_abs_state:g}")
                    raise SimulationDivergedError(
                        t + dt, y.copy(), reason,
                        f"use a smaller dt (now {dt:g} s), set torque_limit, or start closer to the reference")
                y, y_new = y_new, y
                if step % tick == 0:
                    if bar is not None:
                        bar.update(tick)
                    if cb is not None:
                        cb(step, n_steps)
    finally:
        if bar is not None:
            bar.close()
    if cb is not None:
        cb(n_steps, n_steps)
    return L_t, L_y, L_r, L_s, L_tau


__all__ = ["Result", "simulate"]
