"""A second, independent implementation of the control laws, written with numpy straight from
SPEC (41)–(45), (67)–(70), using CRBA + nonLinearEffects for the nominal terms. The package's
compiled kernels + RNEA are checked against it."""

import math

import numpy as np


def _unit(x):
    n = math.sqrt(x @ x)
    return x / n if n > 0 else np.zeros_like(x)


def torque(ctrl, t, q, dq, ref, xc):
    """(τ, ẋ_c, s) of controller ``ctrl`` (an ftsmc controller, used for its params and nominal)."""
    if ctrl.kind not in KINDS:
        raise KeyError(f"no oracle for controller kind {ctrl.kind!r}: add one to tests/oracle.py")
    if ctrl.kind == "slotine_li":
        return _slotine_li(ctrl, q, dq, ref)
    M0, h0 = ctrl.nominal_terms(q, dq)
    qd, dqd, ddqd = ref
    e, de = q - qd, dq - dqd
    p = ctrl.params
    kind = ctrl.kind
    if kind in ("anfnfsmc", "nfnfsmc"):
        T = p.surface.terms(e, de)
        epow = np.abs(e) ** (T.gamma1 - 1.0)
        s = T.s
        R = (p.alpha2 * np.abs(s) ** p.r2 + p.c2 * np.abs(s) ** p.phi2) * np.sign(s)
        k = T.eta1 / T.beta
        from ftsmc.functions import psi_ratio

        v1 = (
            k * np.abs(T.g) ** (2.0 - 1.0 / T.eta1) * np.sign(T.g)
            + p.alpha1 * T.eta1 * epow * T.g
            + p.alpha1 * T.gamma1 * epow * de
            + k * psi_ratio(T.varpi, p.eps) * R
        )
        sbar = (T.beta / T.eta1) * T.varpi * s
        nsb = math.sqrt(sbar @ sbar)
        lam = p.adaptation_rate
        phi = np.array([1.0, np.linalg.norm(q), dq @ dq])
        if kind == "anfnfsmc" and p.adaptation == "per_joint":  # one bound per joint, its own |s̄_i|
            A = xc.reshape(-1, 3)
            rho_i = A @ phi
            den = np.abs(sbar) + p.boundary_layer
            term = np.where(den > 0, rho_i * sbar / np.where(den > 0, den, 1.0), 0.0)
            tau = h0 + M0 @ (ddqd - v1 - term)
            dxc = (lam * np.abs(sbar)[:, None] * phi[None, :]).ravel()
            return tau, dxc, s
        a = xc if kind == "anfnfsmc" else np.array(ctrl.bound)
        rho = a[0] + a[1] * np.linalg.norm(q) + a[2] * (dq @ dq)
        den = nsb + p.boundary_layer
        unit = sbar / den if den > 0 else np.zeros_like(sbar)
        tau = h0 + M0 @ (ddqd - v1 - rho * unit)
        dxc = lam * nsb * np.array([1.0, np.linalg.norm(q), dq @ dq]) if kind == "anfnfsmc" else np.zeros(0)
        return tau, dxc, s
    if kind == "controller1":
        s = e + np.abs(e) ** p.kappa1 * np.sign(e) + np.abs(de) ** p.kappa2 * np.sign(de)
        uaux = np.linalg.norm(np.linalg.inv(M0), 2) * (p.a0 + p.a1 * np.linalg.norm(q) + p.a2 * (dq @ dq))
        v1 = (
            (1.0 + p.kappa1 * np.abs(e) ** (p.kappa1 - 1.0)) * np.abs(de) ** (2.0 - p.kappa2) * np.sign(de) / p.kappa2
            + p.ell2 * s
            + (p.ell1 + uaux) * _unit(s)
        )
        return h0 + M0 @ (ddqd - v1), np.zeros(0), s
    if kind == "controller2":
        n = q.size
        om1, om, Om0, t0 = xc[:n], xc[n], xc[n + 1 : 2 * n + 1], xc[2 * n + 1]
        dec = math.exp(-p.nu * (t - t0))
        s = p.Gamma * (de + p.l * e - Om0 * dec)
        v = p.l * de + p.nu * Om0 * dec + p.k * s + p.omega0 * np.sqrt(np.abs(s)) * np.sign(s) + om1
        dxc = np.concatenate([om * np.sign(s), [p.omega2 * np.linalg.norm(s)], np.zeros(n + 1)])
        return h0 + M0 @ (ddqd - v), dxc, s
    if kind == "controller3":
        s = e + p.iota1 * np.abs(e) ** p.varphi1 * np.sign(e) + p.iota2 * np.abs(de) ** p.varphi2 * np.sign(de)
        rho = xc[0] + xc[1] * np.linalg.norm(q) + xc[2] * (dq @ dq) + p.xi
        v = (
            np.abs(de) ** (2 - p.varphi2)
            * (1 + p.varphi1 * p.iota1 * np.abs(e) ** (p.varphi1 - 1))
            * np.sign(de)
            / (p.iota2 * p.varphi2)
            + p.kappa * s
            + rho * np.sign(s)
        )
        w = np.linalg.norm(s) * np.linalg.norm(de) ** (p.varphi2 - 1)
        dxc = w * np.array([p.upsilon0, p.upsilon1 * np.linalg.norm(q), p.upsilon2 * (dq @ dq)])
        return h0 + M0 @ (ddqd - v), dxc, s
    if kind == "computed_torque":
        return h0 + M0 @ (ddqd - p.kp * e - p.kd * de), np.zeros(0), de + p.kp / p.kd * e
    raise ValueError(kind)


def _slotine_li(ctrl, q, dq, ref):
    """examples/slotine_li.py's law: M0 q̈r + C0 q̇r + G0 − K s, with C0 from the Christoffel
    symbols by finite differences of M0 (independent of Pinocchio's computeCoriolisMatrix)."""
    qd, dqd, ddqd = ref
    p = ctrl.params
    e, de = q - qd, dq - dqd
    dqr, ddqr, s = dqd - p.lam * e, ddqd - p.lam * de, de + p.lam * e
    nom = ctrl.nominal
    n = q.size
    h = 1e-6
    dM = [(nom.mass_matrix(q + h * np.eye(n)[k]) - nom.mass_matrix(q - h * np.eye(n)[k])) / (2 * h) for k in range(n)]
    C = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            C[i, j] = sum(0.5 * (dM[k][i, j] + dM[j][i, k] - dM[i][j, k]) * dq[k] for k in range(n))
    tau = nom.mass_matrix(q) @ ddqr + C @ dqr + nom.gravity(q) - p.k * s
    return tau, np.zeros(0), s


#: every law with an oracle here; tests fail for a registered law missing from it
KINDS = ("anfnfsmc", "nfnfsmc", "controller1", "controller2", "controller3", "computed_torque", "slotine_li")


def builtin_kinds():
    """The laws ftsmc ships, from the registry (never a hand-kept list)."""
    from ftsmc import CONTROLLERS

    return sorted(k for k, c in CONTROLLERS.items() if c.__module__.startswith("ftsmc."))
