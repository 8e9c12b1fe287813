"""The two plants side by side: ftsmc's (Pinocchio's ABA in the compiled loop) and MuJoCo's (``mj_step``).

For each arm (UR5, Panda, xArm7 as ftsmc names them: rotor inertia, URDF damping and friction) and each
mode (the law in every RK4 stage; sampled at 500 Hz with the torque held), the same scenario (ANFNFSMC,
adaptation rate 10, a 0.2 rad quintic from 0.05 rad off, 1 s at dt = 1 ms) runs on both engines in
alternation, round after round; prints the largest difference of the joint angles and the cost per step
of each (medians over the rounds) and their ratio, then MuJoCo's own frictionloss against ftsmc's
smoothed Coulomb friction on the xArm7 (the two friction models compared, not matched).

    python benchmarks/engines.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import ftsmc


def run(name: str, engine: str, T: float = 1.0, dt: float = 1e-3, **kw):
    plant, nominal = ftsmc.load_robot(name), ftsmc.load_robot(name, nominal=True)
    ref = ftsmc.Quintic(start=plant.home(), goal=plant.within_limits(plant.home() + 0.2), duration=0.6 * T)
    ctrl = ftsmc.ANFNFSMC(nominal, adaptation_rate=10.0)
    t = time.perf_counter()
    res = ftsmc.simulate(plant, ctrl, ref, q0=plant.home() + 0.05, T=T, dt=dt, engine=engine, **kw)
    return res, (time.perf_counter() - t) / round(T / dt) * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    print("arm     mode        max|Δq| [rad]   ftsmc [µs/step]  mujoco [µs/step]  mujoco/ftsmc")
    for name in ("ur5", "panda", "xarm7"):
        for mode, kw in (("continuous", {}), ("sampled", {"control_period": 2e-3})):
            run(name, "pinocchio", **kw)  # compile and warm up
            run(name, "mujoco", **kw)
            cost = {"pinocchio": [], "mujoco": []}
            ratios = []
            for _ in range(args.rounds):
                a, ca = run(name, "pinocchio", **kw)
                b, cb = run(name, "mujoco", **kw)
                cost["pinocchio"].append(ca)
                cost["mujoco"].append(cb)
                ratios.append(cb / ca)
            dq = float(np.abs(a.q - b.q).max())
            print(
                f"{name:<7} {mode:<11} {dq:13.3g}   {statistics.median(cost['pinocchio']):14.1f}  "
                f"{statistics.median(cost['mujoco']):16.1f}  {statistics.median(ratios):12.2f}"
            )
    a, _ = run("xarm7", "pinocchio", T=3.0)
    b, _ = run("xarm7", "mujoco", T=3.0, mujoco={"frictionloss": True})
    late = a.t >= 1.5
    rms = lambda r: float(np.sqrt(np.mean(r.e[late] ** 2)))  # noqa: E731
    print(
        f"xarm7, 3 s: smoothed Coulomb (ftsmc, both engines) late RMS error {rms(a):.3g} rad; MuJoCo's frictionloss "
        f"{rms(b):.3g} rad; max|Δq| between the two friction models {np.abs(a.q - b.q).max():.3g} rad"
    )


if __name__ == "__main__":
    main()
