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

from numba import njit

from ftsmc.controllers import JIT, Controller, Params, gain, stack_empty


@dataclass(frozen=True)
class SlotineLiParams(Params):
    """``lam``: Λ [1/s] in (0, 1e6]; ``k``: K [N·m·s/rad] in (0, 1e6]."""

    lam: float = gain(5.0)
    k: float = gain(50.0)


P = SlotineLiParams.slots()  # where each parameter is in the kernel's p, by name


@njit(**JIT)
def slotine_li_kernel(t, y, r, p, m, out):
    """``out = [τ, s]``; ``m = [M0 (n·n), C0 (n·n), G0 (n)]`` row-major, as declared in model_terms.

    Written to be exportable (``ftsmc export``): scratch on the kernel's stack (``stack_empty``, not
    ``np.empty``) and the matrices read by flat index (no ``reshape``), so that its compiled code needs
    neither numba's heap nor its helpers, and runs without Python."""
    n = r.shape[1]
    q, dq, qd, dqd, ddqd = y[:n], y[n : 2 * n], r[0], r[1], r[2]
    lam, k = p[P.lam], p[P.k]
    nn = n * n
    dqr = stack_empty(n)
    ddqr = stack_empty(n)
    for i in range(n):
        e = q[i] - qd[i]
        de = dq[i] - dqd[i]
        dqr[i] = dqd[i] - lam * e
        ddqr[i] = ddqd[i] - lam * de
        out[n + i] = de + lam * e
    for i in range(n):
        acc = m[2 * nn + i] - k * out[n + i]
        for j in range(n):
            acc += m[i * n + j] * ddqr[j] + m[nn + i * n + j] * dqr[j]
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
