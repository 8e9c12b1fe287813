"""Experiment 5.4 (ANFNFSMC, P1 gains, two-link arm, D1, the paper's d(t), 6 s at dt = 1e-4: 60,000
RK4 steps, every step logged) three ways, interleaved round after round on one machine:

- ftsmc: ``ftsmc.simulate`` (the compiled loop, ftsmc._loop);
- C++: one hand-written C++ loop over Pinocchio with the law written in C++ (benchmarks/cpp/anfnfsmc_5_4.cpp,
  compiled here with g++ against the pin wheel's headers and library);
- Python: a minimal hand-written Python loop making the same Pinocchio calls (per RK4 stage one nominal
  ``pin.rnea`` and one plant ``pin.aba``) and calling the law's numba kernel.

Prints each round's seconds, the medians and the ratios (targets: ftsmc ≤ 1.5 × C++, ≤ 0.25 × Python),
and how far the three final states are apart. ``--exact`` then runs the Python loop once more with the
reference and d(t) sampled by numpy as ftsmc samples them and ``aba`` in the world convention (ftsmc's),
and says whether its final state is bitwise ftsmc's.

Usage: python benchmarks/paper_5_4_contenders.py [ROUNDS] [--exact]
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import ftsmc

HERE = Path(__file__).resolve().parent
T, DT, Q0 = 6.0, 1e-4, [2.0, 0.5]
STEPS = int(round(T / DT))


def build_contender(out_dir: Path) -> Path:
    """Compile the C++ contender (once per source: the binary is named by the source's mtime)."""
    src = HERE / "cpp" / "anfnfsmc_5_4.cpp"
    exe = out_dir / f"anfnfsmc_5_4_{int(src.stat().st_mtime)}"
    if exe.exists():
        return exe
    prefix = Path(pin.__file__).parents[4]
    cmd = [
        "g++",
        "-O3",
        "-DNDEBUG",
        "-std=c++17",
        "-ffp-contract=off",
        "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
        "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
        "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
        "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
        "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
        "-isystem",
        str(prefix / "include"),
        "-isystem",
        str(prefix / "include" / "eigen3"),
        str(src),
        "-o",
        str(exe),
        f"-L{prefix / 'lib'}",
        f"-Wl,-rpath,{prefix / 'lib'}",
        "-lpinocchio_default",
        "-lboost_serialization",
    ]
    t = time.perf_counter()
    subprocess.run(cmd, check=True)
    print(f"compiled the C++ contender in {time.perf_counter() - t:.0f} s", flush=True)
    return exe


def python_loop(plant, nominal, ctrl):
    """The minimal Python loop: the same Pinocchio calls as ftsmc's loop, the same kernel."""
    ref, dist = ftsmc.PaperExponential(1.25), ftsmc.PaperDisturbance()
    kernel, p = type(ctrl).kernel, ctrl._p
    pm, pd, nm, nd = plant.model, plant.data, nominal.model, nominal.data
    m = np.zeros(0)
    y = np.array(Q0 + [0.0, 0.0, 0.0, 0.0, 0.0])
    out = np.zeros(7)
    log = np.empty((STEPS + 1, 11))

    def f(t, yy):
        r = np.array(ref(t))
        kernel(t, yy, r, p, m, out)
        tau = pin.rnea(nm, nd, yy[:2], yy[2:4], out[:2])
        acc = pin.aba(pm, pd, yy[:2], yy[2:4], tau + dist(t, yy[:2], yy[2:4]))
        return np.concatenate([yy[2:4], acc, out[4:]]), tau

    for k in range(STEPS + 1):
        t = k * DT
        k1, tau = f(t, y)
        log[k, :7], log[k, 7:9], log[k, 9:] = y, out[2:4], tau
        if k == STEPS:
            break
        k2, _ = f(t + 0.5 * DT, y + 0.5 * DT * k1)
        k3, _ = f(t + 0.5 * DT, y + 0.5 * DT * k2)
        k4, _ = f((k + 1) * DT, y + DT * k3)
        y = y + DT / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y


def python_loop_exact(plant, nominal, ctrl):
    """The Python loop with ftsmc's sampling (numpy over all step starts and midpoints) and ABA convention."""
    ref, dist = ftsmc.PaperExponential(1.25), ftsmc.PaperDisturbance()
    kernel, p = type(ctrl).kernel, ctrl._p
    pm, pd, nm, nd = plant.model, plant.data, nominal.model, nominal.data
    m, out = np.zeros(0), np.zeros(7)
    y = np.array(Q0 + [0.0, 0.0, 0.0, 0.0, 0.0])
    tk = np.arange(STEPS + 1) * DT
    th = tk[:-1] + 0.5 * DT
    Rk, Rh, Dk, Dh = ref.sample(tk), ref.sample(th), dist.sample(tk, 2), dist.sample(th, 2)

    def f(t, yy, r, d):
        kernel(t, yy, np.ascontiguousarray(r), p, m, out)
        tau = pin.rnea(nm, nd, yy[:2], yy[2:4], out[:2])
        return np.concatenate([yy[2:4], pin.aba(pm, pd, yy[:2], yy[2:4], tau + d, pin.Convention.WORLD), out[4:]])

    for k in range(STEPS):
        t, h = float(tk[k]), float(th[k])
        k1 = f(t, y, Rk[k], Dk[k])
        k2 = f(h, y + 0.5 * DT * k1, Rh[k], Dh[k])
        k3 = f(h, y + 0.5 * DT * k2, Rh[k], Dh[k])
        k4 = f(float(tk[k + 1]), y + DT * k3, Rk[k + 1], Dk[k + 1])
        y = y + DT / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y


def main() -> int:
    args = [a for a in sys.argv[1:] if a != "--exact"]
    rounds = int(args[0]) if args else 5
    plant, nominal = ftsmc.paper_two_link(False), ftsmc.paper_two_link(True)
    ctrl = ftsmc.ANFNFSMC(nominal)
    cache = Path(os.environ.get("FTSMC_CACHE_DIR") or Path.home() / ".cache" / "ftsmc") / "bench"
    cache.mkdir(parents=True, exist_ok=True)
    exe = build_contender(cache)
    with tempfile.TemporaryDirectory() as d:
        pf, nf = Path(d) / "plant.txt", Path(d) / "nominal.txt"
        plant.model.saveToText(str(pf))
        nominal.model.saveToText(str(nf))
        ftsmc.simulate(plant, ctrl, ftsmc.PaperExponential(1.25), Q0, T=1e-3, dt=DT)  # compile the kernel
        rows = {"ftsmc": [], "C++": [], "Python": []}
        finals = {}
        for i in range(rounds):
            t = time.perf_counter()
            res = ftsmc.simulate(plant, ctrl, ftsmc.PaperExponential(1.25), Q0, T=T, dt=DT, disturbance="paper")
            rows["ftsmc"].append(time.perf_counter() - t)
            finals["ftsmc"] = np.concatenate([res.q[-1], res.dq[-1], res.xc[-1]])
            p = subprocess.run(
                [str(exe), str(pf), str(nf), str(STEPS), repr(DT)], capture_output=True, text=True, check=True
            )
            vals = p.stdout.split()
            rows["C++"].append(float(vals[0]))
            finals["C++"] = np.array([float(v) for v in vals[1:]])
            t = time.perf_counter()
            finals["Python"] = python_loop(plant, nominal, ctrl)
            rows["Python"].append(time.perf_counter() - t)
            print(f"round {i + 1}: " + ", ".join(f"{k} {v[-1]:.3f} s" for k, v in rows.items()), flush=True)
    med = {k: statistics.median(v) for k, v in rows.items()}
    print("medians: " + ", ".join(f"{k} {v:.3f} s ({min(rows[k]):.3f}–{max(rows[k]):.3f})" for k, v in med.items()))
    print(
        f"ftsmc / C++ = {med['ftsmc'] / med['C++']:.2f} (target ≤ 1.5); "
        f"ftsmc / Python = {med['ftsmc'] / med['Python']:.3f} (target ≤ 0.25)"
    )
    for k in ("C++", "Python"):
        diff = float(np.max(np.abs(finals[k] - finals["ftsmc"])))
        print(f"final state, {k} vs ftsmc: max |difference| = {diff:.3g}" + (" (bitwise equal)" if diff == 0 else ""))
    if "--exact" in sys.argv[1:]:
        tk = np.arange(STEPS + 1) * DT
        libm = np.array([math.exp(-4.0 * t) for t in tk])
        print(
            f"exp(-4 t) at the {tk.size} step starts: numpy over the array and the C library (math.exp) "
            f"differ at {int(np.count_nonzero(np.exp(-4.0 * tk) != libm))}"
        )
        y = python_loop_exact(plant, nominal, ctrl)
        diff = float(np.max(np.abs(y - finals["ftsmc"])))
        print(
            f"final state, Python loop with ftsmc's sampling and ABA convention vs ftsmc: max |difference| = "
            f"{diff:.3g}" + (" (bitwise equal)" if np.array_equal(y, finals["ftsmc"]) else "")
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
