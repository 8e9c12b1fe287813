"""Regenerate docs/references.md's figures and its marked section: the Panda's hand drawing a square (Cartesian
reference) and the UR5 through three waypoints from a start 0.3 rad off, each run and measured here.

    python docs/references/make.py        # about half a minute
"""

from __future__ import annotations

import os
import sys
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib.pyplot as plt  # noqa: E402

import ftsmc  # noqa: E402
from ftsmc._io import replace_marked_section  # noqa: E402
from ftsmc.references import Cartesian, Waypoints, frame_errors  # noqa: E402
from ftsmc.viz.plots import plot_result  # noqa: E402


def positions(robot, Q):
    data = robot.model.createData()
    out = []
    for q in Q:
        pin.framesForwardKinematics(robot.model, data, robot.configuration(q))
        out.append(data.oMf[robot.end_effector_id].translation.copy())
    return np.array(out)


def main() -> None:
    lines = []
    panda = ftsmc.load_robot("panda")
    params = tomllib.loads((ROOT / "tests" / "data" / "tuned" / "panda_anfnfsmc.toml").read_text())["params"]
    square = Cartesian(points=[[0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0], [0, 0, 0]], relative=True, speed=0.1)
    res = ftsmc.simulate(panda, ftsmc.ANFNFSMC(panda, **params), square, panda.home(), T=6.0, dt=1e-3)
    fe = frame_errors(res, panda)
    P, Pd = positions(panda, res.q), positions(panda, res.qd)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(Pd[:, 0], Pd[:, 1], lw=3, alpha=0.4, label="desired (IK of the path)")
    ax[0].plot(P[:, 0], P[:, 1], lw=1, label="actual")
    ax[0].set_xlabel("x [m]")
    ax[0].set_ylabel("y [m]")
    ax[0].set_aspect("equal")
    ax[0].legend(fontsize=8)
    ax[1].semilogy(fe["t"], np.maximum(fe["position"], 1e-12), label="position [m]")
    ax[1].semilogy(fe["t"], np.maximum(fe["orientation"], 1e-12), label="orientation [rad]")
    ax[1].set_xlabel("t [s]")
    ax[1].set_title("the hand's error from where the reference puts it", fontsize=9)
    ax[1].legend(fontsize=8)
    fig.suptitle("Panda: a 0.1 m square of panda_hand at 0.1 m/s, tuned ANFNFSMC gains", fontsize=10)
    fig.tight_layout()
    fig.savefig(HERE / "panda_square.png", dpi=90)
    plt.close(fig)
    kinds = sorted({w["kind"] for w in res.warnings}) or ["none"]
    lines.append(
        f"Panda square: the hand within {fe['position_max']:.2e} m of where the reference puts it (RMS "
        f"{fe['position_rms']:.2e}), its orientation within {fe['orientation_max']:.2e} rad; warnings: {', '.join(kinds)}."
    )
    ur5 = ftsmc.load_robot("ur5")
    home = ur5.home()
    pts = [home, home + [0.4, -0.3, 0.3, 0.4, -0.3, 0.3], home + [-0.3, 0.2, -0.2, -0.2, 0.3, -0.3]]
    wp = Waypoints([p.tolist() for p in pts])
    plan = wp.plan(ur5, home + 0.3)
    res = ftsmc.simulate(ur5, ftsmc.ANFNFSMC(ur5, adaptation="torque", switching_on="s"), wp, home + 0.3, T=2.5,
                         dt=1e-3)  # fmt: skip
    plot_result(res, HERE / "ur5_waypoints.png", title="UR5: three waypoints from a start 0.3 rad off")
    plt.close("all")
    passed = max(float(np.abs(res.q[int(round(tp / 1e-3))] - p).max()) for tp, p in zip(plan.passing_times(), pts))
    kinds = sorted({w["kind"] for w in res.warnings}) or ["none"]
    lines.append(
        f"UR5 waypoints: passed at t = {', '.join(f'{x:.3g}' for x in plan.passing_times())} s, each within "
        f"{passed:.2e} rad; final error {np.abs(res.e[-1]).max():.2e} rad; warnings: {', '.join(kinds)}."
    )
    replace_marked_section(ROOT / "docs" / "references.md", "figures", "\n\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
