"""The exported law against ``Controller.step``: per-call latency, the same law in the same run.

For ANFNFSMC on the Panda (the paper's adaptation, and ``adaptation = "torque"``, the tuned kind, which reads
the nominal mass matrix), rounds alternate between

- ``Controller.step`` from Python, 1e5 calls back to back, each timed with ``perf_counter_ns``;
- the exported library's ``ftsmc_law_step`` (states integrated inside, safety layer on), called by the C
  example ``ftsmc export`` ships, 1e5 calls timed each with ``clock_gettime`` in a process without Python;

and prints p50 / p99 / p99.9 / max per call in µs (medians over the rounds) and the ratios exported/step
(the issue's goal: p50 ≤ 0.8, p99.9 ≤ 0.5). These machines are shared and not real-time: the tail figures
measure this machine under its load, not a deadline. A third contender, in the same rounds, is the
machine's own floor: a C loop timing a fixed busy wait of about the exported step's median (no law, no
memory traffic), whose tail is what the machine's interrupts and scheduling add to any call of that length.

    python benchmarks/export.py [--rounds 3] [--calls 100000]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import ftsmc
from ftsmc.export import export

PCTS = (("p50", 0.5), ("p99", 0.99), ("p999", 0.999), ("max", 1.0))


def python_step(ctrl: ftsmc.Controller, calls: int) -> dict[str, float]:
    n = ctrl.nv
    y = np.concatenate(
        [np.full(n, 0.01), np.zeros(n), ctrl.initial_state(0.0, np.zeros(n), np.zeros(n), (np.zeros(n),) * 3)]
    )
    r = np.zeros((3, n))
    lat = np.empty(calls)
    step, clock = ctrl.step, time.perf_counter_ns
    for k in range(calls):
        t0 = clock()
        step(k * 1e-3, y, r)
        lat[k] = clock() - t0
    lat.sort()
    return {name: float(lat[int((calls - 1) * p)]) / 1e3 for name, p in PCTS}


FLOOR_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e9 + t.tv_nsec;
}
static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}
int main(int argc, char **argv) {
    int n = atoi(argv[1]), spin = atoi(argv[2]);
    double *lat = malloc(n * sizeof(double));
    volatile double s = 0;
    for (int k = 0; k < n; k++) {
        double t0 = now();
        for (int i = 0; i < spin; i++) s += i * 1e-9;
        lat[k] = (now() - t0) / 1e3;
    }
    qsort(lat, n, sizeof(double), cmp);
    printf("{\"p50\": %g, \"p99\": %g, \"p999\": %g, \"max\": %g}\n", lat[(n - 1) / 2],
           lat[(int)((n - 1) * 0.99)], lat[(int)((n - 1) * 0.999)], lat[n - 1]);
    return 0;
}
"""


def floor_step(exe: Path, calls: int, spin: int) -> dict[str, float]:
    return json.loads(
        subprocess.run([str(exe), str(calls), str(spin)], capture_output=True, text=True, check=True).stdout
    )


def c_step(exe: Path, model: Path, calls: int) -> dict[str, float]:
    out = subprocess.run([str(exe), str(model), str(calls)], capture_output=True, text=True, check=True).stdout
    return json.loads(out)["latency_us"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--calls", type=int, default=100_000)
    args = ap.parse_args()
    nominal = ftsmc.load_robot("panda", nominal=True)
    print("law (Panda)            contender          p50 [µs]  p99 [µs]  p99.9 [µs]  max [µs]")
    with tempfile.TemporaryDirectory() as tmp:
        floor = Path(tmp) / "floor"
        (Path(tmp) / "floor.c").write_text(FLOOR_C)
        subprocess.run(["cc", "-O2", str(Path(tmp) / "floor.c"), "-o", str(floor)], check=True)
        for label, params in (("ANFNFSMC (paper)", {}), ("ANFNFSMC (torque)", {"adaptation": "torque"})):
            folder = Path(tmp) / label.split()[1].strip("()")
            export("anfnfsmc", folder, arm="panda", params=params, checks=100)
            exe = Path(tmp) / f"example_{folder.name}"
            subprocess.run(
                ["cc", "-O2", str(folder / "example" / "example.c"), "-I", str(folder / "include"), "-L",
                 str(folder / "lib"), "-lftsmc_law", f"-Wl,-rpath,{folder / 'lib'}", "-lm", "-o", str(exe)],
                check=True,
            )  # fmt: skip
            ctrl = ftsmc.ANFNFSMC(nominal, **params)
            python_step(ctrl, 1000)  # compile and warm up
            rounds: dict[str, list[dict[str, float]]] = {
                "Controller.step": [],
                "exported step (C)": [],
                "machine floor (C)": [],
            }
            first = c_step(exe, folder / "model.txt", 10_000)["p50"]  # the busy wait sized to the step's median
            spin = max(1, int(600 * first / floor_step(floor, 10_000, 600)["p50"]))
            for _ in range(args.rounds):
                rounds["Controller.step"].append(python_step(ctrl, args.calls))
                rounds["exported step (C)"].append(c_step(exe, folder / "model.txt", args.calls))
                rounds["machine floor (C)"].append(floor_step(floor, args.calls, spin))
            med = {who: {k: statistics.median(r[k] for r in rs) for k, _ in PCTS} for who, rs in rounds.items()}
            for who, m in med.items():
                print(f"{label:<22} {who:<18} {m['p50']:>8.2f}  {m['p99']:>8.2f}  {m['p999']:>10.2f}  {m['max']:>8.1f}")
            a, b = med["exported step (C)"], med["Controller.step"]
            print(
                f"{label:<22} {'ratio exported/step':<18} {a['p50'] / b['p50']:>8.2f}  {a['p99'] / b['p99']:>8.2f}  "
                f"{a['p999'] / b['p999']:>10.2f}  {a['max'] / b['max']:>8.2f}"
            )


if __name__ == "__main__":
    main()
