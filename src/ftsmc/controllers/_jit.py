"""Scalar helpers shared by the compiled laws (numba), and the options they are compiled with."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: numba options of every kernel: cached on disk, no GIL, strict IEEE arithmetic (bitwise reproducible)
JIT = dict(cache=True, nogil=True, fastmath=False)


@njit(**JIT)
def sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@njit(**JIT)
def psi_ratio(x: float, eps: float) -> float:
    """ψε(x)/x for x >= 0, π/(2ε) at 0."""
    if x <= eps:
        if x == 0.0:
            return math.pi / (2.0 * eps)
        return math.sin(math.pi * x / (2.0 * eps)) / x
    return 1.0 / x


@njit(**JIT)
def inv_norm_spd(M):
    """‖M⁻¹‖₂ = 1/λmin for a symmetric positive-definite M (upper triangle read)."""
    n = M.shape[0]
    S = np.empty((n, n))
    for i in range(n):
        for j in range(i, n):
            S[i, j] = M[i, j]
            S[j, i] = M[i, j]
    return 1.0 / np.linalg.eigvalsh(S)[0]


@njit(**JIT)
def symmetric_from_upper(M, out):
    """``out`` = the symmetric matrix whose upper triangle is ``M``'s."""
    n = M.shape[0]
    for i in range(n):
        for j in range(i, n):
            out[i, j] = M[i, j]
            out[j, i] = M[i, j]


__all__ = ["JIT", "symmetric_from_upper", "inv_norm_spd", "psi_ratio", "sign"]
