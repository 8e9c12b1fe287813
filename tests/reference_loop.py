"""The reference closed loop: a second implementation of ftsmc's integrator, written plainly in
Python (one run at a time, one RK4 step at a time, Pinocchio's Python calls), for the tests to check
the compiled loop against, to the bit.

It is an engine (:class:`ftsmc.plants.Engine`): put it in the registry in place of Pinocchio's,
``monkeypatch.setitem(ftsmc.options.ENGINES, "pinocchio", reference_loop.ENGINE)``, and ``simulate`` /
``simulate_batch`` run on it, with the same validation and the same Results.

What it shares with the compiled loop is only what is sampled ahead of the loop (the reference and a
time-only disturbance, in the same chunks, by the same function), so that the comparison checks the
integration: RK4 stages, zero-order hold, measurement delay, measurement noise (each run's own
generator, ``nv`` position values then ``nv`` velocity values per control instant), torque limits,
friction, a disturbance that depends on the state, the law's states, divergence and logging, the
velocity estimators and the motors (:mod:`ftsmc.sensing`, written here from their definitions).
"""

import math

import numpy as np
import pinocchio as pin

from ftsmc import _compiled
from ftsmc.controllers.base import Controller
from ftsmc.plants import Logged
from ftsmc.plants.pinocchio import PinocchioEngine
from ftsmc.sensing import ESTIMATORS


def _sign(x):
    return float((x > 0.0) - (x < 0.0))


def estimate(sensing, h, est, first, q):
    """One sample of the velocity estimator ``sensing`` names, at sample period h, on the measured
    angles q; est = [z0 (list), z1 (list)] updated in place; returns the velocity estimate."""
    nv = len(q)
    z0, z1 = est
    name = sensing["velocity"]
    for i in range(nv):
        if first:
            z0[i], z1[i] = float(q[i]), 0.0
        if name == "difference":
            T = 1.0 / (2.0 * math.pi * sensing["cutoff"])
            alpha = h / (h + T)
            raw = (float(q[i]) - z0[i]) * (1.0 / h)
            z1[i] = z1[i] + alpha * (raw - z1[i])
            z0[i] = float(q[i])
        else:
            L = sensing["lipschitz"]
            k1, k2 = sensing["lambda1"] * math.sqrt(L), 2.0 * sensing["lambda0"] * L
            beta = sensing.get("beta", 0.0)
            e = z0[i] - float(q[i])
            ae, se = abs(e), _sign(e)
            rt = math.sqrt(ae)
            phi1 = (rt + beta * ae * rt) * se
            phi2 = 0.5 * se + 2.0 * beta * e + 1.5 * beta * beta * (ae * ae) * se
            z0n = z0[i] + h * (z1[i] - k1 * phi1)
            z1[i] = z1[i] + h * (-k2 * phi2)
            z0[i] = z0n
    return np.array(z1)


def _config(plant, q):
    """Pinocchio's configuration of joint angles q (cos, sin for a continuous joint), with libm's cos
    and sin as the compiled loop calls them."""
    if plant.nq == plant.nv:
        return q
    Q = np.zeros(plant.nq)
    for k in range(plant.nv):
        a = float(q[plant._vidx[k]])
        i = int(plant._qidx[k])
        if plant._cont[k]:
            Q[i], Q[i + 1] = math.cos(a), math.sin(a)
        else:
            Q[i] = a
    return Q


class _Run:
    """One run: its law, state and buffers."""

    def __init__(self, plant, ctrl, y0, rng, options, limit, friction, dist):
        self.plant, self.ctrl, self.rng = plant, ctrl, rng
        self.data = plant.model.createData()
        self.nv = nv = plant.nv
        self.n2, self.ny = 2 * nv, y0.size
        self.Y = y0.copy()
        self.limit, self.friction, self.dist = limit, friction, dist
        self.noise = options.noise
        self.encoder_step = options.encoder_step
        self.sensing = options.sensing if (options.sensing or {}).get("velocity", "measured") in ESTIMATORS else None
        self.h = options.hold * options.dt
        self.est = [[0.0] * nv, [0.0] * nv]
        self.first_sample = True
        self.v_now = np.zeros(nv)
        self.noise_now = np.zeros(self.ny)
        self.held, self.held_dxc = np.zeros(nv), np.zeros(self.ny - self.n2)
        self.s_now = np.zeros(nv)
        self.tau, self.out = np.zeros(nv), np.zeros(self.ny)
        self.compiled = isinstance(ctrl, Controller)
        if self.compiled:
            self.m = np.zeros(ctrl.n_terms)
            self.views = ctrl.term_views(self.m)

    def draw_noise(self):
        nv = self.nv
        self.noise_now[:nv] = self.noise[0] * self.rng.standard_normal(nv)
        self.noise_now[nv : self.n2] = self.noise[1] * self.rng.standard_normal(nv)

    def control(self, t, y, r, sample=False):
        """The law at the measured state y (+ this instant's noise; the velocity estimator's sample
        when `sample`): self.tau and self.out."""
        nv, n2 = self.nv, self.n2
        if self.noise is not None:
            y = y + self.noise_now
        if self.encoder_step > 0:  # encoders: each angle rounded to the nearest count (ties to even)
            y = y.copy()
            y[:nv] = self.encoder_step * np.rint(y[:nv] / self.encoder_step)
        if sample and self.sensing is not None:
            y = y.copy()
            self.v_now = estimate(self.sensing, self.h, self.est, self.first_sample, y[:nv])
            self.first_sample = False
            y[nv:n2] = self.v_now
        ctrl = self.ctrl
        if self.compiled:
            Q = _config(self.plant, y[:nv])
            if ctrl.n_terms:
                ctrl.terms_at(Q, y[nv:n2], self.views)
            type(ctrl).kernel(t, np.ascontiguousarray(y), r, ctrl._p, self.m, self.out)
            u = self.out[:nv]
            if ctrl.form == "acceleration":
                nom = ctrl.nominal
                self.tau = pin.rnea(nom.model, nom.data, Q, y[nv:n2].copy(), u.copy()).copy()
            else:
                self.tau = u.copy()
        else:
            tau, dx = ctrl(t, y[:nv].copy(), y[nv:n2].copy(), (r[0].copy(), r[1].copy(), r[2].copy()), y[n2:].copy())
            self.out[:nv], self.out[nv:n2], self.out[n2:] = tau, np.nan, dx
            self.tau = self.out[:nv].copy()
        if self.limit is not None:
            self.tau = np.clip(self.tau, -self.limit, self.limit)

    def motor(self, cmd, first, slew, lag_half, lag_full):
        """The motors over one step from the held command: the torques at the step's start, middle, end."""
        if first:
            self.motor_u, self.motor_tau = cmd.copy(), cmd.copy()
        elif slew:
            self.motor_u = np.array([u + min(max(c - u, -s), s) for u, c, s in zip(self.motor_u, cmd, slew)])
        else:
            self.motor_u = cmd.copy()
        if lag_half:
            u, m = self.motor_u, self.motor_tau
            return m.copy(), u + (m - u) * np.array(lag_half), u + (m - u) * np.array(lag_full)
        return self.motor_u.copy(), self.motor_u.copy(), self.motor_u.copy()

    def stage(self, t, y, r, d, ctl, held=None):
        """K = [q̇, q̈, ẋ_c] at state y: the torque evaluated here (ctl) or the one held (or `held`)."""
        nv, n2 = self.nv, self.n2
        if ctl:
            self.control(t, y, r)
        applied = self.tau if ctl else (self.held if held is None else held)
        v = y[nv:n2]
        if self.dist is not None and d is None:  # a disturbance that depends on the state
            d = np.asarray(self.dist(t, y[:nv].copy(), v.copy()), dtype=float)
        taud = applied + (d if d is not None else 0.0)
        if self.friction is not None:
            f = self.friction
            visc, coul, eps, coul2, eps2 = f.viscous, f.coulomb, f.smoothing, f.coulomb2, f.smoothing2
            taud = taud - (visc * v + coul * np.array([math.tanh(x / eps) for x in v]))
            if coul2 is not None:  # the description's Coulomb friction, smoothed per joint
                taud = taud - coul2 * np.array([math.tanh(x / e) for x, e in zip(v, eps2)])
        acc = pin.aba(self.plant.model, self.data, _config(self.plant, y[:nv]), v.copy(), taud, pin.Convention.WORLD)
        return np.concatenate([v, acc, self.out[n2:] if ctl else np.zeros(self.ny - n2)])


def integrate(batch, progress, threads, on_diverged):
    """What ``ftsmc._compiled.integrate`` returns, ``(t, y, r, s, tau, v, dead)``, computed plainly."""
    plant, controllers, reference, dist = batch.robot, batch.controllers, batch.reference, batch.disturbance
    Q0, DQ0, XC0, options = batch.Q0, batch.DQ0, batch.XC0, batch.options
    limit, friction, rngs, log_idx = batch.torque_limit, batch.friction, batch.rngs, batch.log_idx
    B, nv = Q0.shape
    n2 = 2 * nv
    ny = n2 + XC0.shape[1]
    n_steps, dt, t0, hold, delay = options.n_steps, options.dt, options.t0, options.hold, options.delay
    estimated = (options.sensing or {}).get("velocity", "measured") in ESTIMATORS
    zoh = hold > 1 or delay > 0 or estimated or options.actuator is not None
    act = options.actuator or {}

    def joints(key):
        v = act.get(key)
        return [] if v is None else (list(v) * nv if len(v) == 1 else list(v))

    slew = [x * dt for x in joints("slew_rate")]
    lag_half = [math.exp(-math.pi * f * dt) for f in joints("bandwidth")]
    lag_full = [math.exp(-2.0 * math.pi * f * dt) for f in joints("bandwidth")]
    sampled = _compiled.time_only(dist)
    name = _compiled.dist_name(dist)
    n = len(log_idx)
    L_t, L_r = np.empty(n), np.empty((n, 3, nv))
    L_y, L_s, L_tau = np.empty((n, B, ny)), np.empty((n, B, nv)), np.empty((n, B, nv))
    L_v = np.empty((n, B, nv)) if estimated else None
    runs = [
        _Run(
            plant,
            controllers[b],
            np.concatenate([Q0[b], DQ0[b], XC0[b]]),
            None if rngs is None else rngs[b],
            options,
            limit,
            friction,
            None if sampled else dist,
        )
        for b in range(B)
    ]
    meas = [[None] * (delay + 1) for _ in range(B)]
    samples = [0] * B
    alive = [True] * B
    dead = {}
    li = 0
    chunk = _compiled.chunk_steps(B, nv, options.noise is not None, hold)
    for c0 in range(0, n_steps + 1, chunk):
        c1 = min(c0 + chunk, n_steps + 1)
        tk = t0 + np.arange(c0, c1 + 1) * dt
        th = tk[:-1] + 0.5 * dt
        Rk, Rh, Dk, Dh = _compiled.sample_chunk(reference, dist if sampled else None, tk, th, nv, name)
        for j in range(c1 - c0):
            step = c0 + j
            t = float(tk[j])
            logged = li < n and step == log_idx[li]
            dk = None if Dk is None else Dk[j]
            for b, run in enumerate(runs):
                if not alive[b]:
                    continue
                Y = run.Y
                if step % hold == 0 and run.noise is not None:
                    run.draw_noise()
                if not zoh:
                    K0 = run.stage(t, Y, Rk[j], dk, True)
                    applied = run.tau
                    if logged:
                        run.s_now = run.out[nv:n2].copy()
                else:
                    if step % hold == 0:
                        measured = Y
                        if delay:
                            meas[b][samples[b] % (delay + 1)] = Y[:n2].copy()
                            measured = np.concatenate([meas[b][max(0, samples[b] - delay) % (delay + 1)], Y[n2:]])
                        samples[b] += 1
                        run.control(t, measured, Rk[j], sample=True)
                        run.held, run.held_dxc = run.tau.copy(), run.out[n2:].copy()
                        run.s_now = run.out[nv:n2].copy()
                    a0 = ah = a1 = run.held
                    if options.actuator is not None:
                        a0, ah, a1 = run.motor(run.held, step == 0, slew, lag_half, lag_full)
                    K0 = run.stage(t, Y, Rk[j], dk, False, a0)
                    applied = a0
                if logged:
                    L_y[li, b], L_s[li, b], L_tau[li, b] = Y, run.s_now, applied
                    if L_v is not None:
                        L_v[li, b] = run.v_now
                if step == n_steps:
                    continue
                ctl = not zoh
                dh = None if Dh is None else Dh[j]
                half = 0.5 * dt
                K1 = run.stage(float(th[j]), Y + half * K0, Rh[j], dh, ctl, None if ctl else ah)
                K2 = run.stage(float(th[j]), Y + half * K1, Rh[j], dh, ctl, None if ctl else ah)
                K3 = run.stage(
                    float(tk[j + 1]),
                    Y + dt * K2,
                    Rk[j + 1],
                    None if Dk is None else Dk[j + 1],
                    ctl,
                    None if ctl else a1,
                )
                Yn = Y + (dt / 6.0) * (K0 + 2.0 * K1 + 2.0 * K2 + K3)
                finite = bool(np.all(np.isfinite(Yn)))
                big = float(np.max(np.abs(Yn[:n2]))) if finite else math.nan
                if zoh and (step + 1) % hold == 0:  # the law's states: forward Euler at the control rate
                    Yn[n2:] = Y[n2:] + (hold * dt) * run.held_dxc
                if not finite or big > options.max_abs_state:
                    alive[b] = False
                    dead[b] = on_diverged(controllers[b], t, Y.copy(), Rk[j], big)
                    continue
                run.Y = Yn
                if zoh and lag_half:
                    run.motor_tau = a1.copy()
            if logged:
                L_t[li], L_r[li] = t, Rk[j]
                li += 1
        if len(dead) == B:
            if B == 1:
                raise dead[0]
            break
    if callable(progress):
        progress(n_steps, n_steps)
    return L_t, L_y, L_r, L_s, L_tau, L_v, dead


class Engine(PinocchioEngine):
    """The reference loop as an engine (:class:`ftsmc.plants.Engine`): the engine it stands in for, its name and
    options' checks, with its own ``run``."""

    def run(self, batch, progress, threads, on_diverged):
        return Logged(*integrate(batch, progress, threads, on_diverged))


ENGINE = Engine()
