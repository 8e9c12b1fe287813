"""ns per call of each built-in law's compiled kernel on the two-link arm, called from a numba loop
(no Python in between; the state varies a little each call), best of 7 timings of 300,000 calls.

    python benchmarks/kernel_call.py
"""

import time

import numba
import numpy as np

import ftsmc
from ftsmc.controllers._jit import materialize

nominal = ftsmc.paper_two_link()
r = np.array([[1.0, 0.5], [0.1, 0.1], [0.0, 0.0]])
for kind in ("anfnfsmc", "nfnfsmc", "controller1", "controller2", "controller3", "computed_torque"):
    ctrl = ftsmc.make_controller(kind, nominal)
    kernel = materialize(type(ctrl).kernel)

    @numba.njit
    def calls(n, y, r, p, m, out, kernel=kernel):
        acc = 0.0
        for i in range(n):
            y[1] = -0.4 + 1e-7 * (i % 1000)
            kernel(0.1, y, r, p, m, out)
            acc += out[0] + out[1]
        return acc

    y = np.concatenate([[1.2, -0.4, 0.1, 0.2], np.zeros(ctrl.n_states)])
    m = np.zeros(ctrl.n_terms)
    ctrl.model_terms_into(y[:2], y[2:4], m)
    out = np.empty(len(y))
    calls(10, y, r, ctrl._p, m, out)
    best = min(
        (lambda t: (calls(300_000, y, r, ctrl._p, m, out), time.perf_counter() - t)[1])(time.perf_counter())
        for _ in range(7)
    )
    print(f"{kind:16s} {best / 300_000 * 1e9:7.1f} ns per call")
