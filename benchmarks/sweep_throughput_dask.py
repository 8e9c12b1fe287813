"""2,000 short two-link runs through ftsmc.sweep on a local Dask cluster (scheduler + 2 single-thread
workers, no nanny) on 127.0.0.1: runs per CPU-second, counting the client's and the workers' CPU."""

import os
import resource
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np


def cpu_of(pid):
    with open(f"/proc/{pid}/stat") as fh:
        f = fh.read().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


d = tempfile.mkdtemp()
sf = os.path.join(d, "s.json")
env = dict(os.environ)
sched = subprocess.Popen(
    [
        sys.executable,
        "-m",
        "dask",
        "scheduler",
        "--host",
        "127.0.0.1",
        "--port",
        "0",
        "--no-dashboard",
        "--scheduler-file",
        sf,
    ],
    stdout=subprocess.DEVNULL,
    stderr=subprocess.DEVNULL,
    start_new_session=True,
    env=env,
)
while not os.path.exists(sf):
    time.sleep(0.1)
workers = [
    subprocess.Popen(
        [
            sys.executable,
            "-m",
            "dask",
            "worker",
            "--scheduler-file",
            sf,
            "--nthreads",
            "1",
            "--no-nanny",
            "--no-dashboard",
            "--host",
            "127.0.0.1",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        env=env,
    )
    for _ in range(2)
]
try:
    from distributed import Client

    from ftsmc import Scenario
    from ftsmc.sweep import Grid, sweep

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    base = Scenario(q0=(2.0, 0.5), T=0.01, dt=1e-3, name="s")
    grid = Grid(
        base, {"params.alpha2": list(np.linspace(1.0, 9.0, n // 20)), "q0": [[1.0 + 0.05 * i, 0.5] for i in range(20)]}
    )
    with Client(scheduler_file=sf, timeout=30) as client:
        client.wait_for_workers(2, timeout=60)
        ex = client.get_executor()
        sweep(
            Grid(base, {"params.alpha2": [1.0, 2.0, 3.0, 4.0]}), None, executor=ex, progress=False
        )  # workers import ftsmc
        w0 = [cpu_of(w.pid) for w in workers]
        r0 = resource.getrusage(resource.RUSAGE_SELF)
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as out:
            table = sweep(grid, out, executor=ex, progress=False)
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_SELF)
        w1 = [cpu_of(w.pid) for w in workers]
    cpu = (r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime) + sum(b - a for a, b in zip(w0, w1))
    print(
        f"dask: {len(table)} runs ({len(table.failed())} failed): wall {wall:.2f} s, CPU {cpu:.2f} s "
        f"(client + 2 workers; scheduler not counted), {len(table) / cpu:.0f} runs per CPU-second, "
        f"{len(table) / wall:.0f} runs/s"
    )
finally:
    for p in workers + [sched]:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        p.wait()
