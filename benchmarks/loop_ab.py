"""The closed loop's step against the C++ floor in two installations of ftsmc, alternated round after
round on one machine (e.g. this tree against an older commit installed in another venv), so that a
change of the loop is measured apart from the machine's state. Per round and installation, in a fresh
interpreter: µs per RK4 step (ANFNFSMC and computed torque, two-link and UR5, 20,000 steps, median of
3) and the C++ floor ``4 (rnea + aba)``; then the medians and the step / floor ratios.

    python benchmarks/loop_ab.py OLD_PYTHON NEW_PYTHON [--rounds 4]

e.g. ``git worktree add /tmp/old 048ef50 && python -m venv /tmp/oldvenv && /tmp/oldvenv/bin/pip install -e /tmp/old``
then ``python benchmarks/loop_ab.py /tmp/oldvenv/bin/python python``.
"""

import argparse
import json
import statistics
import subprocess

STEP = r"""
import json
import ftsmc
from ftsmc import bench
out = {}
for name in ("two_link", "ur5"):
    robot = ftsmc.paper_two_link(True) if name == "two_link" else ftsmc.load_robot(name)
    for kind in ("anfnfsmc", "computed_torque"):
        bench.rk4_step(robot, 10, 1, kind=kind)
        out[f"{name}/{kind}"] = bench.rk4_step(robot, 20000, 3, kind=kind)
    out[f"{name}/floor"] = bench.compiled_floor(robot, 20000)
print(json.dumps(out))
"""

ap = argparse.ArgumentParser()
ap.add_argument("old")
ap.add_argument("new")
ap.add_argument("--rounds", type=int, default=4)
args = ap.parse_args()
envs = {"old": args.old, "new": args.new}
rows: dict[str, list[dict[str, float]]] = {k: [] for k in envs}
for r in range(args.rounds):
    for k, py in envs.items():
        p = subprocess.run([py, "-c", STEP], capture_output=True, text=True, check=True, cwd="/")
        rows[k].append(json.loads(p.stdout.strip().splitlines()[-1]))
        print(r + 1, k, {x: round(v, 2) for x, v in rows[k][-1].items()}, flush=True)
for k in envs:
    med = {x: statistics.median(d[x] for d in rows[k]) for x in rows[k][0]}
    law = {n: round(med[f"{n}/anfnfsmc"] / med[f"{n}/floor"], 2) for n in ("two_link", "ur5")}
    ct = {n: round(med[f"{n}/computed_torque"] / med[f"{n}/floor"], 2) for n in ("two_link", "ur5")}
    print(f"{k}: ANFNFSMC step / C++ floor {law}; computed-torque step / C++ floor {ct}")
