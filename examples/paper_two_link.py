"""The paper's two-link arm, experiment 5.4: the four controllers, Table 1, Figure 12.

python examples/paper_two_link.py            # dt = 1e-4 as in the paper (~10 s)
"""

from _common import out_dir, quick

import ftsmc
from ftsmc.paper import COMPARISON, TABLE1
from ftsmc.viz.plots import joint_panels, save_figure

out = out_dir("paper_two_link")
plant = ftsmc.paper_two_link(nominal=False)  # m1 = 0.5, m2 = 1.5 kg
nominal = ftsmc.paper_two_link(nominal=True)  # m10 = 0.4, m20 = 1.2 kg
ref = ftsmc.PaperExponential(k=1.25)  # D1
dt = 1e-3 if quick() else 1e-4  # [s]
kinds = {
    "controller1": ftsmc.Controller1,
    "controller2": ftsmc.Controller2,
    "controller3": ftsmc.Controller3,
    "proposed": ftsmc.ANFNFSMC,
}
runs = {}
print(f"{'controller':<20} {'joint':>5} {'IAE':>8} {'paper':>8} {'ITAE':>8} {'paper':>8}")
for key, cls in kinds.items():
    r = ftsmc.simulate(plant, cls(nominal), ref, q0=[2.0, 0.5], T=6.0, dt=dt, disturbance="paper")
    runs[COMPARISON[key]] = r
    m = r.metrics()
    for j in (1, 2):
        piae, pitae = TABLE1[(key, j)]
        print(f"{COMPARISON[key]:<20} {j:>5} {m.iae[j - 1]:>8.4f} {piae:>8.4f} {m.itae[j - 1]:>8.4f} {pitae:>8.4f}")
save_figure(
    joint_panels(runs, "e", "e{j} [rad]", "Figure 12: position tracking errors under four controllers"),
    out / "fig12.png",
)
runs["Proposed controller"].save(out / "proposed.npz")
print(f"figure and run in {out}")
