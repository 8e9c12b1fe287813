"""2,000 short two-link runs through ftsmc.sweep on a local pool of 2: runs per CPU-second.

    python benchmarks/sweep_throughput.py [N]                         # this tree, once
    python benchmarks/sweep_throughput.py [N] --against SRC [--rounds K]

With ``--against``, this tree and the ftsmc source tree ``SRC`` (e.g. ``git worktree add /tmp/orig
4c2ff1a`` → ``/tmp/orig/src``) are measured in alternation, ``K`` rounds (default 4), each in a
fresh interpreter after one warm-up run of each (numba's caches), and the ratios printed. The other
tree is put first on ``PYTHONPATH`` with scikit-build-core's editable-install finder removed (it
would otherwise load this tree).
"""

import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time


def measure(n: int) -> None:
    import numpy as np

    from ftsmc import Scenario
    from ftsmc.sweep import Grid, sweep

    base = Scenario(q0=(2.0, 0.5), T=0.01, dt=1e-3, name="s")
    grid = Grid(
        base, {"params.alpha2": list(np.linspace(1.0, 9.0, n // 20)), "q0": [[1.0 + 0.05 * i, 0.5] for i in range(20)]}
    )
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        table = sweep(grid, d, workers=2, progress=False)
        wall = time.perf_counter() - t0
    ru_s, ru_c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    client = ru_s.ru_utime + ru_s.ru_stime - r0.ru_utime - r0.ru_stime
    cpu = client + ru_c.ru_utime + ru_c.ru_stime
    print(
        f"{len(table)} runs ({len(table.failed())} failed): wall {wall:.2f} s, CPU of the sweep {cpu:.2f} s "
        f"(client {client:.2f} s + pool workers), {len(table) / cpu:.0f} runs per CPU-second, "
        f"{len(table) / wall:.0f} runs/s"
    )


def against(n: int, src: str, rounds: int) -> None:
    site = tempfile.mkdtemp()
    with open(os.path.join(site, "sitecustomize.py"), "w") as fh:
        fh.write('import sys; sys.meta_path[:] = [f for f in sys.meta_path if "ScikitBuild" not in type(f).__name__]\n')
    trees = {
        "this tree": dict(os.environ),
        src: {**os.environ, "PYTHONPATH": os.pathsep.join([site, os.path.abspath(src)])},
    }

    def run(env):
        out = subprocess.run(
            [sys.executable, __file__, str(n)], env=env, capture_output=True, text=True, check=True
        ).stdout
        return float(re.search(r"(\d+) runs per CPU-second", out).group(1)), out.strip()

    for env in trees.values():
        run(env)  # warm-up: numba's caches, the OS's file cache
    got = {k: [] for k in trees}
    for k in range(rounds):
        for name, env in trees.items():
            rate, line = run(env)
            got[name].append(rate)
            print(f"round {k + 1} {name}: {line}", flush=True)
    ratios = [a / b for a, b in zip(*got.values())]
    print(
        f"runs per CPU-second, this tree: {min(got['this tree']):.0f}–{max(got['this tree']):.0f}; {src}: "
        f"{min(got[src]):.0f}–{max(got[src]):.0f}; ratio per round {', '.join(f'{r:.2f}' for r in ratios)} "
        f"(median {statistics.median(ratios):.2f}, min {min(ratios):.2f})"
    )


if __name__ == "__main__":
    args = sys.argv[1:]
    n = int(args[0]) if args and args[0].isdigit() else 2000
    if "--against" in args:
        rounds = int(args[args.index("--rounds") + 1]) if "--rounds" in args else 4
        against(n, args[args.index("--against") + 1], rounds)
    else:
        measure(n)
