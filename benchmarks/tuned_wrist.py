"""A tuned ANFNFSMC's gains on one arm with other boundary layers, adaptation and steps, per joint.

Reads a tune's ``best.toml`` (``ftsmc tune --arm ARM --controller anfnfsmc --out DIR``), then runs
compare's cases (its reference, 3 s, the URDF's effort limits) with those gains and, one change at a
time, another boundary layer, another start and rate of the adaptive bound, and another RK4 step.
Prints per run the late RMS error (second half) of every joint [rad], the worst joint's torque
variation over the second half [N·m/s], the largest |τ|/effort limit over the second half, and each
joint's bound ρ_i at the end as the law applies it (``adaptation = "torque"``: â0_i + â1_i‖q‖ +
â2_i‖q̇‖², capped at torque_cap × the joint's effort limit) [N·m]. docs/tune.md's xArm7 paragraph
quotes it:

    python benchmarks/tuned_wrist.py DIR/best.toml --arm xarm7
"""

import argparse
import tomllib

import numpy as np

from ftsmc.compare import scenarios
from ftsmc.metrics import late_start

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("best", help="a tune's best.toml")
ap.add_argument("--arm", default="xarm7")
ap.add_argument("--cases", default="paper's d(t);mass +15 %, 1 kg payload")
args = ap.parse_args()
with open(args.best, "rb") as f:
    best = tomllib.load(f)["params"]
CHANGES = [
    ("tuned", {}, 5e-4),
    ("boundary_layer 0.05", {"boundary_layer": 0.05}, 5e-4),
    ("boundary_layer 0.01", {"boundary_layer": 0.01}, 5e-4),
    ("a0_init 10, boundary_layer 0.05", {"a0_init": 10.0, "boundary_layer": 0.05}, 5e-4),
    (
        "a0_init 2, rate 100, boundary_layer 0.05",
        {"a0_init": 2.0, "adaptation_rate": 100.0, "boundary_layer": 0.05},
        5e-4,
    ),
    (
        "a0_init 10, rate 100, boundary_layer 0.01",
        {"a0_init": 10.0, "adaptation_rate": 100.0, "boundary_layer": 0.01},
        5e-4,
    ),
    ("tuned, dt 1e-4", {}, 1e-4),
    ("boundary_layer 0.05, dt 1e-4", {"boundary_layer": 0.05}, 1e-4),
]
np.set_printoptions(precision=3, linewidth=200)
for case in args.cases.split(";"):
    print(f"# {args.arm}, {case}")
    for label, change, dt in CHANGES:
        s = scenarios([args.arm], [case], {label: ("anfnfsmc", {**best, **change})}, T=3.0, dt=dt)[0]
        r = s.run()
        k = late_start(r.t)
        rms = np.sqrt((r.e[k:] ** 2).mean(axis=0))
        tv = np.abs(np.diff(r.tau[k:], axis=0)).sum(axis=0) / (r.t[-1] - r.t[k])
        effort = np.asarray(r.meta["limits"]["effort"], dtype=float)
        ratio = float((np.abs(r.tau[k:]) / effort).max())
        p = {**best, **change}
        a = r.xc[-1, : 3 * r.q.shape[1]]  # the bounds (an integral, integral_rate > 0, follows them)
        rho = a[0::3] + a[1::3] * np.linalg.norm(r.q[-1]) + a[2::3] * float(r.dq[-1] @ r.dq[-1])
        rho = np.minimum(rho, p.get("torque_cap", 1.0) * effort)
        print(f"{label:<44} late RMS {rms}  worst variation {tv.max():.3g}  |τ|/limit {ratio:.3f}  ρ end {rho}")
