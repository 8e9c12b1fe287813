"""Tuned gains on a MuJoCo Menagerie model: the same law, cases and gains on ftsmc's plant, on MuJoCo's plant
built from ftsmc's robot, and on the Menagerie MJCF (its own damping, armature and joint limits; its position
servos replaced by torque motors with their force ranges), late RMS error per case.

    python benchmarks/menagerie.py --mjcf mujoco_menagerie/franka_emika_panda/panda.xml --arm panda \\
        --gains results/tune-fair/panda/anfnfsmc-torque-on-s/best.toml

The Menagerie repository (google-deepmind/mujoco_menagerie) is not shipped with ftsmc; give its file.
"""

from __future__ import annotations

import argparse

import numpy as np

from ftsmc import compare as cmp
from ftsmc.scenarios import load_params_file


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mjcf", required=True)
    ap.add_argument("--arm", default="panda")
    ap.add_argument("--gains", required=True, help="a best.toml of ftsmc tune")
    ap.add_argument("--T", type=float, default=3.0)
    ap.add_argument("--dt", type=float, default=5e-4)
    args = ap.parse_args()
    kind, params = load_params_file(args.gains)
    cases = [c for c in cmp.CASES]
    scns = cmp.scenarios([args.arm], cases, {"tuned": (kind or "anfnfsmc", params)}, T=args.T, dt=args.dt)
    plants = {
        "ftsmc": {},
        "MuJoCo (robot)": {"engine": "mujoco"},
        "MuJoCo (MJCF)": {"engine": "mujoco", "mujoco": {"mjcf": args.mjcf}},
    }
    print("| case | " + " | ".join(plants) + " |")
    print("|---" * (len(plants) + 1) + "|")
    for s in scns:
        cells = []
        for changes in plants.values():
            try:
                r = s.replace(**changes).run()
                late = r.t >= r.t[-1] / 2
                cells.append(f"{float(np.sqrt(np.mean(r.e[late] ** 2))):.2e}")
            except Exception as exc:  # a run that diverged is a figure too
                cells.append(f"× ({type(exc).__name__})")
        print(f"| {s.name.split(' | ')[1]} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
