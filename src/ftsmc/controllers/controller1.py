r"""Controller 1 of the paper's comparison, [41], (67)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import _validate as _v
from ._jit import JIT, inv_norm_spd_flat, njit, sign
from .base import Controller, Params, gain, param


@dataclass(frozen=True)
class Controller1Params(Params):
    """Parameters of Controller 1 [41], (67); defaults are the paper's.

    Args:
        kappa1: in (kappa2, 10]; kappa2: in (1, 2); ell1, ell2: gains in (0, 1e6];
        a0, a1, a2: bound coefficients in [0, 1e6] of the uncertainty.
    """

    kappa1: float = param(2.0, "kappa2", _v.MAX_EXPONENT, why="(kappa1 > kappa2)")
    kappa2: float = param(5.0 / 3.0, 1.0, 2.0, hi_open=True)
    ell1: float = gain(1.0, search=(0.03333, 30))
    ell2: float = gain(2.0, search=(0.06667, 60))
    a0: float = gain(12.0, lo_open=False, search=(0.4, 360))
    a1: float = gain(2.2, lo_open=False, search=(0.07333, 66))
    a2: float = gain(2.8, lo_open=False, search=(0.09333, 84))


P = Controller1Params.slots()


@njit(**JIT)
def controller1_kernel(t, y, r, p, m, out):
    """Controller 1 (67); ``m`` holds ``M0(q)``, whose ``‖M0⁻¹‖₂ = 1/λmin`` scales ``u_aux``."""
    n = r.shape[1]
    q, dq, qd, dqd, ddqd = y[:n], y[n : 2 * n], r[0], r[1], r[2]
    inv_norm = inv_norm_spd_flat(m, n)
    kappa1, kappa2, ell1, ell2, a0, a1, a2 = p[P.kappa1], p[P.kappa2], p[P.ell1], p[P.ell2], p[P.a0], p[P.a1], p[P.a2]
    a_cmd = out[:n]
    s = out[n : 2 * n]
    ns2 = 0.0
    nq2 = 0.0
    ndq2 = 0.0
    for i in range(n):
        e = q[i] - qd[i]
        de = dq[i] - dqd[i]
        ae, ade = abs(e), abs(de)
        s[i] = e + ae**kappa1 * sign(e) + ade**kappa2 * sign(de)
        ns2 += s[i] * s[i]
        nq2 += q[i] * q[i]
        ndq2 += dq[i] * dq[i]
        a_cmd[i] = ddqd[i] - (
            (1.0 + kappa1 * ae ** (kappa1 - 1.0)) * ade ** (2.0 - kappa2) * sign(de) / kappa2 + ell2 * s[i]
        )
    uaux = inv_norm * (a0 + a1 * math.sqrt(nq2) + a2 * ndq2)
    ns = math.sqrt(ns2)
    if ns > 0.0:
        f = (ell1 + uaux) / ns
        for i in range(n):
            a_cmd[i] -= f * s[i]


class Controller1(Controller):
    r"""Controller 1 of [41], (67).

    .. math::
        s &= e + \mathrm{sig}(e)^{\kappa_1} + \mathrm{sig}(\dot e)^{\kappa_2} \\
        u_1 &= -M_0\big[\kappa_2^{-1}(1 + \kappa_1|e|^{\kappa_1-1})\circ\mathrm{sig}(\dot e)^{2-\kappa_2}
              + \ell_2 s + (\ell_1 + u_{aux}) s/\|s\|\big],\quad
        u_{aux} = \|M_0^{-1}\|_2 (a_0 + a_1\|q\| + a_2\|\dot q\|^2)

    SPEC decision: ``‖M0⁻¹‖`` is the induced 2-norm ``1/λmin(M0)``, so ``u_aux ≥ 0``.
    """

    kind = "controller1"
    label = "Controller 1"
    Params = Controller1Params
    kernel = controller1_kernel
    model_terms = ("M",)


__all__ = ["Controller1", "Controller1Params", "controller1_kernel"]
