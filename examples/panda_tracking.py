"""Panda (7 joints, fingers locked) tracking a sinusoid under ANFNFSMC with +15 % link masses
and a 1 kg payload, with torque limits and sampled (1 kHz) control; writes the standard plot
and a self-contained meshcat recording (open it in any browser, no server needed).

    python examples/panda_tracking.py
"""

import numpy as np
from _common import out_dir, quick

import ftsmc
from ftsmc.viz.meshcat import record
from ftsmc.viz.plots import plot_result

out = out_dir("panda_tracking")
nominal = ftsmc.load_robot("panda")
plant = nominal.perturbed(mass_scale=1.15, payload=1.0)  # +15 %, 1 kg [kg]
q_mid = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8])  # [rad]
ref = ftsmc.Sinusoid(offset=q_mid, amplitude=[0.4, 0.3, 0.4, 0.3, 0.5, 0.3, 0.5], frequency=0.3)  # [rad], [Hz]
q0 = ref(0.0)[0] + 0.2  # [rad]
limits = [87, 87, 87, 87, 12, 12, 12]  # Panda's torque limits [N·m]
T = 1.5 if quick() else 5.0
r = ftsmc.simulate(
    plant,
    ftsmc.ANFNFSMC(nominal, adaptation_rate=10.0),
    ref,
    q0,
    T=T,
    dt=2e-4,
    control_period=1e-3,
    torque_limit=limits,
)
m = r.metrics()
print("IAE per joint [rad·s]:", np.round(m.iae, 4))
print("peak |τ| per joint [N·m]:", np.round(m.peak_torque, 1))
print("max |e| over the last second [rad]:", float(np.max(np.abs(r.e[r.t > T - 1.0]))))
r.save(out / "run.npz")
plot_result(r, path=out / "run.png", title="Panda under ANFNFSMC (1 kHz ZOH, torque limits)")
rec = record(r, out / "replay.html", fps=30)
print(f"wrote {out / 'run.png'} and {rec} ({rec.stat().st_size / 1e6:.1f} MB)")
