r"""Controller 3 of the paper's comparison, [26], (69)–(70)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import _validate as _v
from ._jit import JIT, njit, sign
from .base import Controller, Params, gain, param


@dataclass(frozen=True)
class Controller3Params(Params):
    """Parameters of Controller 3 [26], (69)–(70); defaults are the paper's.

    Args:
        iota1: surface gain in (0, 1e6]; iota2: in [1e-6, 1e6] (a divisor) (both lost in the
            extraction; SPEC decision 1, 1); varphi1: in (varphi2, 10]; varphi2: in (1, 2);
        kappa: in (0, 1e6]; xi: in [0, 1e6]; upsilon0..2: in (0, 1e6].
    """

    iota1: float = gain(1.0, search=(0.03333, 30))
    iota2: float = gain(1.0, _v.MIN_GAIN, lo_open=False, search=(0.03333, 30))
    varphi1: float = param(2.0, "varphi2", _v.MAX_EXPONENT, why="(varphi1 > varphi2)")
    varphi2: float = param(5.0 / 3.0, 1.0, 2.0, hi_open=True)
    kappa: float = gain(2.0, search=(0.06667, 60))
    xi: float = gain(1.0, lo_open=False, search=(0.03333, 30))
    upsilon0: float = gain(1.0, search=(0.03333, 30))
    upsilon1: float = gain(1.0, search=(0.03333, 30))
    upsilon2: float = gain(1.0, search=(0.03333, 30))


P = Controller3Params.slots()


@njit(**JIT)
def controller3_kernel(t, y, r, p, m, out):
    """Controller 3 (69)–(70); ``xc = [â0, â1, â2]``."""
    n = r.shape[1]
    q, dq, xc, qd, dqd, ddqd = y[:n], y[n : 2 * n], y[2 * n :], r[0], r[1], r[2]
    iota1, iota2, vp1, vp2, kappa, xi = p[P.iota1], p[P.iota2], p[P.varphi1], p[P.varphi2], p[P.kappa], p[P.xi]
    u0, u1, u2 = p[P.upsilon0], p[P.upsilon1], p[P.upsilon2]
    a_cmd = out[:n]
    s = out[n : 2 * n]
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
        sde = sign(de)
        si = e + iota1 * ae**vp1 * sign(e) + iota2 * ade**vp2 * sde
        s[i] = si
        ns2 += si * si
        nde2 += de * de
        a_cmd[i] = ddqd[i] - (
            ade ** (2.0 - vp2) * (1.0 + vp1 * iota1 * ae ** (vp1 - 1.0)) * sde / (iota2 * vp2)
            + kappa * si
            + rho * sign(si)
        )
    w = math.sqrt(ns2) * math.sqrt(nde2) ** (vp2 - 1.0)
    out[2 * n] = u0 * w
    out[2 * n + 1] = u1 * w * nq
    out[2 * n + 2] = u2 * w * ndq2


class Controller3(Controller):
    r"""Controller 3 of [26], (69)–(70): adaptive nonsingular fast terminal sliding mode.

    .. math::
        s &= e + \iota_1\mathrm{sig}(e)^{\varphi_1} + \iota_2\mathrm{sig}(\dot e)^{\varphi_2} \\
        u_1 &= -\frac{M_0}{\iota_2\varphi_2}|\dot e|^{2-\varphi_2}\circ(1 + \varphi_1\iota_1|e|^{\varphi_1-1})
              \circ\mathrm{sign}(\dot e) \\
        u_2 &= -M_0\big(\kappa s + (\hat a_0 + \hat a_1\|q\| + \hat a_2\|\dot q\|^2 + \xi)\,\mathrm{sign}(s)\big) \\
        \dot{\hat a}_j &= \upsilon_j \|s\|\,\|\dot e\|^{\varphi_2-1}\cdot(1, \|q\|, \|\dot q\|^2)_j

    State ``x_c = [â0, â1, â2]``, starting at 0.
    """

    kind = "controller3"
    label = "Controller 3"
    Params = Controller3Params
    kernel = controller3_kernel
    n_states = 3

    def state_names(self) -> list[str]:
        return ["a0_hat", "a1_hat", "a2_hat"]


__all__ = ["Controller3", "Controller3Params", "controller3_kernel"]
