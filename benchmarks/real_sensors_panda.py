"""Issue 24's second bar: the Panda read through 14-bit encoders, its velocities estimated, its motors
lagging at 50 Hz, with gains from ``ftsmc tune``, beside the full-state law (measured q̇, no motor
lag) with gains from ``ftsmc tune`` on the same cases. Per case: late RMS error over the second half
[rad], the worst joint's torque variation [N·m/s] and share of torque power above 50 Hz over the
second half (the chattering measures of ``Result.metrics()``), the largest |τ|/effort limit there.

    ftsmc tune --arm panda --controller anfnfsmc --cases-file examples/tune/panda_real_sensors_difference.toml \
        --space sensing.cutoff=5:400 --out REAL
    ftsmc tune --arm panda --controller anfnfsmc --out FULL
    python benchmarks/real_sensors_panda.py REAL/best.toml FULL/best.toml
"""

import argparse
import tomllib

import numpy as np

from ftsmc.compare import scenarios
from ftsmc.metrics import late_start

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("real", help="best.toml of the tune with real sensors and motors")
ap.add_argument("full", help="best.toml of the full-state tune")
ap.add_argument("--cases-file", default="examples/tune/panda_real_sensors_difference.toml")
args = ap.parse_args()
with open(args.real, "rb") as f:
    real = tomllib.load(f)
with open(args.full, "rb") as f:
    full = tomllib.load(f)
with open(args.cases_file, "rb") as f:
    cases = tomllib.load(f)
custom = {**cases.get("cases", {}), **cases.get("heldout", {})}
for name, changes in custom.items():  # the tuned estimator's parameters on top of the case's
    if "sensing" in real:
        changes["sensing"] = {**changes.get("sensing", {}), **real["sensing"]}
PAIRS = [
    ("nominal", "nominal, real sensors"),
    ("mass +15 %, 1 kg payload", "mass +15 %, 1 kg payload, real sensors"),
    ("paper's d(t)", "paper's d(t), real sensors"),
    ("mass +25 %, 2 kg payload", "mass +25 %, 2 kg payload, real sensors"),
    ("random 3 %, 5 Hz", "random 3 %, 5 Hz, real sensors"),
]


def row(case, params, label):
    s = scenarios(["panda"], [case], {label: ("anfnfsmc", params)}, T=3.0, dt=5e-4, custom=custom)[0]
    r = s.run()
    k = late_start(r.t)
    m = r.metrics()
    rms = float(np.sqrt((r.e[k:] ** 2).mean()))
    effort = np.asarray(r.meta["limits"]["effort"], dtype=float)
    ratio = float((np.abs(r.tau[k:]) / effort).max())
    hf = m.worst_torque_hf_share
    return f"{rms:.3g} | {max(m.torque_variation):.3g} | {hf:.3g} | {ratio:.3f}"


print(
    "| case | full state: late RMS | variation | share > 50 Hz | |τ|/limit "
    "| real sensors: late RMS | variation | share > 50 Hz | |τ|/limit |"
)
print("|---|---|---|---|---|---|---|---|---|")
for full_case, real_case in PAIRS:
    print(f"| {full_case} | {row(full_case, full['params'], 'full')} | {row(real_case, real['params'], 'real')} |")
