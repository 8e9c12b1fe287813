r"""Computed torque with PD on the nominal model: the classical baseline."""

from __future__ import annotations

from dataclasses import dataclass

from .. import _validate as _v
from ._jit import JIT, njit
from .base import Controller, Params, param


@dataclass(frozen=True)
class ComputedTorqueParams(Params):
    """Computed-torque PD gains: ``kp`` [1/s²] in (0, 1e8] and ``kd`` [1/s] in [1e-6, 1e8]
    (default ωn = 5 rad/s, ζ = 1)."""

    kp: float = param(25.0, 0.0, 1e8, search=(1.0, 1e4))
    kd: float = param(10.0, _v.MIN_GAIN, 1e8, lo_open=False, search=(0.5, 500.0))  # a divisor in s


P = ComputedTorqueParams.slots()


@njit(**JIT)
def computed_torque_kernel(t, y, r, p, m, out):
    n = r.shape[1]
    q, dq, qd, dqd, ddqd = y[:n], y[n : 2 * n], r[0], r[1], r[2]
    kp, kd = p[P.kp], p[P.kd]
    for i in range(n):
        e = q[i] - qd[i]
        de = dq[i] - dqd[i]
        out[i] = ddqd[i] - kp * e - kd * de
        out[n + i] = de + (kp / kd) * e


class ComputedTorque(Controller):
    r"""Computed torque with PD on the nominal model: :math:`u = C_0\dot q + G_0 + M_0(\ddot q_d - k_p e - k_d \dot e)`.

    Its "sliding variable" is ``ė + (kp/kd) e``, for plots only.
    """

    kind = "computed_torque"
    label = "Computed torque"
    Params = ComputedTorqueParams
    kernel = computed_torque_kernel


__all__ = ["ComputedTorque", "ComputedTorqueParams", "computed_torque_kernel"]
