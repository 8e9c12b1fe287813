r"""The MuJoCo plant's second implementation, for the tests only: the same closed loop written plainly in
Python over MuJoCo's Python bindings (``mujoco.mj_step`` with a Python ``mjcb_control``, the law through
``Controller.step``), for the runs without noise, delay, sensing or motor models. ``ftsmc.plants.mujoco``
(ftsmc's compiled loop stepping MuJoCo through its C API) is checked against it."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ftsmc import _validate as _v
from ftsmc._compiled import time_only
from ftsmc.errors import ParameterError
from ftsmc.plants import Logged
from ftsmc.plants.mujoco import JobModel, MujocoEngine, mujoco_module
from ftsmc.references import sample_reference


def _refuse(options: Any) -> None:
    """The run options the MuJoCo engine does not hold (they live in ftsmc's compiled loop)."""
    for what, given in (
        ("noise_std", options.noise is not None),
        ("delay", options.delay > 0),
        ("sensing", options.sensing is not None),
        ("actuator", options.actuator is not None),
    ):
        if given:
            raise ParameterError(
                what,
                'be left unset with engine = "mujoco" (measurement noise, delay, sensing and actuator models run '
                "in ftsmc's own loop only; run them with the pinocchio engine)",
                getattr(options, "noise_std" if what == "noise_std" else what),
            )


def integrate(batch, progress, threads, on_diverged):
    """The closed loop with MuJoCo as the plant: what :func:`ftsmc._compiled.integrate` returns,
    ``(t, y, r, s, tau, v, dead)`` (``v`` always ``None``: velocities are measured)."""
    plant, controllers, reference, dist = batch.robot, batch.controllers, batch.reference, batch.disturbance
    Q0, DQ0, XC0, options = batch.Q0, batch.DQ0, batch.XC0, batch.options
    limit, friction, log_idx = batch.torque_limit, batch.friction, batch.log_idx
    mujoco = mujoco_module()
    _refuse(options)

    B, nv = Q0.shape
    nc = XC0.shape[1]
    n2, ny = 2 * nv, 2 * nv + nc
    n_steps, dt, t0, hold = options.n_steps, options.dt, options.t0, options.hold
    zoh = options.zero_order_hold
    P = JobModel(plant, options, friction, nc)
    m = P.model
    d = mujoco.MjData(m)
    if P.source["kind"] == "mjcf":
        for c in controllers:
            if getattr(c, "nominal", None) is not None and c.nominal.nv != nv:
                raise ParameterError("controller", "hold a nominal model of the MJCF's joints", c.nominal.name)
    compiled = hasattr(controllers[0], "kernel_address")
    sampled_dist = dist is not None and time_only(dist)
    n = len(log_idx)
    L_t, L_r = np.empty(n), np.empty((n, 3, nv))
    L_y, L_s, L_tau = np.empty((n, B, ny)), np.empty((n, B, nv)), np.empty((n, B, nv))
    dead: dict[int, Any] = {}
    lim = None if limit is None else np.asarray(limit, dtype=float)
    tk_all = t0 + np.arange(n_steps + 1) * dt
    th_all = tk_all[:-1] + 0.5 * dt
    Rk = np.ascontiguousarray(sample_reference(reference, tk_all, nv))
    Rh = np.ascontiguousarray(sample_reference(reference, th_all, nv)) if n_steps else np.zeros((0, 3, nv))
    Dk = Dh = None
    if sampled_dist:
        Dk, Dh = dist.sample(tk_all, nv), dist.sample(th_all, nv) if n_steps else np.zeros((0, nv))
    L_t[:] = tk_all[log_idx]
    L_r[:] = Rk[log_idx]
    qadr, dadr = P.qadr, P.dadr
    contiguous = np.array_equal(qadr, np.arange(nv)) and np.array_equal(dadr, np.arange(nv)) and m.nv == nv
    applied = _Forces(nv, dist, sampled_dist, Dk, Dh, tk_all, th_all, P, contiguous)
    bad_acc = mujoco.mjtWarning.mjWARN_BADQACC

    for b, ctrl in enumerate(controllers):
        mujoco.mj_resetData(m, d)
        d.qpos[qadr] = Q0[b]
        d.qvel[dadr] = DQ0[b]
        if nc:
            d.act[:nc] = XC0[b]
        y = np.empty(ny)
        state = {
            "stage": 0,
            "j": 0,
            "err": None,
            "tau": np.zeros(nv),
            "s": np.zeros(nv),
            "held": np.zeros(nv),
            "dxc": np.zeros(nc),
        }
        params = ctrl

        def read(dd) -> np.ndarray:
            if contiguous:
                y[:nv] = dd.qpos
                y[nv:n2] = dd.qvel
            else:
                y[:nv] = dd.qpos[qadr]
                y[nv:n2] = dd.qvel[dadr]
            if nc:
                y[n2:] = dd.act[:nc]
            return y

        def law(t: float, yy: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return _law(params, compiled, lim, nv, t, yy, r)

        def forces(dd, stage: int, j: int, yy: np.ndarray) -> None:
            applied.write(dd, stage, j, yy)

        def callback(mm, dd) -> None:
            stage, j = state["stage"], state["j"]
            state["stage"] = stage + 1 if P.integrator == "rk4" else 0
            try:
                yy = read(dd)
                forces(dd, stage, j, yy)
                if zoh:
                    dd.ctrl[:nv] = state["held"]
                    if nc:
                        dd.ctrl[nv:] = 0.0
                    return
                r = Rk[j] if stage == 0 else (Rh[j] if stage < 3 else Rk[j + 1])
                ts = tk_all[j] if stage == 0 else (th_all[j] if stage < 3 else tk_all[j + 1])
                tau, s, dxc = law(float(ts), yy, r)
                if stage == 0:
                    state["tau"], state["s"] = tau, s
                dd.ctrl[:nv] = tau
                if nc:
                    dd.ctrl[nv:] = dxc
            except BaseException as exc:  # raised after the step, not inside MuJoCo
                if state["err"] is None:
                    state["err"] = exc
                dd.ctrl[:] = 0.0

        li = 0
        mujoco.set_mjcb_control(callback)
        try:
            for step in range(n_steps + 1):
                t = float(tk_all[step])
                read(d)
                if zoh and step % hold == 0:
                    tau, s, dxc = law(t, y, Rk[step])
                    state["held"], state["s"], state["dxc"] = tau, s, dxc
                    state["tau"] = tau
                elif not zoh and step == n_steps:
                    state["tau"], state["s"], _ = law(t, y, Rk[step])
                logged = li < n and log_idx[li] == step
                if logged:
                    L_y[li, b] = y
                if logged and (zoh or step == n_steps):
                    L_s[li, b] = state["s"]
                    L_tau[li, b] = state["held"] if zoh else state["tau"]
                if step == n_steps:
                    break
                last = y.copy()
                warned = d.warning[bad_acc].number
                state["stage"], state["j"] = 0, step
                d.time = t
                mujoco.mj_step(m, d)
                if state["err"] is not None:
                    raise state["err"]
                if logged:  # continuous: the torque and s of the step's first stage, at the logged state
                    if not zoh:
                        L_s[li, b] = state["s"]
                        L_tau[li, b] = state["tau"]
                    li += 1
                if zoh and nc and (step + 1) % hold == 0:
                    d.act[:nc] = d.act[:nc] + hold * dt * state["dxc"]
                yn = read(d)
                big = float(np.max(np.abs(yn[:n2])))
                if d.warning[bad_acc].number != warned or not np.all(np.isfinite(yn)) or big > options.max_abs_state:
                    finite = np.all(np.isfinite(yn)) and d.warning[bad_acc].number == warned
                    dead[b] = on_diverged(ctrl, t, last, Rk[step], big if finite else math.nan)
                    break
        finally:
            mujoco.set_mjcb_control(None)
        if b in dead and B == 1:
            raise dead[b]
        if callable(progress):
            progress(b + 1, B)
    return L_t, L_y, L_r, L_s, L_tau, None, dead


def _law(ctrl, compiled, lim, nv, t, yy, r):
    """The law at ``(t, y, r)``: ``(τ clipped to lim, s, ẋ_c)``, a compiled law through its ``step``, a Python one
    called as a user's is."""
    n2 = 2 * nv
    if compiled:
        out = ctrl.step(t, yy, r)
        tau, s, dxc = out[:nv].copy(), out[nv:n2].copy(), out[n2:].copy()
    else:
        tau, dxc = ctrl(t, yy[:nv].copy(), yy[nv:n2].copy(), (r[0].copy(), r[1].copy(), r[2].copy()), yy[n2:].copy())
        s = np.zeros(nv)
    if lim is not None:
        tau = np.clip(tau, -lim, lim)
    return tau, s, dxc


class _Forces:
    """The generalised forces a MuJoCo stage applies (``qfrc_applied``): the disturbance and the loop's Coulomb
    friction (MuJoCo's joint damping holds the viscous part)."""

    def __init__(self, nv, dist, sampled, Dk, Dh, tk, th, model, contiguous):
        self.nv, self.dist, self.sampled, self.Dk, self.Dh, self.tk, self.th = nv, dist, sampled, Dk, Dh, tk, th
        self.coul, self.eps, self.coul2, self.eps2 = model.coulomb, model.smoothing, model.coulomb2, model.smoothing2
        self.contiguous, self.dadr = contiguous, model.dadr

    def write(self, dd, stage: int, j: int, yy: np.ndarray) -> None:
        nv = self.nv
        v = yy[nv : 2 * nv]
        f = np.zeros(nv)
        if self.dist is not None:
            if self.sampled:
                f += self.Dk[j] if stage == 0 else (self.Dh[j] if stage < 3 else self.Dk[j + 1])
            else:
                ts = self.tk[j] if stage == 0 else (self.th[j] if stage < 3 else self.tk[j + 1])
                f += _v.returned("disturbance", "d", self.dist(ts, yy[:nv].copy(), v.copy()), nv, ts)
        if self.coul is not None:
            f -= self.coul * np.tanh(v / self.eps)
        if self.coul2 is not None:
            f -= self.coul2 * np.tanh(v / self.eps2)
        if self.contiguous:
            dd.qfrc_applied[:] = f
        else:
            dd.qfrc_applied[:] = 0.0
            dd.qfrc_applied[self.dadr] = f


__all__ = ["integrate"]


class Engine(MujocoEngine):
    """The oracle as an engine (:class:`ftsmc.plants.Engine`): the engine it stands in for, its name and options'
    checks, with its own ``run``."""

    def run(self, batch, progress, threads, on_diverged):
        return Logged(*integrate(batch, progress, threads, on_diverged))


ENGINE = Engine()
