"""UR5 with a 2 kg payload unknown to the nominal model, ±20 % link-mass error and a
disturbance, tracking a smooth multi-joint reference: ANFNFSMC against Controllers 1–3 and
computed torque. Prints IAE, ITAE and peak torque per controller and writes the figures.

    python examples/ur5_payload.py
"""

import numpy as np
from _common import out_dir, quick

import ftsmc
from ftsmc.viz.plots import joint_panels, save_figure

out = out_dir("ur5_payload")
nominal = ftsmc.load_robot("ur5")
rng = np.random.default_rng(0)
scales = rng.uniform(0.8, 1.2, nominal.model.njoints - 1)  # ±20 % per link
plant = nominal.perturbed(mass_scale=scales, payload=2.0)  # + 2 kg at tool0 [kg]
q_start = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])  # [rad]
q_goal = np.array([0.8, -1.0, 1.0, -1.2, -1.2, 0.6])  # [rad]
ref = ftsmc.Quintic(start=q_start, goal=q_goal, duration=2.0)  # smooth point-to-point, 2 s
q0 = q_start + np.array([0.2, -0.15, 0.1, 0.2, -0.1, 0.15])  # start off the reference [rad]
dist = ftsmc.PaperDisturbance(scale=0.2)  # d(t) repeated over the joints [N·m]
T, dt = (2.0, 1e-3) if quick() else (4.0, 2e-4)

controllers = {
    "ANFNFSMC": ftsmc.ANFNFSMC(nominal, adaptation_rate=10.0),
    "Controller 1": ftsmc.Controller1(nominal),
    "Controller 2": ftsmc.Controller2(nominal),
    "Controller 3": ftsmc.Controller3(nominal),
    "Computed torque": ftsmc.ComputedTorque(nominal),
}
runs = {}
print(f"UR5, payload 2 kg, link masses x {np.round(scales, 2)}, T = {T} s, dt = {dt} s")
print(f"{'controller':<16} {'IAE [rad·s]':>12} {'ITAE [rad·s²]':>14} {'peak |τ| [N·m]':>15}")
for name, ctrl in controllers.items():
    try:
        r = ftsmc.simulate(plant, ctrl, ref, q0, T=T, dt=dt, disturbance=dist)
    except ftsmc.SimulationDivergedError as exc:
        print(f"{name:<16} diverged: {exc}")
        continue
    runs[name] = r
    m = r.metrics()
    print(f"{name:<16} {sum(m.iae):>12.4f} {sum(m.itae):>14.4f} {max(m.peak_torque):>15.1f}")
    r.save(out / f"{name.replace(' ', '_').lower()}.npz")
save_figure(
    joint_panels(runs, "e", "e{j} [rad]", "UR5 with an unknown 2 kg payload: tracking errors"), out / "errors.png"
)
save_figure(joint_panels(runs, "tau", "τ{j} [N·m]", "UR5: joint torques"), out / "torques.png")
print(f"figures and runs in {out}")
