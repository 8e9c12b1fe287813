"""Sweeps at scale, on this machine's local pool of 2 workers:

1. client peak memory for an N-run grid (default 10^5) of short two-link runs, written to a folder
   (``results.jsonl`` + ``table.parquet``): the client's peak RSS (``ru_maxrss`` of this process,
   workers not counted) against its RSS just before the sweep;
2. how long after ``sweep()`` is called the first task of a 10^6-point grid is submitted (the
   default local pool, warm-up included; stopped at that first submission).

    python benchmarks/sweep_scale.py [N]
"""

import resource
import sys
import tempfile
import time

import numpy as np

import ftsmc._pool as pool
from ftsmc import Scenario
from ftsmc.sweep import Grid, sweep


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) for line in fh if line.startswith("VmRSS:")) / 1024


n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
base = Scenario(q0=(2.0, 0.5), T=0.01, dt=1e-3, name="s")


class _Stop(BaseException):
    pass


class FirstSubmit(pool.ProcessPoolExecutor):
    def submit(self, fn, *args, **kw):
        raise _Stop(time.perf_counter())


# 2. the first task of a 10^6-point grid (done first: it leaves nothing behind that grows the peak)
huge = Grid(base, {"params.alpha2": list(np.linspace(1.0, 9.0, 1000)), "seed": list(range(1000))})
real = pool.ProcessPoolExecutor
pool.ProcessPoolExecutor = FirstSubmit
try:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        try:
            sweep(huge, d, workers=2, progress=False)
        except _Stop as stop:
            first = stop.args[0] - t0
finally:
    pool.ProcessPoolExecutor = real
print(f"10^6-point grid ({len(huge):,} runs): first task submitted {first:.2f} s after sweep() was called")

# 1. client memory for n runs
grid = Grid(
    base, {"params.alpha2": list(np.linspace(1.0, 9.0, n // 20)), "q0": [[1.0 + 0.05 * i, 0.5] for i in range(20)]}
)
with tempfile.TemporaryDirectory() as d:
    before = rss_mb()
    t0 = time.perf_counter()
    table = sweep(grid, d, workers=2, progress=False)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(
    f"{len(table):,} runs ({len(table) - table.count('ok')} failed) in {wall:.0f} s: "
    f"client RSS {before:.0f} MB before, "
    f"peak {peak:.0f} MB ({(peak - before) * 1024 / len(table):.2f} kB per run above the start)"
)
