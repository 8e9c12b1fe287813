"""Issue 15's Panda case: the paper's adaptation against the per-joint variant, same gains.

Panda (fingers locked), +15 % link masses and a 1 kg payload unknown to the controller, the
paper's d(t) repeated over the joints at 0.1 of its size, 1 kHz zero-order hold, adaptation rate
10, a sinusoid of 0.2–0.3 rad at 0.4 Hz; prints the largest error after 1.5 s and per 0.25 s window.

    python benchmarks/per_joint_panda.py
"""

import numpy as np

import ftsmc

nominal = ftsmc.load_robot("panda")
plant = nominal.perturbed(mass_scale=1.15, payload=1.0)
q_mid = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])  # [rad]
ref = ftsmc.Sinusoid(offset=q_mid, amplitude=[0.3, 0.2, 0.3, 0.2, 0.3, 0.2, 0.3], frequency=0.4)
dist = ftsmc.PaperDisturbance(scale=0.1)  # at most 0.7 N·m
for mode in ("paper", "per_joint"):
    ctrl = ftsmc.ANFNFSMC(nominal, adaptation_rate=10.0, adaptation=mode)
    r = ftsmc.simulate(plant, ctrl, ref, q_mid, T=3.0, dt=1e-4, control_period=1e-3, disturbance=dist, log_every=10)
    late = np.max(np.abs(r.e[r.t >= 1.5]))
    windows = [np.max(np.abs(r.e[(r.t >= a) & (r.t < a + 0.25)])) for a in np.arange(0.0, 3.0, 0.25)]
    print(f"{mode:<10} max |e| for t >= 1.5 s: {late:.3f} rad; per 0.25 s: " + " ".join(f"{w:.3g}" for w in windows))
