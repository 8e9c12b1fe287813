"""A plain Python law through ftsmc.simulate against a minimal hand-written RK4 loop making the same
law calls and the same plant ABA calls (UR5, PD + gravity, 1 s at dt 1e-3), alternated, medians
(and minima) of the rounds, the ratio (target: ftsmc <= 0.6 x the hand-written loop) and how far the final
states are apart (target: <= 1e-9).

    python benchmarks/python_law.py [--rounds 7]
"""

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

import ftsmc

parser = argparse.ArgumentParser()
parser.add_argument("--rounds", type=int, default=7)
args = parser.parse_args()

robot = ftsmc.load_robot("ur5")
model, data = robot.model, robot.model.createData()
nominal_data = robot.model.createData()
nv = robot.nv
KP, KD = 100.0, 20.0
q0 = np.full(nv, 0.3)
ref = ftsmc.Constant(np.zeros(nv))
T, dt = 1.0, 1e-3


def law(t, q, dq, r):
    qd, dqd, _ = r
    return KP * (qd - q) + KD * (dqd - dq) + pin.computeGeneralizedGravity(model, nominal_data, q)


def by_hand():
    """RK4 over [q, q̇] with the law in every stage, what a user would write alone."""
    q, v = q0.copy(), np.zeros(nv)
    n = int(round(T / dt))

    def f(t, q, v):
        tau = law(t, q, v, ref(t))
        return v, pin.aba(model, data, q, v, tau).copy()

    for k in range(n):
        t = k * dt
        k1q, k1v = f(t, q, v)
        k2q, k2v = f(t + dt / 2, q + dt / 2 * k1q, v + dt / 2 * k1v)
        k3q, k3v = f(t + dt / 2, q + dt / 2 * k2q, v + dt / 2 * k2v)
        k4q, k4v = f(t + dt, q + dt * k3q, v + dt * k3v)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, v


def through_ftsmc():
    res = ftsmc.simulate(robot, law, ref, q0, T=T, dt=dt, log_every=1000)
    return res.q[-1], res.dq[-1]


through_ftsmc(), by_hand()  # warm up
times = {"ftsmc": [], "by hand": []}
for i in range(args.rounds):
    for name, f in (("ftsmc", through_ftsmc), ("by hand", by_hand)):
        t0 = time.perf_counter()
        out = f()
        times[name].append(time.perf_counter() - t0)
        if name == "ftsmc":
            mine = out
        else:
            theirs = out
    print(f"round {i + 1}: ftsmc {times['ftsmc'][-1]:.3f} s, by hand {times['by hand'][-1]:.3f} s")
med = {k: statistics.median(v) for k, v in times.items()}
best = {k: min(v) for k, v in times.items()}
gap = max(np.max(np.abs(mine[0] - theirs[0])), np.max(np.abs(mine[1] - theirs[1])))
print(
    f"median: ftsmc {med['ftsmc']:.3f} s, by hand {med['by hand']:.3f} s; "
    f"ratio {med['ftsmc'] / med['by hand']:.2f} (target <= 0.6); best of each: ratio "
    f"{best['ftsmc'] / best['by hand']:.2f}; final states apart by {gap:.2e} (target <= 1e-9)"
)
