"""The flexible-joint plant, a second time: Spong's model (:mod:`ftsmc.plants.flexible`) written plainly in Python —
one run at a time, one RK4 step at a time over [q, q̇, x_c] and [θ, θ̇], Pinocchio's Python ABA on the links — for
the tests to check ``src/cpp/plants/flexible.hpp`` against.

It is an engine: ``monkeypatch.setitem(ftsmc.options.ENGINES, "flexible", flexible_oracle.ENGINE)``. It shares with
the compiled plant what the run's options say (the numbers, read by :func:`ftsmc.plants.flexible.transmission`) and
the law's evaluation (the reference loop's ``_Run.control``, itself checked against the compiled loop); the model —
the link side without rotor inertia, the springs, the motors, the start in equilibrium, the RK4 over both sides —
is its own. It runs a law evaluated in every stage or held over a control period; not the noise, delays,
estimators or motor models (refused).
"""

import math

import numpy as np
import pinocchio as pin
import reference_loop as rl

from ftsmc import _compiled
from ftsmc.plants import Logged
from ftsmc.plants.flexible import FlexibleEngine, transmission


def integrate(batch, progress, threads, on_diverged):
    plant, controllers, reference, dist = batch.robot, batch.controllers, batch.reference, batch.disturbance
    Q0, DQ0, XC0, options, log_idx = batch.Q0, batch.DQ0, batch.XC0, batch.options, batch.log_idx
    if options.noise is not None or options.delay or options.sensing or options.actuator:
        raise NotImplementedError("the flexible oracle runs no noise, delay, sensing or motor model")
    if dist is not None and not _compiled.time_only(dist):
        raise NotImplementedError("the flexible oracle runs a time-only disturbance")
    numbers = transmission(plant, options.flexible or {})
    K, D, Bm, Dm, motor = numbers
    link = plant.model.copy()
    link.armature = np.zeros(link.nv)  # the rotor inertia is the motor side's
    data = link.createData()
    B, nv = Q0.shape
    n2, ny = 2 * nv, 2 * nv + XC0.shape[1]
    n_steps, dt, t0, hold = options.n_steps, options.dt, options.t0, options.hold
    zoh = hold > 1
    tk = t0 + np.arange(n_steps + 1) * dt
    th = tk[:-1] + 0.5 * dt
    Rk, Rh, Dk, Dh = _compiled.sample_chunk(reference, dist, tk, th, nv, _compiled.dist_name(dist))
    f = batch.friction

    def friction(v):
        if f is None:
            return 0.0
        out = f.viscous * v + f.coulomb * np.array([math.tanh(x / f.smoothing) for x in v])
        if f.coulomb2 is not None:
            out = out + f.coulomb2 * np.array([math.tanh(x / e) for x, e in zip(v, f.smoothing2)])
        return out

    def measured(y, z):
        return np.concatenate([z, y[n2:]]) if motor else y

    def slopes(run, t, y, z, r, d, ctl, held):
        if ctl:
            run.control(t, measured(y, z), r)
        tau = run.tau if ctl else held
        q, v, theta, dtheta = y[:nv], y[nv:n2], z[:nv], z[nv:]
        spring = K * (theta - q) + D * (dtheta - v)
        link_torque = spring + (0.0 if d is None else d) - friction(v)
        acc = pin.aba(link, data, rl._config(plant, q), v.copy(), link_torque, pin.Convention.WORLD)
        ky = np.concatenate([v, acc, run.out[n2:] if ctl else np.zeros(ny - n2)])
        return ky, np.concatenate([dtheta, (tau - spring - Dm * dtheta) / Bm])

    n = len(log_idx)
    L_t, L_r = tk[log_idx].copy(), Rk[log_idx].copy()
    L_y, L_s, L_tau, L_z = (np.empty((n, B, k)) for k in (ny, nv, nv, n2))
    dead = {}
    limit = batch.torque_limit
    for b in range(B):
        run = rl._Run(plant, controllers[b], np.concatenate([Q0[b], DQ0[b], XC0[b]]), None, options, limit, None, None)
        gravity = pin.computeGeneralizedGravity(link, data, rl._config(plant, Q0[b]))
        Y, Z = run.Y, np.concatenate([Q0[b] + gravity / K, DQ0[b]])
        li = 0
        for j in range(n_steps + 1):
            t, dk = float(tk[j]), None if Dk is None else Dk[j]
            if zoh and j % hold == 0:
                run.control(t, measured(Y, Z), Rk[j])
                run.held, run.held_dxc, run.s_now = run.tau.copy(), run.out[n2:].copy(), run.out[nv:n2].copy()
            held = run.held if zoh else None
            k0y, k0z = slopes(run, t, Y, Z, Rk[j], dk, not zoh, held)
            applied = held if zoh else run.tau
            if li < n and j == log_idx[li]:
                L_y[li, b], L_tau[li, b], L_z[li, b] = Y, applied, Z
                L_s[li, b] = run.s_now if zoh else run.out[nv:n2]
                li += 1
            if j == n_steps:
                break
            half, dh = 0.5 * dt, None if Dh is None else Dh[j]
            k1y, k1z = slopes(run, float(th[j]), Y + half * k0y, Z + half * k0z, Rh[j], dh, not zoh, held)
            k2y, k2z = slopes(run, float(th[j]), Y + half * k1y, Z + half * k1z, Rh[j], dh, not zoh, held)
            d1 = None if Dk is None else Dk[j + 1]
            k3y, k3z = slopes(run, float(tk[j + 1]), Y + dt * k2y, Z + dt * k2z, Rk[j + 1], d1, not zoh, held)
            Yn = Y + (dt / 6.0) * (k0y + 2.0 * k1y + 2.0 * k2y + k3y)
            Zn = Z + (dt / 6.0) * (k0z + 2.0 * k1z + 2.0 * k2z + k3z)
            if zoh and (j + 1) % hold == 0:
                Yn[n2:] = Y[n2:] + (hold * dt) * run.held_dxc
            big = max(float(np.max(np.abs(Yn[:n2]))), float(np.max(np.abs(Zn))))
            if not (np.all(np.isfinite(Yn)) and np.all(np.isfinite(Zn))) or big > options.max_abs_state:
                dead[b] = on_diverged(controllers[b], t, Y.copy(), Rk[j], big)
                break
            Y, Z = Yn, Zn
    if B == 1 and dead:
        raise dead[0]
    states = {"motor_q": L_z[:, :, :nv], "motor_dq": L_z[:, :, nv:]}
    return L_t, L_y, L_r, L_s, L_tau, None, dead, states


class Engine(FlexibleEngine):
    """The oracle as an engine (:class:`ftsmc.plants.Engine`): the engine it stands in for, its name and options'
    checks, with its own ``run``."""

    def run(self, batch, progress, threads, on_diverged):
        return Logged(*integrate(batch, progress, threads, on_diverged))


ENGINE = Engine()
