"""Slotine–Li's passivity-based tracking law as a user writes one: this file is the whole law
(parameters, kernel, class), outside ftsmc. Importing it registers the kind ``"slotine_li"``.

The law (torque form: it needs ``M0``, ``C0`` and ``G0`` of the nominal model, not just one RNEA)::

    q̇r = q̇d − Λ e,   q̈r = q̈d − Λ ė,   s = ė + Λ e
    τ  = M0(q) q̈r + C0(q, q̇) q̇r + G0(q) − K s

Use it with ``import slotine_li`` (this folder on the path), ``ftsmc.controllers.load_plugin(
"examples/slotine_li.py")``, ``plugins = ["examples/slotine_li.py"]`` in a scenario, or
``ftsmc simulate --plugin examples/slotine_li.py --controller slotine_li``.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

from ftsmc.controllers import JIT, Controller, Params, gain


@dataclass(frozen=True)
class SlotineLiParams(Params):
    """``lam``: Λ [1/s] in (0, 1e6]; ``k``: K [N·m·s/rad] in (0, 1e6]."""

    lam: float = gain(5.0)
    k: float = gain(50.0)


P = SlotineLiParams.slots()  # where each parameter is in the kernel's p, by name


@njit(**JIT)
def slotine_li_kernel(t, y, r, p, m, out):
    """``out = [τ, s]``; ``m = [M0 (n·n), C0 (n·n), G0 (n)]`` row-major, as declared in model_terms."""
    n = r.shape[1]
    q, dq, qd, dqd, ddqd = y[:n], y[n : 2 * n], r[0], r[1], r[2]
    lam, k = p[P.lam], p[P.k]
    M = m[: n * n].reshape((n, n))
    C = m[n * n : 2 * n * n].reshape((n, n))
    g = m[2 * n * n :]
    dqr = np.empty(n)
    ddqr = np.empty(n)
    for i in range(n):
        e = q[i] - qd[i]
        de = dq[i] - dqd[i]
        dqr[i] = dqd[i] - lam * e
        ddqr[i] = ddqd[i] - lam * de
        out[n + i] = de + lam * e
    for i in range(n):
        acc = g[i] - k * out[n + i]
        for j in range(n):
            acc += M[i, j] * ddqr[j] + C[i, j] * dqr[j]
        out[i] = acc


class SlotineLi(Controller):
    """Slotine–Li (1987): passivity-based tracking with the nominal model (no adaptation here)."""

    kind = "slotine_li"
    label = "Slotine–Li"
    Params = SlotineLiParams
    kernel = slotine_li_kernel
    form = "torque"
    model_terms = ("M", "C", "g")


__all__ = ["SlotineLi", "SlotineLiParams", "slotine_li_kernel"]
