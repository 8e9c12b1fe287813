"""2,000 short two-link runs through ftsmc.sweep on a local pool of 2: runs per CPU-second."""
import resource, sys, tempfile, time
import numpy as np
from ftsmc import Scenario
from ftsmc.sweep import Grid, sweep
n = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
base = Scenario(q0=(2.0, 0.5), T=0.01, dt=1e-3, name="s")
grid = Grid(base, {"params.alpha2": list(np.linspace(1.0, 9.0, n // 20)), "q0": [[1.0 + 0.05 * i, 0.5] for i in range(20)]})
r0 = resource.getrusage(resource.RUSAGE_SELF)
with tempfile.TemporaryDirectory() as d:
    t0 = time.perf_counter()
    table = sweep(grid, d, workers=2, progress=False)
    wall = time.perf_counter() - t0
ru_s, ru_c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
client = ru_s.ru_utime + ru_s.ru_stime - r0.ru_utime - r0.ru_stime
cpu = client + ru_c.ru_utime + ru_c.ru_stime
print(f"{len(table)} runs ({len(table.failed())} failed): wall {wall:.2f} s, CPU of the sweep {cpu:.2f} s (client {client:.2f} s + pool workers), {len(table) / cpu:.0f} runs per CPU-second, {len(table) / wall:.0f} runs/s")
