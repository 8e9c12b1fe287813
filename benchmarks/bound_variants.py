"""Issue 24's bound variants of the ANFNFSMC's adaptive law on one arm, compare's cases and gains.

compare's reference (a 0.4 Hz sinusoid of 0.2 rad about the home pose, 0.05 rad off at the start,
the URDF's effort limits), its gain rule (adaptation rate 10) and its cases; the paper's adaptive
law against its variants (not in the paper): without the ‖q̇‖² term, with the switching gain capped,
and a per-joint bound in N·m capped at each motor (adaptation = "torque"), without and with a
per-joint boundary layer. Prints the late RMS error [rad] (second half) per case and variant, and
the worst joint's torque variation [N·m/s] over the second half.

    python benchmarks/bound_variants.py              # Panda
    python benchmarks/bound_variants.py --arm xarm7
"""

import argparse

import numpy as np

from ftsmc.compare import CASES, SENSING_CASES, scenarios

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--arm", default="panda")
args = ap.parse_args()
VARIANTS = {
    "paper": {},
    'velocity_term = "off"': {"velocity_term": "off"},
    "bound_cap = 200": {"bound_cap": 200.0},
    'adaptation = "torque"': {"adaptation": "torque"},
    '"torque", boundary_layer = 0.01': {"adaptation": "torque", "boundary_layer": 0.01},
}
gains = {k: ("anfnfsmc", {"adaptation_rate": 10.0, **v}) for k, v in VARIANTS.items()}
cases = list(CASES + SENSING_CASES)
rms: dict[str, dict[str, str]] = {}
tv: dict[str, dict[str, str]] = {}
for s in scenarios([args.arm], cases, gains):
    _, case, label = s.name.split(" | ")
    try:
        r = s.run()
        late = r.t >= r.t[0] + 0.5 * (r.t[-1] - r.t[0])
        e = float(np.sqrt(np.mean(r.e[late] ** 2)))
        rms.setdefault(case, {})[label] = "flails" if e > 1.0 else f"{e:.2e}"
        tv.setdefault(case, {})[label] = f"{max(r.metrics().torque_variation):.3g}"
    except Exception as exc:  # noqa: BLE001 - a failed run is a cell of the table
        rms.setdefault(case, {})[label] = f"× {type(exc).__name__}"
        tv.setdefault(case, {})[label] = "×"
for title, table in (("late RMS error [rad]", rms), ("worst joint's torque variation, second half [N·m/s]", tv)):
    print(f"\n{args.arm}, {title}\n")
    print("| case | " + " | ".join(VARIANTS) + " |")
    print("|---" * (len(VARIANTS) + 1) + "|")
    for case in cases:
        print(f"| {case} | " + " | ".join(table[case][v] for v in VARIANTS) + " |")
