"""``ftsmc sweep``: a grid of scenarios on a pool or a Dask cluster:
its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from ..errors import FtsmcError
from ._common import _executor_flags, _on_dask, _params_file, _positive_int, _progress


def add(sub: Any) -> None:
    """``ftsmc sweep``'s flags."""
    pw = sub.add_parser("sweep", help="run a sweep file on a local process pool or a Dask cluster")
    pw.add_argument("sweep_file", metavar="SWEEP.toml")
    pw.add_argument("--out", default=None, help="output folder (default: results/sweeps/<file stem>)")
    _executor_flags(pw)
    pw.add_argument(
        "--chunk-size",
        type=_positive_int("--chunk-size"),
        default=None,
        help="runs per task, batched on the worker (default: about 4 tasks per worker, at most 64)",
    )
    pw.add_argument(
        "--retries", type=int, default=1, help="resubmissions of a task lost to a cluster fault (default 1)"
    )
    pw.add_argument("--retry-failed", action="store_true", help="re-run the runs recorded as failed")
    pw.add_argument(
        "--max-runs",
        type=_positive_int("--max-runs"),
        default=None,
        help="the largest grid taken (default 1,000,000); a larger one is refused before it starts",
    )
    pw.add_argument(
        "--allow-version-change",
        action="store_true",
        help="resume a folder whose log another ftsmc version wrote (refused otherwise)",
    )
    pw.add_argument(
        "--params-file",
        default=None,
        metavar="BEST.toml",
        help="the base scenario's controller parameters from a TOML's [params] table (ftsmc tune's best.toml)",
    )
    pw.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from ..sweep import load_sweep, sweep

    if args.workers is not None and (args.scheduler or args.scheduler_file):
        raise FtsmcError(
            "--workers sets a local process pool; with --scheduler / --scheduler-file the cluster's "
            "workers run the sweep: give one or the other"
        )
    if args.scheduler and args.scheduler_file:
        raise FtsmcError("give --scheduler or --scheduler-file, not both")
    grid, opts = load_sweep(args.sweep_file)
    if args.params_file:
        import dataclasses

        from ..scenarios import Scenario

        changes = _params_file(args.params_file, grid.base.controller, "--params-file")
        grid = dataclasses.replace(grid, base=Scenario.from_dict({**grid.base.to_dict(), **changes}))
    out = Path(args.out) if args.out else Path("results/sweeps") / Path(args.sweep_file).stem
    kw = dict(
        progress=_progress(args),
        retry_failed=args.retry_failed,
        chunk_size=args.chunk_size,
        retries=args.retries,
        allow_version_change=args.allow_version_change,
        **opts,
    )
    if args.max_runs is not None:
        kw["max_runs"] = args.max_runs
    if args.scheduler or args.scheduler_file:
        table = _on_dask(args, lambda executor: sweep(grid, out, executor=executor, **kw))
    else:
        table = sweep(grid, out, workers=args.workers, **kw)
    n_bad = len(table) - table.count("ok")
    n_warn = table.count(warned=True)
    files = [out / "table.parquet"] + ([out / "table.csv"] if (out / "table.csv").is_file() else [])
    print(
        f"{len(table)} runs: {len(table) - n_bad} ok, {n_bad} failed, {n_warn} with warnings (column 'warnings'); "
        f"table in {' and '.join(map(str, files))}"
    )
    if table.unfinished:
        print(
            f"ftsmc: error: {table.unfinished} run(s) unfinished after cluster faults ({table.faults[-1]}); "
            "run the same command again to finish them",
            file=sys.stderr,
        )
        return 3
    if len(table) and n_bad == len(table):
        print(f"ftsmc: error: every run failed; the first: {table.failed()[0]['error']}", file=sys.stderr)
        return 1
    return 0
