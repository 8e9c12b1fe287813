"""References within the arm's limits: how well the planned motions are followed, and how long planning takes.

- A 0.1 m square of the Panda's and the UR5's end effector at 0.1 m/s (the Panda from its home pose under
  its tuned gains, tests/data/tuned/panda_anfnfsmc.toml; the UR5 from a bent pose under ANFNFSMC (torque,
  on s)): the frame's largest distance from the square over the run, its distance from the start at the
  end, the orientation's largest drift, and the run's warnings.
- Three joint waypoints from a start 0.3 rad off, on both arms: each waypoint's passing error, the final
  error, the warnings.
- Planning a 10 s Cartesian path at 1 kHz (a 0.25 × 0.2 m rectangle in the Panda's vertical plane at
  0.1 m/s): the plan's time, the best of three.

    python benchmarks/references.py
"""

from __future__ import annotations

import time
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin

import ftsmc
from ftsmc.references import Cartesian, Waypoints

ROOT = Path(__file__).resolve().parents[1]
UR5_BENT = np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])


def arm(name: str):
    robot = ftsmc.load_robot(name)
    if name == "panda":
        params = tomllib.loads((ROOT / "tests" / "data" / "tuned" / "panda_anfnfsmc.toml").read_text())["params"]
        return robot, ftsmc.ANFNFSMC(robot, **params), robot.home()
    return robot, ftsmc.ANFNFSMC(robot, adaptation="torque", switching_on="s"), UR5_BENT


def pose(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.configuration(q))
    return data.oMf[robot.end_effector_id].copy()


def square(name: str) -> str:
    robot, law, q0 = arm(name)
    ref = Cartesian(points=[[0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0], [0, 0, 0]], relative=True, speed=0.1)
    plan = ref.plan(robot, q0)
    res = ftsmc.simulate(robot, law, ref, q0, T=float(np.ceil(plan.end + 0.5)), dt=1e-3)
    start = pose(robot, q0)
    corners = start.translation + np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0], [0, 0, 0]])

    def dist(p):
        out = []
        for a, b in zip(corners[:-1], corners[1:]):
            u = b - a
            s = np.clip(np.dot(p - a, u) / np.dot(u, u), 0.0, 1.0)
            out.append(np.linalg.norm(a + s * u - p))
        return min(out)

    path = max(dist(pose(robot, q).translation) for q in res.q)
    end = np.linalg.norm(pose(robot, res.q[-1]).translation - start.translation)
    ori = max(np.linalg.norm(pin.log3(start.rotation.T @ pose(robot, q).rotation)) for q in res.q)
    kinds = sorted({w["kind"] for w in res.warnings}) or ["none"]
    return (
        f"| {name} square 0.1 m at 0.1 m/s | {path:.2e} m | {end:.2e} m | {ori:.2e} rad | {', '.join(kinds)} | "
        f"{plan.end:.3g} s |"
    )


def waypoints(name: str) -> str:
    robot, law, _ = arm(name)
    home = robot.home()
    n = robot.nv
    steps = [np.resize([0.4, -0.3, 0.3], n), np.resize([-0.3, 0.2, -0.2], n)]
    pts = [home, home + steps[0], home + steps[1]]
    ref = Waypoints([p.tolist() for p in pts])
    q0 = home + 0.3
    plan = ref.plan(robot, q0)
    res = ftsmc.simulate(robot, law, ref, q0, T=float(np.ceil(plan.end + 0.5)), dt=1e-3)
    passed = max(float(np.abs(res.q[int(round(tp / 1e-3))] - p).max()) for tp, p in zip(plan.passing_times(), pts))
    kinds = sorted({w["kind"] for w in res.warnings}) or ["none"]
    return (
        f"| {name} 3 waypoints from 0.3 rad off | {passed:.2e} rad | {np.abs(res.e[-1]).max():.2e} rad | "
        f"{', '.join(kinds)} | {plan.end:.3g} s |"
    )


def planning_time() -> str:
    robot = ftsmc.load_robot("panda")
    ref = Cartesian(points=[[0, 0, -0.25], [0, 0.2, -0.25], [0, 0.2, 0], [0, 0, 0]], relative=True, speed=0.1)
    best, plan = np.inf, None
    for _ in range(3):
        t0 = time.perf_counter()
        plan = ref.plan(robot, robot.home())
        best = min(best, time.perf_counter() - t0)
    assert plan is not None
    return (
        f"planning the Panda's {plan.end:.3g} s Cartesian path at 1 kHz ({plan.t.size} IK solves): {best:.3f} s "
        "(best of 3)"
    )


def main() -> None:
    print(
        "| path | largest distance from the path | distance from the start at the end | orientation drift | "
        "warnings | duration |"
    )
    print("|---|---|---|---|---|---|")
    for name in ("panda", "ur5"):
        print(square(name))
    print()
    print("| waypoints | largest passing error | final error | warnings | duration |")
    print("|---|---|---|---|---|")
    for name in ("panda", "ur5"):
        print(waypoints(name))
    print()
    print(planning_time())


if __name__ == "__main__":
    main()
