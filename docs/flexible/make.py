"""Regenerate docs/engines.md's flexible-joint section: the Panda's tuned ANFNFSMC (tests/data/tuned) on joints with
elastic transmissions of realistic stiffness, against the rigid arm, the law reading the link side (undamped and
damped transmissions) or the motor side; each run and measured here.

    python docs/flexible/make.py        # a few seconds
"""

from __future__ import annotations

import math
import os
import sys
import tomllib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("MPLBACKEND", "Agg")

import matplotlib.pyplot as plt  # noqa: E402

import ftsmc  # noqa: E402
from ftsmc._io import replace_marked_section  # noqa: E402

T, DT, LATE = 2.0, 2e-4, 0.5  # s: the run, its step, the window the late error is read over
ZETA = 0.05  # the damped transmissions' damping ratio D / (2 √(K B))


def main() -> None:
    panda = ftsmc.load_robot("panda")
    params = tomllib.loads((ROOT / "tests" / "data" / "tuned" / "panda_anfnfsmc.toml").read_text())["params"]
    goal = panda.within_limits(panda.home() + 0.3)
    ref = ftsmc.Quintic(start=panda.home(), goal=goal, duration=1.2)
    B = panda.armature

    def run(engine="pinocchio", flexible=None):
        law = ftsmc.ANFNFSMC(panda, **params)
        kw = dict(T=T, dt=DT, torque_limit="urdf", engine=engine)
        if flexible is not None:
            kw["flexible"] = flexible
        try:
            return ftsmc.simulate(panda, law, ref, panda.home() + 0.02, **kw)
        except ftsmc.SimulationDivergedError as exc:
            return exc

    cases = [("rigid (rotor inertia on the links)", run())]
    for K in (1e4, 1e5):
        damping = tuple(2 * ZETA * np.sqrt(K * B))
        cases += [
            (f"K = {K:.0e}, link side, undamped", run("flexible", {"joint_stiffness": K})),
            (f"K = {K:.0e}, link side, ζ = {ZETA}", run("flexible", {"joint_stiffness": K, "damping": damping})),
            (f"K = {K:.0e}, motor side, undamped", run("flexible", {"joint_stiffness": K, "measure": "motor"})),
        ]
    rows = [
        "| plant, the law reads | late max \\|e\\| [rad] | max twist \\|θ − q\\| [rad] | max \\|τ\\| [N·m] "
        "| warnings |",
        "|---|---|---|---|---|",
    ]
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for label, res in cases:
        if isinstance(res, ftsmc.SimulationDivergedError):
            rows.append(f"| {label} | diverged at t = {res.t:.3g} s | — | — | — |")
            continue
        late = res.t >= T - LATE
        twist = "—" if res.motor_q is None else f"{np.max(np.abs(res.motor_q - res.q)):.2e}"
        kinds = sorted({w["kind"] for w in res.warnings})
        rows.append(
            f"| {label} | {np.max(np.abs(res.e[late])):.2e} | {twist} | {np.max(np.abs(res.tau)):.3g} | "
            f"{', '.join(kinds) or 'none'} |"
        )
        ax.semilogy(res.t, np.max(np.abs(res.e), axis=1) + 1e-12, lw=1, label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max over joints |q − q_d| [rad]")
    ax.set_title("Panda, tuned ANFNFSMC: rigid against elastic joints")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(HERE / "panda.png", dpi=110)
    omega = math.sqrt(1e5 / B[0])
    body = "\n".join(
        [
            "![The Panda's tracking error, rigid and on elastic joints](flexible/panda.png)",
            "",
            *rows,
            "",
            f"The Panda's tuned gains ({T:g} s, dt = {DT:g} s, a 0.3 rad quintic from 0.02 rad off, URDF effort "
            f"limits; rotor inertia {B[0]:g} kg·m² a joint on the motor side; at K = 1e5 the transmissions ring at "
            f"about {omega:.3g} rad/s). Late error: the last {LATE:g} s. Regenerate with "
            "`python docs/flexible/make.py`.",
        ]
    )
    replace_marked_section(ROOT / "docs" / "engines.md", "flexible", body)
    print(body)


if __name__ == "__main__":
    main()
