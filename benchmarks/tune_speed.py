"""How long ``ftsmc tune`` takes, and what its gains are worth: contenders side by side, interleaved.

    python benchmarks/tune_speed.py [--arms panda,xarm7,ur5] [--budget 300] [--seed 1] [--rounds 1]
                                    [--full] [--against SRC]

Each contender runs ``ftsmc tune --arm ARM --controller anfnfsmc --budget B --seed S --workers 2`` in a fresh
interpreter into a fresh folder, one after the other in every round (so that a slow spell of the machine falls
on all of them): this tree (a candidate's cases in stages, stopped at the first breach or outside the best of the
earlier generations); with ``--full`` this tree with ``--no-prune`` (every case of every candidate: the same
verdicts, what the search cost before it stopped early); with ``--against SRC`` another ftsmc source tree (e.g.
``git worktree add /tmp/before a635b2f`` → ``/tmp/before/src``), put first on ``PYTHONPATH`` with
scikit-build-core's editable finder removed and this install's compiled ``_loop`` copied into it (its C++ must be
this tree's). Printed per arm and contender: the wall time, this tree's steps (check, search, validate, report),
the validated objective on the search and held-out cases and their feasibility, the case runs; then each case's
late RMS error of the first contender's gains against every other's.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def environment(src: str | None) -> dict[str, str]:
    """The environment of a contender: this install's, or ``src`` first on the path (module docstring)."""
    env = {**os.environ, "MPLBACKEND": "Agg"}
    if src is None:
        return env
    import ftsmc._loop as loop

    site = tempfile.mkdtemp(prefix="ftsmc-tune-speed-")
    Path(site, "sitecustomize.py").write_text(
        'import sys; sys.meta_path[:] = [f for f in sys.meta_path if "ScikitBuild" not in type(f).__name__]\n'
    )
    target = Path(src, "ftsmc", Path(loop.__file__).name)
    if not target.exists():
        shutil.copy2(loop.__file__, target)
    return {**env, "PYTHONPATH": os.pathsep.join([site, os.path.abspath(src)])}


def run(arm: str, budget: int, seed: int, env: dict[str, str], extra: list[str]) -> dict:
    """One tune in a fresh interpreter and folder: its wall time, printed steps and report's figures."""
    out = Path(tempfile.mkdtemp(prefix=f"tune-{arm}-"))
    cmd = [sys.executable, "-m", "ftsmc.cli", "tune", "--arm", arm, "--controller", "anfnfsmc", "--budget",
           str(budget), "--seed", str(seed), "--workers", "2", "--out", str(out), "--no-progress", *extra]  # fmt: skip
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    report = (out / "report.md").read_text(encoding="utf-8") if (out / "report.md").is_file() else ""
    steps = re.search(r"trials in \d+ s \(([^)]*)\)", done.stdout)
    objective = re.search(r"validated: search cases (\S+), (\*\*infeasible\*\*|feasible)[^;]*; held-out cases (\S+), "
                          r"(\*\*infeasible\*\*|feasible)", report)  # fmt: skip
    runs = re.search(r"(\d+) of (\d+) case runs", report)
    table = report.split("| case | set | starting gains RMS")[-1].split("\n\n")[0] if report else ""  # the first
    rms = {m.group(1): float(m.group(2)) for m in re.finditer(r"^\| ([^|]+?) \| (?:search|held out) \| \S+[^|]* \| "
                                                             r"([0-9.e+-]+)", table, re.M)}  # fmt: skip
    shutil.rmtree(out, ignore_errors=True)
    return {
        "wall": wall,
        "code": done.returncode,
        "steps": steps.group(1) if steps else "",
        "objective": objective.groups() if objective else None,
        "runs": f"{runs.group(1)} of {runs.group(2)}" if runs else "every case",
        "rms": rms,
        "stderr": done.stderr.strip().splitlines()[-1:] if done.returncode not in (0, 1) else [],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--arms", default="panda,xarm7,ur5")
    ap.add_argument("--budget", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--full", action="store_true", help="also this tree with --no-prune")
    ap.add_argument("--against", default=None, metavar="SRC", help="also another ftsmc source tree")
    args = ap.parse_args()
    contenders = {"this tree": (environment(None), [])}
    if args.full:
        contenders["this tree, --no-prune"] = (environment(None), ["--no-prune"])
    if args.against:
        contenders[args.against] = (environment(args.against), [])
    for arm in args.arms.split(","):
        got: dict[str, list[dict]] = {name: [] for name in contenders}
        for r in range(args.rounds):
            for name, (env, extra) in contenders.items():
                res = run(arm, args.budget, args.seed, env, extra)
                got[name].append(res)
                obj = res["objective"]
                said = f"search {obj[0]} ({obj[1].strip('*')}), held out {obj[2]} ({obj[3].strip('*')})" if obj else "-"
                print(f"{arm} round {r + 1} | {name}: {res['wall']:.1f} s [{res['steps']}] | {said} | "
                      f"case runs {res['runs']} {' '.join(res['stderr'])}", flush=True)  # fmt: skip
        first = next(iter(got))
        mine = got[first][-1]["rms"]
        for name in list(got)[1:]:
            theirs = got[name][-1]["rms"]
            print(f"{arm}: late RMS [rad], {first} / {name}")
            for case, v in mine.items():
                if case in theirs and theirs[case] > 0:
                    print(f"    {case:36s} {v:10.3g} {theirs[case]:10.3g}  ×{v / theirs[case]:.2f}")


if __name__ == "__main__":
    main()
