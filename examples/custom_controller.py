"""Your own control law in one file, at compiled speed: Slotine–Li's passivity-based law,
written here the way a user would (outside ftsmc), run on UR5 against ANFNFSMC with link
masses +20 % and a 2 kg payload unknown to both. A plain Python PD law runs beside them on
the straightforward path, and the Slotine–Li law runs again as a batch over four gain sets.

The law (torque form: it needs ``M0``, ``C0`` and ``G0`` of the nominal model, not just one RNEA)::

    q̇r = q̇d − Λ e,   q̈r = q̈d − Λ ė,   s = ė + Λ e
    τ  = M0(q) q̈r + C0(q, q̇) q̇r + G0(q) − K s

Everything ftsmc needs is below: a parameter dataclass (ranges declared per field), a numba
kernel ``(t, y, r, p, m, out)`` and a ``Controller`` subclass naming them; defining the class
registers the kind ``"slotine_li"`` (so ``Scenario(controller="slotine_li", plugins=[this file])``
and ``ftsmc simulate --plugin examples/custom_controller.py --controller slotine_li`` work too).

    python examples/custom_controller.py
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

import ftsmc
from ftsmc.controllers import JIT, Controller, Params, gain


@dataclass(frozen=True)
class SlotineLiParams(Params):
    """``lam``: Λ [1/s] in (0, 1e6]; ``k``: K [N·m·s/rad] in (0, 1e6]."""

    lam: float = gain(5.0)
    k: float = gain(50.0)


@njit(**JIT)
def slotine_li_kernel(t, y, r, p, m, out):
    """``out = [τ, s]``; ``m = [M0 (n·n), C0 (n·n), G0 (n)]`` row-major, as declared in model_terms."""
    n = r.shape[1]
    q, dq, qd, dqd, ddqd = y[:n], y[n:2 * n], r[0], r[1], r[2]
    lam, k = p[0], p[1]
    M = m[:n * n].reshape((n, n))
    C = m[n * n:2 * n * n].reshape((n, n))
    g = m[2 * n * n:]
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
    """Slotine–Li (1987): adaptive-free passivity-based tracking with the nominal model."""

    kind = "slotine_li"
    label = "Slotine–Li"
    Params = SlotineLiParams
    kernel = slotine_li_kernel
    form = "torque"
    model_terms = ("M", "C", "g")


def main() -> None:
    import time

    from _common import out_dir, quick
    from ftsmc.viz.plots import joint_panels, save_figure

    out = out_dir("custom_controller")
    nominal = ftsmc.load_robot("ur5")
    plant = nominal.perturbed(mass_scale=1.2, payload=2.0)            # +20 % link masses, 2 kg at tool0
    q_mid = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0])               # [rad]
    ref = ftsmc.Sinusoid(offset=q_mid, amplitude=[0.3] * 6, frequency=0.4)
    q0 = q_mid + 0.1                                                   # start 0.1 rad off [rad]
    T, dt = (1.0, 1e-3) if quick() else (4.0, 1e-3)
    kp, kd = 400.0, 40.0

    def pd_gravity(t, q, dq, r):
        """A plain Python law: PD plus the nominal gravity, τ = G0(q) − Kp e − Kd ė [N·m]."""
        return nominal.gravity(q) - kp * (q - r[0]) - kd * (dq - r[1])

    laws = {"ANFNFSMC": ftsmc.ANFNFSMC(nominal, adaptation_rate=10.0),
            "Slotine–Li": SlotineLi(nominal),
            "PD + gravity (Python)": pd_gravity}
    print(f"UR5, link masses x1.2, payload 2 kg, sinusoid 0.3 rad at 0.4 Hz, T = {T} s, dt = {dt} s")
    print(f"{'controller':<24} {'IAE [rad·s]':>12} {'max|e| t>T/2 [rad]':>19} {'peak |τ| [N·m]':>15} "
          f"{'time [s]':>9}")
    runs = {}
    for name, law in laws.items():
        t0 = time.perf_counter()
        res = ftsmc.simulate(plant, law, ref, q0, T=T, dt=dt)
        wall = time.perf_counter() - t0
        runs[name] = res
        m = res.metrics()
        late = np.max(np.abs(res.e[res.t >= T / 2]))
        print(f"{name:<24} {sum(m.iae):>12.4f} {late:>19.2e} {max(m.peak_torque):>15.1f} {wall:>9.2f}")
    # the same law as a batch over four gain sets, in one integration
    gains = [dict(lam=5.0, k=50.0), dict(lam=10.0, k=50.0), dict(lam=5.0, k=20.0), dict(lam=10.0, k=20.0)]
    batch = ftsmc.simulate_batch(plant, [SlotineLi(nominal, **g) for g in gains], ref, [q0] * 4, T=T, dt=dt)
    print("Slotine–Li gain sweep (one batched integration):")
    for g, res in zip(gains, batch):
        what = f"IAE {sum(res.metrics().iae):.4f} rad·s" if isinstance(res, ftsmc.Result) else f"failed: {res}"
        print(f"  lam = {g['lam']:>4}, k = {g['k']:>5}: {what}")
    same = np.array_equal(batch[0].q, runs["Slotine–Li"].q) and np.array_equal(batch[0].tau, runs["Slotine–Li"].tau)
    print(f"batched run 1 equals the single run bit for bit: {same}")
    save_figure(joint_panels(runs, "e", "e{j} [rad]", "UR5 (+20 % mass, 2 kg payload): tracking errors"),
                out / "errors.png")
    print(f"figure in {out}")


if __name__ == "__main__":
    main()
