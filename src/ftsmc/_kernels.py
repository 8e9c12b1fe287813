"""Compiled helpers of the closed loop (numba): RK4 stage packing, axpy, the combination with its
divergence check, and the joint-angle to Pinocchio-configuration map. The control laws live in
:mod:`ftsmc.controllers`, one file each."""

from __future__ import annotations

import math

from numba import njit

_JIT = dict(cache=True, nogil=True, fastmath=False)


@njit(**_JIT)
def angles_to_config(TH, vidx, qidx, cont, Q):
    """Pinocchio configurations ``Q`` (nq, B) from joint angles ``TH`` (nv, B): joint ``k`` at velocity
    index ``vidx[k]`` and configuration index ``qidx[k]``; a continuous joint (``cont[k]``) is
    ``(cos θ, sin θ)``, any other its coordinate itself."""
    for b in range(TH.shape[1]):
        for k in range(vidx.shape[0]):
            th = TH[vidx[k], b]
            if cont[k]:
                Q[qidx[k], b] = math.cos(th)
                Q[qidx[k] + 1, b] = math.sin(th)
            else:
                Q[qidx[k], b] = th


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
