r"""Controller 2 of the paper's comparison, [9], (68)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import JIT, njit, sign
from .base import Controller, Params, Ref, gain


@dataclass(frozen=True)
class Controller2Params(Params):
    """Parameters of Controller 2 [9], (68); defaults are the paper's.

    Args:
        Gamma: surface gain in (0, 1e6]; l: error gain in (0, 1e6]; nu: decay rate ν in (0, 1e6] [1/s];
        k: linear reaching gain in (0, 1e6]; omega0: in [0, 1e6]; omega2: adaptation rate in [0, 1e6].
    """

    Gamma: float = gain(1.0, search=(0.03333, 30))
    l: float = gain(2.0, search=(0.06667, 60))  # noqa: E741 - the paper's name
    nu: float = gain(4.0, search=(0.1333, 120))
    k: float = gain(2.0, search=(0.06667, 60))
    omega0: float = gain(20.0, lo_open=False, search=(0.6667, 600))
    omega2: float = gain(1.0, lo_open=False, search=(0.03333, 30))


P = Controller2Params.slots()


@njit(**JIT)
def controller2_kernel(t, y, r, p, m, out):
    """Controller 2 (68); ``xc = [ω1 (n), ω, Ω(0) (n), t0]``."""
    n = r.shape[1]
    q, dq, xc, qd, dqd, ddqd = y[:n], y[n : 2 * n], y[2 * n :], r[0], r[1], r[2]
    Gamma, l, nu, k, omega0, omega2 = p[P.Gamma], p[P.l], p[P.nu], p[P.k], p[P.omega0], p[P.omega2]  # noqa: E741
    dec = math.exp(-nu * (t - xc[2 * n + 1]))
    omega = xc[n]
    a_cmd = out[:n]
    s = out[n : 2 * n]
    dxc = out[2 * n :]
    ns2 = 0.0
    for i in range(n):
        e = q[i] - qd[i]
        de = dq[i] - dqd[i]
        om0 = xc[n + 1 + i]
        si = Gamma * (de + l * e - om0 * dec)
        s[i] = si
        ns2 += si * si
        a_cmd[i] = ddqd[i] - ((l * de + nu * om0 * dec) + (k * si + omega0 * math.sqrt(abs(si)) * sign(si) + xc[i]))
        dxc[i] = omega * sign(si)
    dxc[n] = omega2 * math.sqrt(ns2)
    for i in range(n + 1, 2 * n + 2):
        dxc[i] = 0.0


class Controller2(Controller):
    r"""Controller 2 of [9], (68): an integral sliding surface with a super-twisting-like term.

    .. math::
        \Omega &= \dot e + l e,\quad s = \Gamma(\Omega - \Omega(0) e^{-\nu (t - t_0)}) \\
        u_1 &= -M_0 (l \dot e + \nu\Omega(0) e^{-\nu (t - t_0)}),\quad
        u_2 = -M_0 (k s + \omega_0 \mathrm{sig}(s)^{0.5} + \omega_1) \\
        \dot\omega_1 &= \omega\,\mathrm{sign}(s),\quad \dot\omega = \omega_2 \|s\|

    State ``x_c = [ω1 (nv), ω, Ω(0) (nv), t0]``; ``Ω(0)`` and ``t0`` are captured by
    :meth:`initial_state` and have zero derivative (SPEC decision: ``ω1(0) = 0, ω(0) = 0``).
    """

    kind = "controller2"
    label = "Controller 2"
    Params = Controller2Params
    kernel = controller2_kernel

    @property
    def n_states(self) -> int:  # type: ignore[override]
        return 2 * self.nv + 2

    def state_names(self) -> list[str]:
        n = self.nv
        return [f"omega1_{i + 1}" for i in range(n)] + ["omega"] + [f"Omega0_{i + 1}" for i in range(n)] + ["t0"]

    def initial_state(self, t0, q0, dq0, ref0: Ref) -> np.ndarray:
        n = self.nv
        xc = np.zeros(self.n_states)
        xc[n + 1 : 2 * n + 1] = (dq0 - ref0[1]) + self.params.l * (q0 - ref0[0])
        xc[2 * n + 1] = t0
        return xc


__all__ = ["Controller2", "Controller2Params", "controller2_kernel"]
