r"""Sweeps: many scenarios on any ``concurrent.futures.Executor`` — a local process pool by
default, or a Dask cluster (``dask.distributed.Client(address).get_executor()``).

A sweep is a base :class:`~ftsmc.scenarios.Scenario` and axes (field paths such as
``"params.alpha2"``, ``"q0"``, ``"seed"``, ``"mass_scale"``, or ``"e0_norm"``: the initial
tracking-error norm along ``e0_direction``), expanded as a Cartesian grid; or any list of
scenarios. Each run is identified by a hash of its scenario, so re-running a sweep into the
same folder skips the runs already finished there (``results.jsonl``, appended one line per
run); a run that diverges or raises is recorded as failed with its error and the sweep goes on.
The result is one table (one row per run: the swept fields and the metrics), written as
``table.csv`` (atomically) and returned as a :class:`SweepTable`.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import os
import time
import tomllib
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from ._io import atomic_write_text, csv_text, json_ready
from ._pool import Jobs
from .errors import FtsmcError, ParameterError
from .verdict import DEFAULT_ERROR_TOL, run_warnings
from .scenarios import Scenario, ScenarioError


def run_id(scenario: Scenario | dict[str, Any]) -> str:
    """A stable id of a scenario (or of its :meth:`~ftsmc.Scenario.to_dict`): the first 16 hex
    digits of the SHA-1 of its canonical JSON."""
    d = scenario.to_dict() if isinstance(scenario, Scenario) else scenario
    text = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _set_path(d: dict[str, Any], path: str, value: Any) -> None:
    keys = path.split(".")
    cur = d
    for k in keys[:-1]:
        cur = cur.setdefault(k, {})
        if not isinstance(cur, dict):
            raise ScenarioError(path, f"{k} is not a table")
    cur[keys[-1]] = list(value) if isinstance(value, tuple) else value


def _get_path(d: dict[str, Any], path: str) -> Any:
    cur: Any = d
    for k in path.split("."):
        if not isinstance(cur, dict) or k not in cur:
            return None
        cur = cur[k]
    return cur


@dataclass
class Grid:
    """A Cartesian grid of scenarios around ``base``.

    Args:
        base: the scenario every run starts from.
        axes: field path → list of values. ``"e0_norm"`` sets ``q0 = qd(t0) + e0_norm · u`` with
            ``u = e0_direction / ‖e0_direction‖`` (``e0_direction`` defaults to all ones).
        e0_direction: direction of the initial error for ``"e0_norm"``.
    """

    base: Scenario
    axes: dict[str, list[Any]]
    e0_direction: Sequence[float] | None = None
    zipped: dict[str, list[Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.base, Scenario):
            raise ParameterError("base", "be an ftsmc.Scenario", type(self.base).__name__)
        if not isinstance(self.axes, dict):
            raise ParameterError("axes", "be a table of field path -> list of values", type(self.axes).__name__)
        for k, v in self.axes.items():
            if not isinstance(v, (list, tuple)) or len(v) == 0:
                raise ScenarioError(f"grid.{k}", f"expected a non-empty list of values, got {v!r}")
        lengths = {len(v) if isinstance(v, (list, tuple)) else -1 for v in self.zipped.values()}
        if self.zipped and (len(lengths) != 1 or -1 in lengths or 0 in lengths):
            raise ScenarioError("zip", "expected lists of one common, non-zero length, "
                                f"got lengths {[len(v) if isinstance(v, (list, tuple)) else v for v in self.zipped.values()]}")
        both = set(self.axes) & set(self.zipped)
        if both:
            raise ScenarioError(f"zip.{sorted(both)[0]}", "is also a [grid] axis")

    @property
    def swept(self) -> list[str]:
        return list(self.axes) + list(self.zipped)

    def _combos(self):
        names = list(self.axes)
        znames = list(self.zipped)
        zrows = list(zip(*(self.zipped[k] for k in znames))) if znames else [()]
        for combo in itertools.product(*(self.axes[k] for k in names)):
            for z in zrows:
                yield names + znames, tuple(combo) + tuple(z)

    def scenarios(self) -> list[Scenario]:
        out = []
        for names, combo in self._combos():
            d = self.base.to_dict()
            e0 = None
            for k, v in zip(names, combo):
                if k == "e0_norm":
                    e0 = v
                else:
                    _set_path(d, k, v)
            if e0 is not None:
                d["q0"] = self._q0_at_error(d["reference"], e0)
                d["name"] = (d.get("name", "") + " " if d.get("name") else "") + f"e0={e0:g}"
            out.append(Scenario.from_dict(d, "grid"))
        return out

    def _q0_at_error(self, reference: dict[str, Any], e0: Any) -> list[float]:
        """``qd(0) + e0 · u``, u the unit ``e0_direction``."""
        from .references import reference_from_dict

        if isinstance(e0, bool) or not isinstance(e0, (int, float)) or not math.isfinite(e0) or e0 < 0:
            raise ScenarioError("grid.e0_norm", f"expected numbers >= 0, got {e0!r}")
        qd0 = np.asarray(reference_from_dict(reference)(0.0)[0])
        u = np.ones(qd0.size) if self.e0_direction is None else np.asarray(self.e0_direction, float)
        if u.shape != qd0.shape or not np.linalg.norm(u) > 0:
            raise ScenarioError("e0_direction", f"expected {qd0.size} numbers, not all zero, got {u.tolist()}")
        return (qd0 + e0 * u / np.linalg.norm(u)).tolist()


@dataclass
class SweepTable:
    """One row per run: ``run_id``, the swept fields, ``status`` (``ok`` / ``failed``), ``error``
    and the metrics (per-joint lists flattened as ``iae_1``, ``iae_2``, …)."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    #: runs left unfinished by faults of the machinery (not in ``rows``; a rerun runs them)
    unfinished: int = 0
    #: the faults met (one line each)
    faults: list[str] = field(default_factory=list)

    @property
    def columns(self) -> list[str]:
        cols: list[str] = []
        for r in self.rows:
            for k in r:
                if k not in cols:
                    cols.append(k)
        return cols

    def column(self, name: str) -> np.ndarray:
        return np.array([np.nan if r.get(name) is None else r.get(name) for r in self.rows], dtype=float)

    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] != "ok"]

    def to_csv(self) -> str:
        return csv_text(self.rows, self.columns)

    def __len__(self) -> int:
        return len(self.rows)


def _flat_metrics(m: dict[str, Any]) -> dict[str, Any]:
    """Per-joint lists flattened as ``iae_1``, ``iae_2``, …; nan as None (:func:`ftsmc._io.json_ready`)."""
    out: dict[str, Any] = {}
    for k in ("iae", "itae", "settling_time", "reaching_time", "peak_torque", "torque_energy"):
        for j, v in enumerate(m[k], start=1):
            out[f"{k}_{j}"] = v
    for k in ("total_settling_time", "total_reaching_time"):
        out[k] = m[k]
    out["peak_torque_max"] = max(m["peak_torque"])
    return json_ready(out)


def run_one(spec: dict[str, Any], error_tol: float = 1e-2, sliding_tol: float = 1e-2,
            save_path: str | None = None) -> dict[str, Any]:
    """Run one scenario (given as a dict, so it ships to any worker); never raises for a bad run."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"status": "ok", "error": ""}
    try:
        scn = Scenario.from_dict(spec)
        res = scn.run()
        row.update(_row(res, error_tol, sliding_tol))
        if save_path:
            res.save(save_path)
    except FtsmcError as exc:
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # a bug in a user's callable or in ftsmc: record it, go on
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    row["_wall_s"] = time.perf_counter() - t0
    return row


#: fields a run of a chunk may have of its own; all else is shared by one batched integration
_PER_RUN = ("q0", "dq0", "seed", "params", "name")


def chunk_key(spec: dict[str, Any]) -> str:
    """Runs whose scenarios agree on everything but :data:`_PER_RUN` share one batched integration."""
    return json.dumps({k: v for k, v in spec.items() if k not in _PER_RUN}, sort_keys=True, default=str)


@functools.lru_cache(maxsize=8)
def _robots(key: str) -> tuple[Any, Any]:
    """(plant, nominal) of a chunk's scenario, built once per worker process and chunk key."""
    return Scenario.from_dict(json.loads(key)).robots()


def _row(res: Any, error_tol: float, sliding_tol: float) -> dict[str, Any]:
    row = {"status": "ok", "error": "", **_flat_metrics(res.metrics(error_tol, sliding_tol).to_dict())}
    warned = res.warnings if error_tol == DEFAULT_ERROR_TOL else run_warnings(res, error_tol)
    row["warnings"] = "; ".join(sorted({f"{w['kind']}:{w['joint']}" for w in warned}))
    return row


def run_chunk(scns: list[Scenario], key: str, error_tol: float = 1e-2, sliding_tol: float = 1e-2,
              save_paths: Sequence[str | None] | None = None) -> list[dict[str, Any]]:
    """Run scenarios that share the :func:`chunk_key` ``key`` as one batch
    (:func:`ftsmc.simulate_batch`, bitwise the runs one by one), with the robot built once per
    worker; one row per run, never raising for a bad run (a chunk that cannot be built is run one
    by one, so each run's own error is recorded). The scenarios come validated from the client:
    they are not checked again, only their plugins imported."""
    from .controllers import load_plugin, make_controller
    from .simulate import simulate_batch

    save_paths = list(save_paths or [None] * len(scns))
    t0 = time.perf_counter()
    try:
        for plugin in scns[0].plugins:
            load_plugin(plugin)
        plant, nominal = _robots(key)
        ref, kw = scns[0].inputs()
        ctrls = [make_controller(s.controller, nominal, **s.params) for s in scns]
        dq0s = None if all(s.dq0 is None for s in scns) else [
            s.dq0 if s.dq0 is not None else [0.0] * len(s.q0) for s in scns]
        results = simulate_batch(plant, ctrls, ref, [list(s.q0) for s in scns], dq0s, seeds=[s.seed for s in scns],
                                 options=kw["options"], disturbance=kw["disturbance"])
    except Exception:  # noqa: BLE001 - each run then says what is wrong with it
        return [run_one(s.to_dict(), error_tol, sliding_tol, p) for s, p in zip(scns, save_paths)]
    wall = (time.perf_counter() - t0) / len(scns)
    rows = []
    for scn, res, path in zip(scns, results, save_paths):
        if isinstance(res, BaseException):
            row = {"status": "failed", "error": f"{type(res).__name__}: {res}"}
        else:
            row = _row(res, error_tol, sliding_tol)
            if path:
                res.meta["scenario"] = scn.to_dict()
                try:
                    res.save(path)
                except OSError as exc:
                    row = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
        row["_wall_s"] = wall
        rows.append(row)
    return rows


def _warm_up(scn: Scenario, key: str) -> None:
    """Load what a chunk of ``scn``'s kind needs (plugins, robots, the compiled kernels single and
    batched) in this process, so that the workers of a local pool forked after it inherit it
    instead of each loading it again."""
    from .controllers import load_plugin, make_controller
    from .options import RunOptions
    from .simulate import simulate_batch

    try:
        for plugin in scn.plugins:
            load_plugin(plugin)
        plant, nominal = _robots(key)
        ctrl = make_controller(scn.controller, nominal, **scn.params)
        ref, kw = scn.inputs()
        simulate_batch(plant, [ctrl, ctrl], ref, [list(scn.q0)] * 2, options=RunOptions(T=scn.dt, dt=scn.dt),
                       disturbance=kw["disturbance"])
    except Exception:  # noqa: BLE001 - only a head start; the chunks say what is wrong
        pass


def _swept_values(scn: Scenario, swept: list[str], d: dict[str, Any] | None = None) -> dict[str, Any]:
    d = scn.to_dict() if d is None else d
    out = {}
    for k in swept:
        if k == "e0_norm":
            from .references import reference_from_dict

            qd0 = np.asarray(reference_from_dict(scn.reference)(0.0)[0])
            out[k] = float(np.linalg.norm(np.asarray(scn.q0) - qd0))
            continue
        out[k] = _get_path(d, k)
    return out


class SweepLockedError(FtsmcError, RuntimeError):
    """Another sweep is writing into the same folder."""


def _read_done(path: Path) -> dict[str, dict[str, Any]]:
    """The runs logged in ``results.jsonl``; a last line cut by an interrupted write is removed
    from the file (that run is redone), so the next record starts on a line of its own."""
    done: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return done
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        keep = data.rfind(b"\n") + 1
        with open(path, "r+b") as fh:
            fh.truncate(keep)
        data = data[:keep]
    for line in data.decode("utf-8", errors="replace").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:  # a damaged line: that run is redone
            continue
        if isinstance(row, dict) and "run_id" in row:
            done[row["run_id"]] = row
    return done


def _lock(out_dir: Path):
    """An exclusive lock on ``out_dir/.lock`` for the sweep's life (released by the OS if it dies)."""
    import fcntl

    fh = open(out_dir / ".lock", "a+")
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip() or "?"
        fh.close()
        raise SweepLockedError(f"another sweep (pid {holder}) is writing into {out_dir}; wait for it to finish or "
                               "choose another --out") from None
    fh.seek(0)
    fh.truncate()
    fh.write(str(os.getpid()))
    fh.flush()
    return fh


#: exceptions of the machinery, not of a run: the run stays unfinished and is retried or resumed
def _is_fault(exc: BaseException) -> bool:
    from concurrent.futures import CancelledError
    from concurrent.futures.process import BrokenProcessPool

    name = type(exc).__name__
    return isinstance(exc, (CancelledError, BrokenProcessPool, TimeoutError, ConnectionError, OSError, EOFError)) or \
        name in ("KilledWorker", "CommClosedError", "FutureCancelledError", "WorkerError", "TimeoutError")


def sweep(specs: Grid | Iterable[Scenario], out: str | os.PathLike | None = None, *,
          executor: Executor | None = None, workers: int | None = None, save_runs: bool = False,
          error_tol: float = 1e-2, sliding_tol: float = 1e-2, progress: bool = True,
          retry_failed: bool = False, chunk_size: int | None = None, retries: int = 1,
          window: int | None = None) -> SweepTable:
    """Run every scenario of ``specs`` and return the table.

    Runs that share everything but ``q0``, ``dq0``, ``seed``, ``params`` and ``name`` are grouped
    into chunks of up to ``chunk_size`` runs, each one batched integration on a worker (bitwise
    the runs one by one, the robot built once per worker), at most ``window`` chunks in flight.

    Args:
        specs: a :class:`Grid` or any iterable of scenarios.
        out: folder for ``results.jsonl`` (resume log), ``table.csv`` and, with ``save_runs``,
            ``runs/<run_id>.npz`` (resolved to an absolute path, so remote workers write there too).
            Locked while the sweep runs. ``None`` keeps nothing on disk (and cannot resume).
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

    Returns:
        the table; ``table.unfinished`` counts the runs left unfinished by faults of the machinery
        (never recorded as failed: a rerun into ``out`` runs them).
    """
    for name, v in (("error_tol", error_tol), ("sliding_tol", sliding_tol)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0 and math.isfinite(v)):
            raise ParameterError(name, "be a number > 0 [rad]", v)
    for name, v, lo in (("workers", workers, 1), ("chunk_size", chunk_size, 1), ("window", window, 1),
                        ("retries", retries, 0)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < lo):
            raise ParameterError(name, f"be an integer >= {lo}", v)
    if isinstance(specs, Grid):
        swept = specs.swept
        scenarios = specs.scenarios()
    else:
        scenarios = list(specs)
        swept = []
        for s in scenarios:
            if not isinstance(s, Scenario):
                raise ParameterError("specs", "be a Grid or a list of ftsmc.Scenario", type(s).__name__)
    dicts = [s.to_dict() for s in scenarios]
    ids = [run_id(d) for d in dicts]
    out_dir = Path(out).resolve() if out is not None else None
    log = None
    lock = None
    done: dict[str, dict[str, Any]] = {}
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        lock = _lock(out_dir)
        log = out_dir / "results.jsonl"
        done = _read_done(log)
        if retry_failed:
            done = {k: v for k, v in done.items() if v.get("status") == "ok"}
    try:
        table = _run_sweep(scenarios, dicts, ids, swept, done, out_dir, log, executor, workers, save_runs, error_tol,
                           sliding_tol, progress, chunk_size, retries, window)
    finally:
        if lock is not None:
            lock.close()
    return table


def _run_sweep(scenarios, dicts, ids, swept, done, out_dir, log, executor, workers, save_runs, error_tol,
               sliding_tol, progress, chunk_size, retries, window) -> SweepTable:
    todo = [i for i in range(len(scenarios)) if ids[i] not in done]
    seen: set[str] = set()  # one entry per distinct id (a grid can name the same run twice)
    todo = [i for i in todo if not (ids[i] in seen or seen.add(ids[i]))]
    groups: dict[str, list[int]] = {}
    for i in todo:
        groups.setdefault(chunk_key(dicts[i]), []).append(i)
    n_workers = workers or min(2, os.cpu_count() or 1)
    size = chunk_size or max(1, min(64, math.ceil(len(todo) / (4 * n_workers)))) if todo else 1
    chunks = [(key, g[k:k + size]) for key, g in groups.items() for k in range(0, len(g), size)]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(scenarios), initial=len(scenarios) - len(todo), unit="run", desc="ftsmc sweep")
    results: dict[str, dict[str, Any]] = dict(done)
    faults: list[str] = []

    def job(chunk):
        key, members = chunk
        paths = [str(out_dir / "runs" / f"{ids[i]}.npz") if (save_runs and out_dir is not None) else None
                 for i in members]
        return ([scenarios[i] for i in members], key, error_tol, sliding_tol, paths)

    def take(chunk, rows):
        members = chunk[1]
        _record(results, log, [(ids[i], scenarios[i], dicts[i], row) for i, row in zip(members, rows)], swept)
        if bar is not None:
            bar.update(len(members))

    if executor is None and n_workers > 1 and len(chunks) > 1:
        key, members = chunks[0]
        _warm_up(scenarios[members[0]], key)
    attempt = 0
    try:
        while chunks:
            lost = []
            with Jobs(run_chunk, [job(c) for c in chunks], executor=executor, workers=workers, window=window) as jobs:
                try:
                    for k, rows, exc in jobs:
                        if exc is None:
                            take(chunks[k], rows)
                        elif _is_fault(exc):
                            lost.append(chunks[k])
                            faults.append(f"{type(exc).__name__}: {exc}")
                        else:  # not a run's own error (those come back as rows): a bug or a pickling problem
                            take(chunks[k], [{"status": "failed", "error": f"{type(exc).__name__}: {exc}"}]
                                 * len(chunks[k][1]))
                except Exception as exc:
                    if not _is_fault(exc):
                        raise
                    # the machinery itself is gone (e.g. the scheduler): keep what finished, stop
                    faults.append(f"{type(exc).__name__}: {exc}")
                    try:
                        for k, rows, _ in jobs.drain():
                            take(chunks[k], rows)
                    except Exception:  # noqa: BLE001 - nothing more can be had from it
                        pass
                    break
                except BaseException:
                    for k, rows, _ in jobs.drain():  # interrupted: log what finished, then stop
                        take(chunks[k], rows)
                    raise
            attempt += 1
            chunks = lost if attempt <= retries else []
    finally:
        if bar is not None:
            bar.close()
    table = SweepTable([_table_row(results[ids[i]], swept) for i in range(len(scenarios)) if ids[i] in results])
    table.unfinished = sum(1 for i in range(len(scenarios)) if ids[i] not in results)
    table.faults = faults
    if out_dir is not None:
        atomic_write_text(out_dir / "table.csv", table.to_csv())
    return table


def _record(results, log: Path | None, entries: list[tuple[str, Scenario, dict[str, Any], dict[str, Any]]],
            swept: list[str]) -> None:
    """Keep and log the rows of one finished chunk: one append and one fsync for all of them."""
    lines = []
    for rid, scn, d, row in entries:
        full = {"run_id": rid, "name": scn.name, **_swept_values(scn, swept, d), **row}
        results[rid] = full
        lines.append(json.dumps(full, default=float) + "\n")
    if log is not None and lines:
        with open(log, "a", encoding="utf-8") as fh:
            fh.write("".join(lines))
            fh.flush()
            os.fsync(fh.fileno())


def _table_row(full: dict[str, Any], swept: list[str]) -> dict[str, Any]:
    return {k: v for k, v in full.items() if not k.startswith("_")}


# ----------------------------------------------------------------------------- sweep files
def load_sweep(file: str | os.PathLike) -> tuple[Grid, dict[str, Any]]:
    """Read a sweep TOML: ``[base]`` (a scenario), ``[grid]`` (axes, Cartesian), optional ``[zip]``
    (lists of one length, taken together, crossed with the grid) and ``[options]``
    (``save_runs``, ``error_tol``, ``sliding_tol``, ``e0_direction``)."""
    p = Path(file)
    if not p.is_file():
        raise ScenarioError(str(p), "sweep file not found")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(str(p), f"malformed TOML: {exc}") from None
    unknown = sorted(set(data) - {"base", "grid", "zip", "options"})
    if unknown:
        raise ScenarioError(f"{p}: {unknown[0]}", "unknown table; expected [base], [grid], [zip], [options]")
    if "grid" not in data or not isinstance(data["grid"], dict) or not data["grid"]:
        raise ScenarioError(f"{p}: grid", "expected a [grid] table of field path = [values]")
    opts = data.get("options", {})
    known = {"save_runs", "error_tol", "sliding_tol", "e0_direction"}
    for k in opts:
        if k not in known:
            raise ScenarioError(f"{p}: options.{k}", f"unknown option; valid: {', '.join(sorted(known))}")
    for k in ("error_tol", "sliding_tol"):  # checked before anything runs
        v = opts.get(k, 1e-2)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0 and math.isfinite(v)):
            raise ScenarioError(f"{p}: options.{k}", f"expected a number > 0 [rad], got {v!r}")
    if not isinstance(opts.get("save_runs", False), bool):
        raise ScenarioError(f"{p}: options.save_runs", f"expected true or false, got {opts['save_runs']!r}")
    try:
        base = Scenario.from_dict(data.get("base", {}), "base")
        grid = Grid(base, dict(data["grid"]), opts.get("e0_direction"), dict(data.get("zip", {})))
        grid.scenarios()  # validate every combination before anything runs
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc.path}", str(exc).split(": ", 1)[-1]) from None
    return grid, {k: v for k, v in opts.items() if k != "e0_direction"}


__all__ = ["Grid", "SweepTable", "load_sweep", "run_id", "run_one", "sweep"]
