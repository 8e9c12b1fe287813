r"""The sweep itself: :func:`sweep` hands batched chunks of a grid to any executor, logs what finishes,
retries what a fault left unfinished, and builds the table.
"""

from __future__ import annotations

import itertools
import math
import os
from concurrent.futures import Executor
from pathlib import Path
from typing import Any, Iterable

from .._pool import Jobs
from ..errors import ParameterError
from ..scenarios import PER_RUN_FIELDS, Scenario, ScenarioError
from .execution import _is_fault, _warm_up, chunk_key, run_chunk
from .grid import MAX_RUNS, Grid, run_id
from .log import _lock, _Log
from .table import LIST_METRICS, SCALAR_METRICS, WARM_UP_MAX_RUNS, SweepTable, _build_table, _schema, _write_csv


def sweep(
    specs: Grid | Iterable[Scenario],
    out: str | os.PathLike | None = None,
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    save_runs: bool = False,
    error_tol: float = 1e-2,
    sliding_tol: float = 1e-2,
    progress: bool = True,
    retry_failed: bool = False,
    chunk_size: int | None = None,
    retries: int = 1,
    window: int | None = None,
    max_runs: int = MAX_RUNS,
    allow_version_change: bool = False,
) -> SweepTable:
    """Run every scenario of ``specs`` and return the table.

    The grid is expanded lazily, as tasks are submitted. Runs that share everything but ``q0``,
    ``dq0``, ``seed``, ``params`` and ``name`` are grouped into chunks of up to ``chunk_size``
    runs, each one batched integration on a worker (bitwise the runs one by one, the robot built
    once per worker), at most ``window`` chunks in flight; each chunk's rows are logged as it
    finishes. The client keeps only each run's id and status, so its memory hardly grows with the
    number of runs.

    Args:
        specs: a :class:`Grid` or any iterable of scenarios.
        out: folder for ``results.jsonl`` (the resume log, whose header names the ftsmc version),
            ``table.parquet`` (typed columns, per-joint lists as list columns;
            ``pandas.read_parquet(out / "table.parquet")``), ``table.csv`` (up to
            :data:`CSV_MAX_ROWS` rows, lists flattened as ``iae_1``, ``iae_2``, …) and, with
            ``save_runs``, ``runs/<run_id>.npz`` (resolved to an absolute path, so remote workers
            write there too). Locked while the sweep runs. ``None`` keeps nothing on disk.
        executor: any ``concurrent.futures.Executor`` (e.g. Dask's ``client.get_executor()``);
            default: a local process pool of ``workers`` processes (up to 2), whose workers exit
            if this process dies.
        save_runs: also write each run's ``.npz``.
        error_tol, sliding_tol: tolerances of the settling / reaching times [rad] and of the
            ``not_settled`` warning, > 0.
        retry_failed: re-run the runs recorded as failed in ``out``.
        chunk_size: runs per task (default: enough for about 4 tasks per worker, at most 64).
        retries: how many times a chunk lost to the machinery (a killed worker, a lost scheduler,
            a cancelled future) is resubmitted before its runs are left unfinished.
        window: chunks in flight at once (default 4 per worker).
        max_runs: the largest grid taken (default :data:`MAX_RUNS`); a larger one is refused
            with its size before anything runs.
        allow_version_change: resume a folder whose log another ftsmc version wrote (refused
            otherwise).

    Returns:
        the table; ``table.unfinished`` counts the runs left unfinished by faults of the machinery
        (never recorded as failed: a rerun into ``out`` runs them).
    """
    for name, v in (("error_tol", error_tol), ("sliding_tol", sliding_tol)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0 and math.isfinite(v)):
            raise ParameterError(name, "be a number > 0 [rad]", v)
    for name, v, lo in (  # type: ignore[assignment]
        ("workers", workers, 1),
        ("chunk_size", chunk_size, 1),
        ("window", window, 1),
        ("retries", retries, 0),
        ("max_runs", max_runs, 1),
    ):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < lo):
            raise ParameterError(name, f"be an integer >= {lo}", v)
    if isinstance(specs, Grid):
        if len(specs) > max_runs:
            raise ParameterError(
                "max_runs",
                f"be at least the grid's size to run it (the grid has {len(specs):,} "
                f"runs; pass a larger max_runs / --max-runs, or split the grid)",
                max_runs,
            )
        specs.check()
        swept, n_points, points = specs.swept, len(specs), specs.points()
    else:
        scenarios = list(specs)
        for s in scenarios:
            if not isinstance(s, Scenario):
                raise ParameterError("specs", "be a Grid or a list of ftsmc.Scenario", type(s).__name__)
        if len(scenarios) > max_runs:
            raise ParameterError("max_runs", f"be at least the number of scenarios ({len(scenarios):,})", max_runs)
        swept, n_points = [], len(scenarios)
        points = (({}, s.to_dict(), s) for s in scenarios)
    out_dir = Path(out).resolve() if out is not None else None
    lock = None
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        lock = _lock(out_dir)
    try:
        log = _Log(
            out_dir / "results.jsonl" if out_dir is not None else None, allow_version_change=allow_version_change
        )
        schema = _schema(swept, {**specs.axes, **specs.zipped} if isinstance(specs, Grid) else {})
        return _run_sweep(
            points,
            n_points,
            swept,
            schema,
            log,
            out_dir,
            executor,
            workers,
            save_runs,
            error_tol,
            sliding_tol,
            progress,
            retry_failed,
            chunk_size,
            retries,
            window,
        )
    finally:
        if lock is not None:
            lock.close()


def _full_row(rid: str, name: str, swept: list[str], values: dict[str, Any], row: dict[str, Any]) -> dict[str, Any]:
    """A row with every column, in the table's order (None where a failed run has no value)."""
    full = {"run_id": rid, "name": name}
    full.update({k: values.get(k) for k in swept})  # type: ignore[misc]
    full.update(status=row.get("status", "failed"), error=row.get("error", ""), warnings=row.get("warnings", ""))
    full.update({k: row.get(k) for k in LIST_METRICS + SCALAR_METRICS})  # type: ignore[misc]
    full["_wall_s"] = row.get("_wall_s")  # type: ignore[assignment]
    return full


def _run_sweep(
    points,
    n_points,
    swept,
    schema,
    log,
    out_dir,
    executor,
    workers,
    save_runs,
    error_tol,
    sliding_tol,
    progress,
    retry_failed,
    chunk_size,
    retries,
    window,
) -> SweepTable:
    n_workers = workers or min(2, os.cpu_count() or 1)
    todo_guess = max(1, n_points - len(log.latest))
    size = chunk_size or max(1, min(64, math.ceil(todo_guess / (4 * n_workers))))
    index_of: dict[str, None] = {}  # the grid's run ids, each once, in grid order
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_points, unit="run", desc="ftsmc sweep")
    faults: list[str] = []

    def record(members, rows):
        full = [_full_row(rid, scn_name, swept, values, row) for (rid, scn_name, values, _), row in zip(members, rows)]
        log.record(full)
        if bar is not None:
            bar.update(len(members))

    def chunks():
        """Lazily: the grid's points not yet done, grouped by chunk key into chunks of ``size``."""
        buckets: dict[str, list] = {}
        held = 0
        # a grid sweeping only per-run fields has one chunk key: computed once
        same_key = bool(swept) and all(k == "e0_norm" or k.split(".")[0] in PER_RUN_FIELDS for k in swept)
        one_key = None
        for values, d, scn in points:
            rid = run_id(d)
            if rid in index_of:  # a grid can name one run twice: it runs once
                if bar is not None:
                    bar.update(1)
                continue
            index_of[rid] = None
            name = d.get("name", "") if isinstance(d.get("name"), str) else ""
            if log.done(rid, retry_failed):
                if bar is not None:
                    bar.update(1)
                continue
            if isinstance(scn, ScenarioError):  # its values are each valid, not together
                record([(rid, name, values, None)], [{"status": "failed", "error": f"ScenarioError: {scn}"}])
                continue
            if one_key is None or not same_key:
                one_key = chunk_key(d)
            key = one_key
            b = buckets.setdefault(key, [])
            b.append((rid, name, values, scn))
            held += 1
            if len(b) >= size:
                held -= len(b)
                yield key, buckets.pop(key)
            elif held > 64 * size:  # many keys at once: send the fullest bucket rather than hold them all
                key = max(buckets, key=lambda k: len(buckets[k]))
                held -= len(buckets[key])
                yield key, buckets.pop(key)
        yield from buckets.items()

    def jobs(source, inflight):
        for k, (key, members) in enumerate(source):  # Jobs numbers its jobs in the order it takes them
            inflight[k] = (key, members)
            paths = [
                str(out_dir / "runs" / f"{rid}.npz") if (save_runs and out_dir is not None) else None
                for rid, *_ in members
            ]
            yield [m[3] for m in members], key, error_tol, sliding_tol, paths

    source = chunks_left = chunks()
    if executor is None and n_workers > 1 and todo_guess <= WARM_UP_MAX_RUNS:
        first = next(source, None)
        if first is not None:
            _warm_up(first[1][0][3])  # before the pool forks, so its workers inherit it
            source = itertools.chain([first], source)
    attempt = 0
    try:
        while True:
            lost: list = []
            inflight: dict[int, tuple[str, list]] = {}
            with Jobs(run_chunk, jobs(source, inflight), executor=executor, workers=workers, window=window) as run:
                try:
                    for k, rows, exc in run:
                        chunk = inflight[k]  # popped once recorded: an interrupt in between leaves it in flight
                        if exc is None:
                            record(chunk[1], rows)
                        elif _is_fault(exc):
                            lost.append(chunk)
                            faults.append(f"{type(exc).__name__}: {exc}")
                        else:  # not a run's own error (those come back as rows): a bug or a pickling problem
                            record(
                                chunk[1],
                                [{"status": "failed", "error": f"{type(exc).__name__}: {exc}"}] * len(chunk[1]),
                            )
                        del inflight[k]
                except Exception as exc:
                    if not _is_fault(exc):
                        raise
                    # the machinery itself is gone (e.g. the scheduler): keep what finished, stop
                    faults.append(f"{type(exc).__name__}: {exc}")
                    try:
                        for k, rows, _ in run.drain():
                            record(inflight.pop(k)[1], rows)
                    except Exception:  # noqa: BLE001 - nothing more can be had from it
                        pass
                    break
                except BaseException:
                    try:  # interrupted: log what finishes within the grace, each at once, then stop
                        for k, rows, _ in run.drain():
                            record(inflight[k][1], rows)
                            del inflight[k]
                    finally:  # even on a second interrupt: stop the pool now, drop what it did not finish
                        run.kill()
                        if save_runs and out_dir is not None:  # a run file is kept only with its log line
                            for _, members in inflight.values():
                                for rid, *_ in members:
                                    if rid not in log.latest:
                                        (out_dir / "runs" / f"{rid}.npz").unlink(missing_ok=True)
                    raise
            attempt += 1
            if not lost or attempt > retries:
                break
            source = iter(lost)
    finally:
        if bar is not None:
            bar.close()
    for _ in chunks_left:  # after a fault: go through the rest of the grid, so the table has every logged run
        pass
    unfinished = sum(1 for rid in index_of if rid not in log.latest)
    table = SweepTable(_build_table(log, index_of, *schema, out_dir), unfinished=unfinished, faults=faults)  # type: ignore[call-arg]
    if out_dir is not None:
        _write_csv(table, out_dir)
    return table


__all__ = ["sweep"]
