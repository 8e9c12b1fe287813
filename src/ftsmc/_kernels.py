"""Compiled control laws (numba), in acceleration form.

Every controller of ftsmc computes a torque of the form ``τ = C0 q̇ + G0 + M0 a_cmd``, i.e.
one inverse-dynamics call of the nominal model, ``τ = rnea(q, q̇, a_cmd)``. The kernels here
compute ``a_cmd``, the controller-state derivative and the sliding variable per joint with
scalar loops: numba compiles them, and the same source runs as plain Python
(``kernel.py_func``), which the tests use as the cross-check.

Parameter vectors (float64, in this order):
Signature of every kernel: ``(t, y, r, p, aux, out)``, writing ``out = [a_cmd, s, ẋ_c]``, with ``y = [q, q̇, x_c]``,
``r = [[qd], [q̇d], [q̈d]]`` (shape (3, n)), ``p`` the parameters and ``aux`` a per-call scalar
(‖M0⁻¹‖₂ for Controller 1, unused otherwise).

  ANFNFSMC: alpha1, c1, r1, phi1, alpha2, c2, r2, phi2, eps, boundary_layer, rate, adaptive, b0, b1, b2
  Controller 1: kappa1, kappa2, ell1, ell2, a0, a1, a2   (plus ‖M0⁻¹‖₂ as an argument)
  Controller 2: Gamma, l, nu, k, omega0, omega2
  Controller 3: iota1, iota2, varphi1, varphi2, kappa, xi, upsilon0, upsilon1, upsilon2
  Computed torque: kp, kd
"""

from __future__ import annotations

import math

import numpy as np

from numba import njit

_JIT = dict(cache=True, nogil=True, fastmath=False)


@njit(**_JIT)
def _sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(**_JIT)
def _psi_ratio(x: float, eps: float) -> float:
    """ψε(x)/x for x >= 0, π/(2ε) at 0."""
    if x <= eps:
        if x == 0.0:
            return math.pi / (2.0 * eps)
        return math.sin(math.pi * x / (2.0 * eps)) / x
    return 1.0 / x


@njit(**_JIT)
def anfnfsmc(t, y, r, p, aux, out):
    """ANFNFSMC (41)–(45) (adaptive when p[11] = 1, else fixed bound p[12:15])."""
    n = r.shape[1]
    q, dq, xc, qd, dqd, ddqd = y[:n], y[n:2 * n], y[2 * n:], r[0], r[1], r[2]
    alpha1, c1, r1, phi1 = p[0], p[1], p[2], p[3]
    alpha2, c2, r2, phi2 = p[4], p[5], p[6], p[7]
    eps, delta, rate, adaptive = p[8], p[9], p[10], p[11]
    a_cmd = out[:n]
    s_out = out[n:2 * n]
    sbar = np.empty(n)
    nsb2 = 0.0
    nq2 = 0.0
    ndq2 = 0.0
    for i in range(n):
        e = q[i] - qd[i]
        de = dq[i] - dqd[i]
        ae = abs(e)
        if ae > 1.0:
            gam = r1
            epow = ae ** (r1 - 1.0)
            sge = ae ** r1 * _sign(e)
        else:
            gam = 1.0
            epow = 1.0
            sge = e
        g = alpha1 * sge + de
        ag = abs(g)
        sgn_g = _sign(g)
        eta = r1 if ag / c1 > 1.0 else phi1
        inv = 1.0 / eta
        beta = c1 ** (-inv)
        s = e + beta * ag ** inv * sgn_g
        varpi = ag ** (inv - 1.0) if ag > 0.0 else 0.0
        as_ = abs(s)
        R = (alpha2 * as_ ** r2 + c2 * as_ ** phi2) * _sign(s)
        k = eta / beta
        a_cmd[i] = ddqd[i] - (k * ag ** (2.0 - inv) * sgn_g + alpha1 * epow * (eta * g + gam * de)
                              + k * _psi_ratio(varpi, eps) * R)
        sb = (beta / eta) * varpi * s
        sbar[i] = sb
        s_out[i] = s
        nsb2 += sb * sb
        nq2 += q[i] * q[i]
        ndq2 += dq[i] * dq[i]
    nsb = math.sqrt(nsb2)
    nq = math.sqrt(nq2)
    if adaptive > 0.5:
        rho = xc[0] + xc[1] * nq + xc[2] * ndq2
        w = rate * nsb
        out[2 * n] = w
        out[2 * n + 1] = w * nq
        out[2 * n + 2] = w * ndq2
    else:
        rho = p[12] + p[13] * nq + p[14] * ndq2
    den = nsb + delta
    if den > 0.0:
        f = rho / den
        for i in range(n):
            a_cmd[i] -= f * sbar[i]


@njit(**_JIT)
def controller1(t, y, r, p, aux, out):
    """Controller 1 (67); ``aux`` is ‖M0⁻¹(q)‖₂."""
    n = r.shape[1]
    q, dq, qd, dqd, ddqd = y[:n], y[n:2 * n], r[0], r[1], r[2]
    inv_norm = aux
    kappa1, kappa2, ell1, ell2, a0, a1, a2 = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    a_cmd = out[:n]
    s = out[n:2 * n]
    ns2 = 0.0
    nq2 = 0.0
    ndq2 = 0.0
    for i in range(n):
        e = q[i] - qd[i]
        de = dq[i] - dqd[i]
        ae, ade = abs(e), abs(de)
        s[i] = e + ae ** kappa1 * _sign(e) + ade ** kappa2 * _sign(de)
        ns2 += s[i] * s[i]
        nq2 += q[i] * q[i]
        ndq2 += dq[i] * dq[i]
        a_cmd[i] = ddqd[i] - ((1.0 + kappa1 * ae ** (kappa1 - 1.0)) * ade ** (2.0 - kappa2) * _sign(de) / kappa2
                              + ell2 * s[i])
    uaux = inv_norm * (a0 + a1 * math.sqrt(nq2) + a2 * ndq2)
    ns = math.sqrt(ns2)
    if ns > 0.0:
        f = (ell1 + uaux) / ns
        for i in range(n):
            a_cmd[i] -= f * s[i]


@njit(**_JIT)
def controller2(t, y, r, p, aux, out):
    """Controller 2 (68); ``xc = [ω1 (n), ω, Ω(0) (n), t0]``."""
    n = r.shape[1]
    q, dq, xc, qd, dqd, ddqd = y[:n], y[n:2 * n], y[2 * n:], r[0], r[1], r[2]
    Gamma, l, nu, k, omega0, omega2 = p[0], p[1], p[2], p[3], p[4], p[5]
    dec = math.exp(-nu * (t - xc[2 * n + 1]))
    omega = xc[n]
    a_cmd = out[:n]
    s = out[n:2 * n]
    dxc = out[2 * n:]
    ns2 = 0.0
    for i in range(n):
        e = q[i] - qd[i]
        de = dq[i] - dqd[i]
        om0 = xc[n + 1 + i]
        si = Gamma * (de + l * e - om0 * dec)
        s[i] = si
        ns2 += si * si
        a_cmd[i] = ddqd[i] - ((l * de + nu * om0 * dec)
                              + (k * si + omega0 * math.sqrt(abs(si)) * _sign(si) + xc[i]))
        dxc[i] = omega * _sign(si)
    dxc[n] = omega2 * math.sqrt(ns2)
    for i in range(n + 1, 2 * n + 2):
        dxc[i] = 0.0


@njit(**_JIT)
def controller3(t, y, r, p, aux, out):
    """Controller 3 (69)–(70); ``xc = [â0, â1, â2]``."""
    n = r.shape[1]
    q, dq, xc, qd, dqd, ddqd = y[:n], y[n:2 * n], y[2 * n:], r[0], r[1], r[2]
    iota1, iota2, vp1, vp2, kappa, xi, u0, u1, u2 = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]
    a_cmd = out[:n]
    s = out[n:2 * n]
    nq2 = 0.0
    ndq2 = 0.0
    ns2 = 0.0
    nde2 = 0.0
    for i in range(n):
        nq2 += q[i] * q[i]
        ndq2 += dq[i] * dq[i]
    nq = math.sqrt(nq2)
    rho = xc[0] + xc[1] * nq + xc[2] * ndq2 + xi
    for i in range(n):
        e = q[i] - qd[i]
        de = dq[i] - dqd[i]
        ae, ade = abs(e), abs(de)
        sde = _sign(de)
        si = e + iota1 * ae ** vp1 * _sign(e) + iota2 * ade ** vp2 * sde
        s[i] = si
        ns2 += si * si
        nde2 += de * de
        a_cmd[i] = ddqd[i] - (ade ** (2.0 - vp2) * (1.0 + vp1 * iota1 * ae ** (vp1 - 1.0)) * sde / (iota2 * vp2)
                              + kappa * si + rho * _sign(si))
    w = math.sqrt(ns2) * math.sqrt(nde2) ** (vp2 - 1.0)
    out[2 * n] = u0 * w
    out[2 * n + 1] = u1 * w * nq
    out[2 * n + 2] = u2 * w * ndq2


@njit(**_JIT)
def computed_torque(t, y, r, p, aux, out):
    n = r.shape[1]
    q, dq, qd, dqd, ddqd = y[:n], y[n:2 * n], r[0], r[1], r[2]
    for i in range(n):
        e = q[i] - qd[i]
        de = dq[i] - dqd[i]
        out[i] = ddqd[i] - p[0] * e - p[1] * de
        out[n + i] = de + (p[0] / p[1]) * e


@njit(**_JIT)
def inv_norm_spd(M):
    """‖M⁻¹‖₂ = 1/λmin for a symmetric positive-definite M (upper triangle read)."""
    n = M.shape[0]
    S = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            S[i, j] = M[i, j]
            S[j, i] = M[i, j]
    return 1.0 / np.linalg.eigvalsh(S)[0]


#: kernel (by name) -> code for :func:`batch_eval`
KERNEL_CODES = {"anfnfsmc": 0, "controller1": 1, "controller2": 2, "controller3": 3, "computed_torque": 4}


@njit(**_JIT)
def batch_eval(code, t, Y, R, P, AUX, OUT):
    """Evaluate kernel ``code`` for every run: column b of ``Y`` (ny, B) and ``OUT``, row b of ``P``."""
    for b in range(Y.shape[1]):
        y = Y[:, b]
        out = OUT[:, b]
        if code == 0:
            anfnfsmc(t, y, R, P[b], AUX[b], out)
        elif code == 1:
            controller1(t, y, R, P[b], AUX[b], out)
        elif code == 2:
            controller2(t, y, R, P[b], AUX[b], out)
        elif code == 3:
            controller3(t, y, R, P[b], AUX[b], out)
        else:
            computed_torque(t, y, R, P[b], AUX[b], out)


@njit(**_JIT)
def pack_stage(Ys, ACC, OUT, nv, control, K):
    """``K[:, b] = [q̇, q̈, ẋ_c]`` for every run (``ẋ_c = 0`` between control instants)."""
    n2 = 2 * nv
    ny = Ys.shape[0]
    for b in range(Ys.shape[1]):
        for i in range(nv):
            K[i, b] = Ys[nv + i, b]
            K[nv + i, b] = ACC[i, b]
        for i in range(n2, ny):
            K[i, b] = OUT[i, b] if control else 0.0


@njit(**_JIT)
def axpy(y, h, k, out):
    """``out = y + h k`` (2-D arrays of one shape)."""
    for b in range(y.shape[1]):
        for i in range(y.shape[0]):
            out[i, b] = y[i, b] + h * k[i, b]


@njit(**_JIT)
def rk4_combine(Y, K1, K2, K3, K4, dt, n2, alive, OUT, BIG, max_abs):
    """``OUT = Y + dt/6 (K1 + 2 K2 + 2 K3 + K4)`` per live run (columns); ``BIG[b]`` = max
    |OUT[:n2, b]| (nan if an entry is not finite). Dead runs keep their state. Returns the
    number of live runs whose BIG is nan or exceeds ``max_abs``."""
    c = dt / 6.0
    ny = Y.shape[0]
    n_bad = 0
    for b in range(Y.shape[1]):
        if not alive[b]:
            for i in range(ny):
                OUT[i, b] = Y[i, b]
            BIG[b] = 0.0
            continue
        big = 0.0
        finite = True
        for i in range(ny):
            v = Y[i, b] + c * (K1[i, b] + 2.0 * K2[i, b] + 2.0 * K3[i, b] + K4[i, b])
            OUT[i, b] = v
            if not math.isfinite(v):
                finite = False
            elif i < n2 and abs(v) > big:
                big = abs(v)
        BIG[b] = big if finite else math.nan
        if not finite or big > max_abs:
            n_bad += 1
    return n_bad
