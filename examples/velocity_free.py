"""The paper's future work, velocity-free control: experiment 5.4 with the law fed estimated velocities.

The proposed controller (ANFNFSMC, P1) on the paper's two-link arm, its 5.4 case (q0 = (2, 0.5),
D1, the paper's uncertainty and disturbance), sampled at 1 kHz (torque held), reading its joint
angles through 14-bit encoders (16384 counts per revolution). Its q̇ is measured (the full-state
law), or estimated from the quantised angles alone by each of ftsmc's estimators: the filtered
backward difference (50 Hz), Levant's differentiator and the uniform robust exact differentiator
(fixed time), both with L = 200 rad/s² (the full-state run's largest |q̈| is 138 rad/s²).
Prints the table (IAE per joint and against the full-state law, the estimate's RMS error, late
RMS tracking error, torque variation) and writes velocity_free.json and velocity_free.png.

    python examples/velocity_free.py
"""

import json

import numpy as np
from _common import out_dir, quick

import ftsmc
from ftsmc.viz.plots import plt, save_figure

out = out_dir("velocity_free")
T = 1.0 if quick() else 6.0
base = ftsmc.Scenario(
    robot="two_link",
    controller="anfnfsmc",
    q0=(2.0, 0.5),
    T=T,
    dt=1e-4,
    control_period=1e-3,
    reference={"kind": "paper_exponential", "k": 1.25},
    disturbance={"kind": "paper"},
)
ENC = {"encoder_counts": 16384}
CASES = {
    "measured q̇ (full state)": ENC,
    "filtered difference, 50 Hz": {**ENC, "velocity": "difference", "cutoff": 50.0},
    "Levant, L = 200": {**ENC, "velocity": "levant", "lipschitz": 200.0},
    "fixed time (URED), L = 200, β = 1": {**ENC, "velocity": "fixed_time", "lipschitz": 200.0, "beta": 1.0},
}
rows, runs = [], {}
for label, sensing in CASES.items():
    res = base.replace(sensing=sensing, name=label).run()
    m = res.metrics()
    late = res.t >= res.t[0] + 0.5 * (res.t[-1] - res.t[0])
    runs[label] = res
    rows.append(
        {
            "case": label,
            "iae": m.iae,
            "velocity_error_rms": m.velocity_error_rms,
            "late_rms": np.sqrt(np.mean(res.e[late] ** 2, axis=0)).tolist(),
            "torque_variation": m.torque_variation,
            "warnings": [w["kind"] for w in res.warnings],
        }
    )
full = rows[0]["iae"]
print(f"experiment 5.4, ANFNFSMC, 14-bit encoders, 1 kHz, T = {T:g} s")
print(
    "| q̇ the law reads | IAE joint 1, 2 [rad·s] | vs full state | q̇ error RMS [rad/s] | late RMS e [rad] "
    "| torque variation [N·m/s] |"
)
print("|---|---|---|---|---|---|")
for r in rows:
    rel = ", ".join(f"{100 * (a / b - 1):+.1f} %" for a, b in zip(r["iae"], full))
    ve = "—" if r["velocity_error_rms"] is None else ", ".join(f"{x:.3f}" for x in r["velocity_error_rms"])
    print(
        f"| {r['case']} | {r['iae'][0]:.4f}, {r['iae'][1]:.4f} | {rel} | {ve} | "
        + ", ".join(f"{x:.2e}" for x in r["late_rms"])
        + " | "
        + ", ".join(f"{x:.3g}" for x in r["torque_variation"])
        + " |"
    )
(out / "velocity_free.json").write_text(json.dumps(rows, indent=2) + "\n")
fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
for label, res in runs.items():
    ax[0].semilogy(res.t, np.abs(res.e[:, 0]) + 1e-12, label=label, lw=0.8)
    if res.dq_est is not None:
        ax[1].plot(res.t, res.dq_est[:, 0] - res.dq[:, 0], label=label, lw=0.6)
ax[0].set_ylabel("|e1| [rad]")
ax[1].set_ylabel("q̇1 estimate error [rad/s]")
ax[1].set_xlabel("t [s]")
ax[0].legend(fontsize=7)
save_figure(fig, out / "velocity_free.png")
print(f"wrote {out / 'velocity_free.json'}, {out / 'velocity_free.png'}")
