r"""Sweeps: many scenarios on any ``concurrent.futures.Executor`` — a local process pool by
default, or a Dask cluster (``dask.distributed.Client(address).get_executor()``).

A sweep is a base :class:`~ftsmc.scenarios.Scenario` and axes (field paths such as
``"params.alpha2"``, ``"q0"``, ``"seed"``, ``"mass_scale"``, or ``"e0_norm"``: the initial
tracking-error norm along ``e0_direction``), expanded lazily as a Cartesian grid; or any list of
scenarios. Each run is identified by a hash of its scenario, so re-running a sweep into the
same folder skips the runs already finished there (``results.jsonl``, appended one chunk at a
time and headed by the ftsmc version); a run that diverges or raises is recorded as failed with
its error and the sweep goes on; a fault of the machinery leaves its runs unfinished. The result
is one table (one row per run: the swept fields, status, warnings and the metrics), written as
``table.parquet`` (and ``table.csv`` for small sweeps) and returned as a :class:`SweepTable`.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import os
import time
import weakref
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from ._io import atomic_path, atomic_write_text
from ._pool import Jobs
from ._version import __version__
from .errors import FtsmcError, ParameterError, SweepLockedError, SweepVersionError
from .metrics import batch_metrics, late_start
from .scenarios import PER_RUN_FIELDS, Scenario, ScenarioError, read_toml, resolve_paths
from .verdict import DEFAULT_ERROR_TOL, batch_warnings


def run_id(scenario: Scenario | dict[str, Any]) -> str:
    """A stable id of a scenario (or of its :meth:`~ftsmc.Scenario.to_dict`): the first 16 hex
    digits of the SHA-1 of its canonical JSON."""
    d = scenario.to_dict() if isinstance(scenario, Scenario) else scenario
    text = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:16]


#: the most runs a sweep takes unless told otherwise (``max_runs``)
MAX_RUNS = 1_000_000


@dataclass
class Grid:
    """A Cartesian grid of scenarios around ``base``, expanded lazily (:meth:`points`).

    Args:
        base: the scenario every run starts from.
        axes: field path → list of values. ``"e0_norm"`` sets ``q0 = qd(t0) + e0_norm · u`` with
            ``u = e0_direction / ‖e0_direction‖`` (``e0_direction`` defaults to all ones).
        e0_direction: direction of the initial error for ``"e0_norm"``.
        zipped: field path → list of values, all of one length, taken together (one run per
            position) and crossed with ``axes``.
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
            raise ScenarioError(
                "zip",
                "expected lists of one common, non-zero length, "
                f"got lengths {[len(v) if isinstance(v, (list, tuple)) else v for v in self.zipped.values()]}",
            )
        both = set(self.axes) & set(self.zipped)
        if both:
            raise ScenarioError(f"zip.{sorted(both)[0]}", "is also a [grid] axis")
        self._base_dict = json.loads(json.dumps(self.base.to_dict()))  # plain JSON values

    @property
    def swept(self) -> list[str]:
        return list(self.axes) + list(self.zipped)

    def __len__(self) -> int:
        n = math.prod(len(v) for v in self.axes.values())
        return n * (len(next(iter(self.zipped.values()))) if self.zipped else 1)

    def _combos(self):
        names = list(self.axes)
        znames = list(self.zipped)
        zrows = list(zip(*(self.zipped[k] for k in znames))) if znames else [()]
        for combo in itertools.product(*(self.axes[k] for k in names)):
            for z in zrows:
                yield names + znames, tuple(combo) + tuple(z)

    def _dict(self, names: Sequence[str], combo: Sequence[Any]) -> dict[str, Any]:
        """The base's dict with the point's values set: a shallow copy, copied further only along
        the paths set (the rest is shared with the base and never changed)."""
        d = dict(self._base_dict)
        e0 = None
        for k, v in zip(names, combo):
            if k == "e0_norm":
                e0 = v
                continue
            keys = k.split(".")
            cur = d
            for key in keys[:-1]:
                nxt = cur.get(key)
                cur[key] = nxt = dict(nxt) if isinstance(nxt, dict) else ({} if nxt is None else nxt)
                if not isinstance(nxt, dict):
                    raise ScenarioError(k, f"{key} is not a table")
                cur = nxt
            cur[keys[-1]] = list(v) if isinstance(v, tuple) else v
        if e0 is not None:
            d["q0"] = self._q0_at_error(d["reference"], e0)
            d["name"] = (d.get("name", "") + " " if d.get("name") else "") + f"e0={e0:g}"
        return d

    def points(self) -> Iterator[tuple[dict[str, Any], dict[str, Any], Scenario | ScenarioError]]:
        """Lazily, in grid order: ``(swept values, scenario dict, Scenario)`` per point, or the
        :class:`ScenarioError` of a point whose combination of values is invalid."""
        # a grid of per-run fields only: each point checks those, the rest is the base's, checked once
        per_run = all(k == "e0_norm" or k.split(".")[0] in PER_RUN_FIELDS for k in self.swept)
        for names, combo in self._combos():
            values = dict(zip(names, combo))
            try:
                d = self._dict(names, combo)
                yield values, d, (self.base._vary(d, "grid") if per_run else Scenario.from_dict(d, "grid"))
            except ScenarioError as exc:
                yield values, {"grid": values}, exc

    def check(self) -> None:
        """Every value of every axis (and every row of ``zipped``) put into ``base`` alone and
        validated, so a bad value is refused before anything runs; costs the sum of the axes'
        lengths, not their product. (A point whose values are each valid but not together is
        recorded as a failed run, with its error, when the sweep reaches it.)"""
        zrows = list(zip(*self.zipped.values())) if self.zipped else []
        for k, values in self.axes.items():
            for i, v in enumerate(values):
                self._check_one([k], [v], f"grid.{k}[{i}]")
        for i, row in enumerate(zrows):
            self._check_one(list(self.zipped), list(row), f"zip[{i}]")

    def _check_one(self, names: list[str], values: list[Any], where: str) -> None:
        try:
            Scenario.from_dict(self._dict(names, values))
        except ScenarioError as exc:
            same = exc.path in names or exc.path.split(".")[0] in names  # the axis itself: named once
            raise ScenarioError(
                f"{where}: {exc.path}" if exc.path and not same else where,
                str(exc).split(": ", 1)[-1] if exc.path else str(exc),
            ) from None

    def scenarios(self) -> list[Scenario]:
        """Every point's scenario (the grid expanded at once; a sweep expands it lazily)."""
        out = []
        for _, _, scn in self.points():
            if isinstance(scn, ScenarioError):
                raise scn
            out.append(scn)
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


#: the metric columns of a row: per-joint lists, then scalars (None where a run failed)
LIST_METRICS = (
    "iae",
    "itae",
    "settling_time",
    "reaching_time",
    "peak_torque",
    "torque_energy",
    "torque_variation",
    "torque_hf_share",
)
SCALAR_METRICS = (
    "total_settling_time",
    "total_reaching_time",
    "peak_torque_max",
    "rms_error_late",
    "effort_excess",
    "effort_ratio_late",
    "saturated_share",
    "worst_torque_variation",
    "worst_torque_hf_share",
)
#: the most rows for which ``table.csv`` is written beside ``table.parquet``
CSV_MAX_ROWS = 10_000
#: the largest sweep for which the client loads the compiled kernels before its local pool forks
#: (each worker then inherits them instead of spending about a CPU-second loading them; beyond
#: this the saving is negligible and the client stays about 60 MB smaller without LLVM)
WARM_UP_MAX_RUNS = 20_000


class SweepTable:
    """One row per run: ``run_id``, ``name``, the swept fields, ``status`` (``ok`` / ``failed``),
    ``error``, ``warnings`` and the metrics (per-joint lists ``iae``, ``settling_time``, … and
    scalars), held as one typed, columnar ``pyarrow.Table`` (:attr:`arrow`)."""

    def __init__(self, arrow: Any = None, unfinished: int = 0, faults: list[str] | None = None) -> None:
        if isinstance(arrow, Path):  # a Parquet file: opened now (it stays readable if replaced), read when needed
            import pyarrow as pa
            import pyarrow.parquet as pq

            arrow = pq.ParquetFile(pa.memory_map(str(arrow)))
        self._arrow = arrow  # a pyarrow.Table, or an open ParquetFile
        #: runs left unfinished by faults of the machinery (not in the table; a rerun runs them)
        self.unfinished = unfinished
        #: the faults met (one line each)
        self.faults = list(faults or [])
        self._rows: list[dict[str, Any]] | None = None

    @property
    def arrow(self):
        """The table as a ``pyarrow.Table``."""
        import pyarrow as pa

        if self._arrow is None:
            self._arrow = pa.table({})
        elif not isinstance(self._arrow, pa.Table):
            self._arrow = self._arrow.read()
        return self._arrow

    def _columns(self, names: list[str]):
        """Just these columns (read from the file alone if the table is not loaded)."""
        if self._arrow is not None and not hasattr(self._arrow, "select"):
            return self._arrow.read(columns=names)
        return self.arrow.select(names)

    @property
    def rows(self) -> list[dict[str, Any]]:
        """The rows as dicts (lists for list columns, None for missing values)."""
        if self._rows is None:
            self._rows = self.arrow.to_pylist()
        return self._rows

    @property
    def columns(self) -> list[str]:
        if self._arrow is not None and not hasattr(self._arrow, "select"):
            return list(self._arrow.schema_arrow.names)
        return list(self.arrow.column_names)

    def column(self, name: str) -> np.ndarray:
        """A column as floats (nan where missing); a list column as a 2-D array padded with nan."""
        if name not in self.arrow.column_names:
            raise KeyError(f"no column {name!r}; columns: {', '.join(self.columns)}")
        values = self.arrow.column(name).to_pylist()
        if any(isinstance(v, list) for v in values):
            n = max((len(v) for v in values if isinstance(v, list)), default=0)
            return np.array(
                [
                    [np.nan if (not isinstance(v, list) or j >= len(v) or v[j] is None) else v[j] for j in range(n)]
                    for v in values
                ],
                dtype=float,
            )
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    def failed(self) -> list[dict[str, Any]]:
        """The rows of the runs that failed."""
        return [r for r in self.rows if r["status"] != "ok"]

    def count(self, status: str | None = None, *, warned: bool = False) -> int:
        """How many rows have ``status`` (any if None), and warnings if ``warned``."""
        if not len(self):
            return 0
        cols = self._columns(["status", "warnings"])
        pairs = zip(cols.column("status").to_pylist(), cols.column("warnings").to_pylist())
        return sum(1 for st, w in pairs if (status is None or st == status) and (not warned or w))

    def to_pandas(self):
        """The table as a ``pandas.DataFrame`` (needs pandas)."""
        return self.arrow.to_pandas()

    def to_csv(self) -> str:
        """CSV text, each list column ``x`` flattened into ``x_1``, ``x_2``, … (empty cells where
        a value is missing)."""
        import csv
        import io

        arrow = self.arrow
        header: list[str] = []
        cells: list[list[Any]] = []  # one list of cell values per CSV column
        for k in arrow.column_names:
            values = arrow.column(k).to_pylist()
            width = max((len(v) for v in values if isinstance(v, list)), default=-1)
            if width < 0:  # not a list column
                header.append(k)
                cells.append(values)
                continue
            for j in range(width):
                header.append(f"{k}_{j + 1}")
                cells.append([v[j] if isinstance(v, list) and j < len(v) else None for v in values])
        blank = lambda v: "" if v is None or (type(v) is float and v != v) else v  # noqa: E731 - nan, None: empty
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        w.writerows([blank(v) for v in row] for row in zip(*cells))
        return buf.getvalue()

    def __len__(self) -> int:
        if self._arrow is not None and not hasattr(self._arrow, "select"):
            return self._arrow.metadata.num_rows
        return self.arrow.num_rows

    def __repr__(self) -> str:
        n_bad = len(self) - self.count("ok")
        return (
            f"SweepTable({len(self)} runs: {len(self) - n_bad} ok, {n_bad} failed"
            + (f", {self.unfinished} unfinished" if self.unfinished else "")
            + ")"
        )


def run_one(
    spec: dict[str, Any], error_tol: float = 1e-2, sliding_tol: float = 1e-2, save_path: str | None = None
) -> dict[str, Any]:
    """Run one scenario (given as a dict, so it ships to any worker); never raises for a bad run."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"status": "ok", "error": ""}
    try:
        scn = Scenario.from_dict(spec)
        res = scn.run()
        row.update(_rows([res], error_tol, sliding_tol)[0])
        if save_path:
            res.save(save_path)
    except FtsmcError as exc:
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    except Exception as exc:  # a bug in a user's callable or in ftsmc: record it, go on
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}")
    row["_wall_s"] = time.perf_counter() - t0
    return row


def chunk_key(spec: dict[str, Any]) -> str:
    """Runs whose scenarios agree on everything but :data:`~ftsmc.scenarios.PER_RUN_FIELDS` (the fields a
    run of a chunk may have of its own) share one batched integration."""
    return json.dumps({k: v for k, v in spec.items() if k not in PER_RUN_FIELDS}, sort_keys=True, default=str)


#: (plant, nominal) per chunk key, built once per worker process (the 8 latest keys)
_ROBOTS: dict[str, tuple[Any, Any]] = {}


def _robots(key: str, scn: Scenario) -> tuple[Any, Any]:
    """(plant, nominal) of a chunk's scenarios (``scn`` any of them: they share what builds the
    robots), built once per worker process and chunk key."""
    got = _ROBOTS.get(key)
    if got is None:
        got = scn.robots()
        if len(_ROBOTS) >= 8:
            _ROBOTS.pop(next(iter(_ROBOTS)))
        _ROBOTS[key] = got
    return got


def _rows(results: list[Any], error_tol: float, sliding_tol: float) -> list[dict[str, Any]]:
    """The table's columns of results of one chunk (one plant, one time grid), computed for all runs
    at once (:func:`~ftsmc.metrics.batch_metrics`, :func:`~ftsmc.verdict.batch_warnings`): each
    run's are bitwise what :meth:`Result.metrics` and :func:`~ftsmc.verdict.run_warnings` give it alone.

    ``rms_error_late`` is the RMS tracking error over the second half of the run [rad];
    ``effort_excess`` the largest ``peak |τ| / effort limit − 1`` over the joints with a limit
    (0 within the limits, None without any); ``effort_ratio_late`` the largest ``|τ| / limit`` over
    the second half, the limit being the run's ``torque_limit`` where it has one, else the joint's
    URDF effort limit (1 where a clipped torque sat at its limit; None without limits);
    ``saturated_share`` the share of samples where some joint's torque sat at the run's
    ``torque_limit`` (None without one);
    ``worst_torque_variation`` and ``worst_torque_hf_share`` the largest per-joint chattering
    figures (:mod:`ftsmc.metrics`)."""
    first = results[0]
    t = np.asarray(first.t)
    if any(len(r.t) != len(t) or not np.array_equal(r.t, t) for r in results[1:]):
        return [_rows([r], error_tol, sliding_tol)[0] for r in results]  # not one time grid: each alone
    one = len(results) == 1
    E = first.e[None] if one else np.stack([r.e for r in results])
    TAU = first.tau[None] if one else np.stack([r.tau for r in results])
    m = batch_metrics(t, E, first.s[None] if one else np.stack([r.s for r in results]), TAU, error_tol, sliding_tol)
    k0 = late_start(t)
    late = E[:, k0:]
    late = (late * late).reshape(len(results), -1)  # each run's squares in one row: summed as one run's alone
    rms = np.sqrt(np.mean(late, axis=1)) if late.shape[1] else None
    effort = np.array(
        [np.nan if e is None else e for e in (first.meta.get("limits") or {}).get("effort", [])] or [np.nan] * first.nv,
        dtype=float,
    )
    ok = np.isfinite(effort) & (effort > 0)
    excess = np.max(m["peak_torque"][:, ok] / effort[ok] - 1.0, axis=1).tolist() if ok.any() else None
    lim = first.meta.get("torque_limit")
    bound = effort if lim is None else np.broadcast_to(np.asarray(lim, dtype=float), (first.nv,))
    has = np.isfinite(bound) & (bound > 0)
    late_ratio = (
        np.max(np.abs(TAU[:, k0:, has]).max(axis=1) / bound[has], axis=1).tolist()
        if has.any() and TAU.shape[1] > k0
        else None
    )
    saturated = (
        None
        if lim is None
        else np.mean(
            (np.abs(TAU) >= np.broadcast_to(np.asarray(lim, dtype=float), (first.nv,)) * (1 - 1e-12)).any(axis=2),
            axis=1,
        ).tolist()
    )
    hf = m["torque_hf_share"]
    worst_hf = np.where(np.isfinite(hf).all(axis=1), np.max(hf, axis=1), np.nan).tolist()
    worst_tv = np.max(m["torque_variation"], axis=1).tolist()
    warned = [r.warnings for r in results] if error_tol == DEFAULT_ERROR_TOL else batch_warnings(results, error_tol)
    lists = {k: m[k].tolist() for k in LIST_METRICS}
    totals = {k: np.max(m[k[len("total_") :]], axis=1).tolist() for k in ("total_settling_time", "total_reaching_time")}
    rows = []
    for b in range(len(results)):
        row: dict[str, Any] = {"status": "ok", "error": ""}
        row.update({k: [None if v != v else v for v in lists[k][b]] for k in LIST_METRICS})
        for k, v in totals.items():
            row[k] = None if v[b] != v[b] else v[b]
        row["peak_torque_max"] = max(lists["peak_torque"][b])
        row["rms_error_late"] = None if rms is None else float(rms[b])
        row["effort_excess"] = None if excess is None else float(max(0.0, excess[b]))
        row["effort_ratio_late"] = None if late_ratio is None else float(late_ratio[b])
        row["saturated_share"] = None if saturated is None else float(saturated[b])
        row["worst_torque_variation"] = None if worst_tv[b] != worst_tv[b] else float(worst_tv[b])
        row["worst_torque_hf_share"] = None if worst_hf[b] != worst_hf[b] else float(worst_hf[b])
        row["warnings"] = "; ".join(sorted({f"{w['kind']}:{w['joint']}" for w in warned[b]}))
        rows.append(row)
    return rows


def run_chunk(
    scns: list[Scenario],
    key: str,
    error_tol: float = 1e-2,
    sliding_tol: float = 1e-2,
    save_paths: Sequence[str | None] | None = None,
) -> list[dict[str, Any]]:
    """Run scenarios that share the :func:`chunk_key` ``key`` as one batch
    (:func:`ftsmc.simulate_batch`, bitwise the runs one by one), with the robot built once per
    worker; one row per run, never raising for a bad run (a chunk that cannot be built is run one
    by one, so each run's own error is recorded). The scenarios come validated from the client:
    they are not checked again, only their plugins imported."""
    from .controllers import CONTROLLERS, load_plugin
    from .simulate import simulate_batch

    save_paths = list(save_paths or [None] * len(scns))
    t0 = time.perf_counter()
    try:
        for plugin in scns[0].plugins:
            load_plugin(plugin)
        plant, nominal = _robots(key, scns[0])
        ref, kw = scns[0].inputs()
        ctrls = [CONTROLLERS[s.controller](nominal, s._params) for s in scns]  # type: ignore[attr-defined]  # params validated by the client
        dq0s = (
            None
            if all(s.dq0 is None for s in scns)
            else [s.dq0 if s.dq0 is not None else [0.0] * len(s.q0) for s in scns]
        )
        results = simulate_batch(
            plant,
            ctrls,
            ref,
            [list(s.q0) for s in scns],
            dq0s,
            seeds=[s.seed for s in scns],
            options=kw["options"],
            disturbance=kw["disturbance"],
        )
    except Exception:  # noqa: BLE001 - each run then says what is wrong with it
        return [run_one(s.to_dict(), error_tol, sliding_tol, p) for s, p in zip(scns, save_paths)]
    ran = [r for r in results if not isinstance(r, BaseException)]
    done = iter(_rows(ran, error_tol, sliding_tol) if ran else [])
    wall = (time.perf_counter() - t0) / len(scns)
    rows = []
    for scn, res, path in zip(scns, results, save_paths):
        if isinstance(res, BaseException):
            row = {"status": "failed", "error": f"{type(res).__name__}: {res}"}
        else:
            row = next(done)
            if path:
                res.meta["scenario"] = scn.to_dict()
                try:
                    res.save(path)
                except OSError as exc:
                    row = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
        row["_wall_s"] = wall  # type: ignore[assignment]
        rows.append(row)
    return rows


def _warm_up(scn: Scenario, key: str) -> None:
    """Load what a chunk of ``scn``'s kind needs (plugins, robots, numba and the law's compiled kernel,
    the compiled loop) in this process, so that the workers of a local pool forked after it inherit it
    instead of each loading it again."""
    from .controllers import load_plugin, make_controller
    from .options import RunOptions
    from .simulate import simulate_batch

    try:
        for plugin in scn.plugins:
            load_plugin(plugin)
        plant, nominal = _robots(key, scn)
        ctrl = make_controller(scn.controller, nominal, **scn.params)
        ref, kw = scn.inputs()
        simulate_batch(
            plant,
            [ctrl, ctrl],
            ref,
            [list(scn.q0)] * 2,
            options=RunOptions(T=scn.dt, dt=scn.dt),
            disturbance=kw["disturbance"],
        )
    except Exception:  # noqa: BLE001 - only a head start; the chunks say what is wrong
        pass


_NUMBER = (int, float)


def _well_typed(rec: dict[str, Any]) -> bool:
    """A log line's run id, status and metrics have the table's types (numbers or null, lists of them)."""
    if not isinstance(rec["run_id"], str) or not isinstance(rec.get("status"), str):
        return False
    for k in LIST_METRICS:
        v = rec.get(k)
        if v is not None and not (
            isinstance(v, list) and all(x is None or (isinstance(x, _NUMBER) and not isinstance(x, bool)) for x in v)
        ):
            return False
    for k in SCALAR_METRICS:
        v = rec.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, _NUMBER)):
            return False
    return True


class _Log:
    """``results.jsonl``: a header line naming the ftsmc version that wrote what follows, then one
    line per finished run, appended (and fsynced) once per chunk. Only each run's id, the byte
    offset of its latest line and its status are kept in memory; the rows themselves are read back
    (:meth:`row`) when the table is built."""

    def __init__(self, path: Path | None, *, allow_version_change: bool = False) -> None:
        self.path = path
        self.latest: dict[str, int] = {}  # run id -> 2 * (byte offset of its latest line) + (1 if ok)
        self.rows: dict[str, dict[str, Any]] = {}  # with no file: the rows themselves
        self.size = 0
        if path is None:
            return
        versions = self._read()
        if versions and versions[-1] != __version__ and not allow_version_change:
            raise SweepVersionError(
                f"{path} was written by ftsmc {versions[-1]} and this is ftsmc {__version__}: resuming would "
                "mix rows of two versions in one table; choose another --out, or resume anyway with "
                "--allow-version-change (allow_version_change=True)"
            )
        if not versions or versions[-1] != __version__:
            self._append([{"ftsmc_version": __version__, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}])

    def _read(self) -> list[str]:
        """Read the log; a last line cut by an interrupted write is removed from the file (that run
        is redone, and the next record starts on a line of its own), a damaged or ill-typed line is
        skipped (its run is redone).
        Returns the versions its headers name."""
        versions: list[str] = []
        if not self.path.is_file():  # type: ignore[union-attr]
            return versions
        offset = 0
        with open(self.path, "rb") as fh:  # type: ignore[arg-type]
            for line in fh:
                if not line.endswith(b"\n"):
                    break
                try:
                    rec = json.loads(line)
                except (json.JSONDecodeError, UnicodeDecodeError):
                    rec = None
                if isinstance(rec, dict) and "run_id" in rec:
                    if _well_typed(rec):  # a hand-edited line of the wrong types is skipped: its run is redone
                        self.latest[rec["run_id"]] = 2 * offset + (rec.get("status") == "ok")
                elif isinstance(rec, dict) and "ftsmc_version" in rec:
                    versions.append(str(rec["ftsmc_version"]))
                offset += len(line)
        if offset != self.path.stat().st_size:  # type: ignore[union-attr]
            with open(self.path, "r+b") as fh:  # type: ignore[arg-type]
                fh.truncate(offset)
        self.size = offset
        return versions

    def done(self, rid: str, retry_failed: bool) -> bool:
        got = self.latest.get(rid)
        return got is not None and (got & 1 == 1 or not retry_failed)

    def _append(self, records: list[dict[str, Any]]) -> list[int]:
        """Append records (one fsync); the byte offset of each."""
        data = [(json.dumps(r, default=float) + "\n").encode() for r in records]
        with open(self.path, "ab") as fh:  # type: ignore[arg-type]
            fh.write(b"".join(data))
            fh.flush()
            os.fsync(fh.fileno())
        offsets = list(itertools.accumulate((len(x) for x in data[:-1]), initial=self.size))
        self.size += sum(len(x) for x in data)
        return offsets

    def record(self, rows: list[dict[str, Any]]) -> None:
        """Log the rows of one finished chunk."""
        if self.path is None:
            for r in rows:
                self.latest[r["run_id"]] = int(r["status"] == "ok")
                self.rows[r["run_id"]] = r
            return
        for r, off in zip(rows, self._append(rows)):
            self.latest[r["run_id"]] = 2 * off + (r["status"] == "ok")

    @contextlib.contextmanager
    def lines(self):
        """Within it, ``self.line(run_id)`` is the run's latest line as bytes (None if none)."""
        if self.path is None:
            self.line = lambda rid: (
                (json.dumps(self.rows[rid], default=float) + "\n").encode() if rid in self.rows else None
            )
            yield
            return
        with open(self.path, "rb") as fh:

            def line(rid: str) -> bytes | None:
                got = self.latest.get(rid)
                if got is None:
                    return None
                fh.seek(got >> 1)
                return fh.readline()

            self.line = line
            yield


#: the lock files this process holds open (their locks are not a forked child's: see _lock)
_HELD_LOCKS: "weakref.WeakSet[Any]" = weakref.WeakSet()


def _drop_inherited_locks() -> None:
    """In a forked child (a pool's worker started during a sweep): close the lock files it inherited,
    so that the lock is released when the sweep that took it ends, not when the worker does."""
    for fh in list(_HELD_LOCKS):
        try:
            fh.close()
        except OSError:
            pass
    _HELD_LOCKS.clear()


os.register_at_fork(after_in_child=_drop_inherited_locks)


def _lock(out_dir: Path):
    """An exclusive lock on ``out_dir/.lock`` for the sweep's life (released by the OS if it dies;
    never held by the processes it forks)."""
    import fcntl

    fh = open(out_dir / ".lock", "a+")
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip() or "?"
        fh.close()
        raise SweepLockedError(
            f"another sweep (pid {holder}) is writing into {out_dir}; wait for it to finish or choose another --out"
        ) from None
    fh.seek(0)
    fh.truncate()
    fh.write(str(os.getpid()))
    fh.flush()
    _HELD_LOCKS.add(fh)
    return fh


#: exceptions of the machinery, not of a run: the run stays unfinished and is retried or resumed
def _is_fault(exc: BaseException) -> bool:
    from concurrent.futures import CancelledError
    from concurrent.futures.process import BrokenProcessPool

    name = type(exc).__name__
    return isinstance(
        exc, (CancelledError, BrokenProcessPool, TimeoutError, ConnectionError, OSError, EOFError)
    ) or name in (
        "KilledWorker",
        "CommClosedError",
        "FutureCancelledError",
        "WorkerError",
        "TimeoutError",
        "ClosedClientError",
        "StreamClosedError",
    )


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
            _warm_up(first[1][0][3], first[0])  # before the pool forks, so its workers inherit it
            source = itertools.chain([first], source)
    attempt = 0
    try:
        while True:
            lost: list = []
            inflight: dict[int, tuple[str, list]] = {}
            with Jobs(run_chunk, jobs(source, inflight), executor=executor, workers=workers, window=window) as run:
                try:
                    for k, rows, exc in run:
                        chunk = inflight.pop(k)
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
                            record(inflight.pop(k)[1], rows)
                    finally:  # even on a second interrupt: stop the pool now, drop what it did not finish
                        run.kill()
                        if save_runs and out_dir is not None:
                            for _, members in inflight.values():
                                for rid, *_ in members:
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


def _schema(swept: list[str], values: dict[str, list[Any]]):
    """The table's columns and types: the swept fields typed from their values by Arrow's JSON
    reader (JSON text where one column would mix lists and numbers), then the fixed ones."""
    import io

    import pyarrow as pa
    import pyarrow.json as pj

    fields = [pa.field("run_id", pa.string()), pa.field("name", pa.string())]
    text = set()
    for k in swept:
        t = pa.float64()
        if k != "e0_norm":
            block = "".join(json.dumps({"v": v}, default=float) + "\n" for v in values.get(k, [])).encode()
            try:
                t = (
                    pj.read_json(
                        io.BytesIO(block), read_options=pj.ReadOptions(use_threads=False, block_size=len(block) + 1)
                    )
                    .schema.field("v")
                    .type
                    if block
                    else pa.float64()
                )
            except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError, KeyError):
                t = pa.string()
                text.add(k)
            if pa.types.is_null(t):
                t = pa.float64()
            if pa.types.is_struct(t):  # a table of values (e.g. a reference): kept as JSON text
                t = pa.string()
                text.add(k)
        fields.append(pa.field(k, t))
    fields += [pa.field(k, pa.string()) for k in ("status", "error", "warnings")]
    fields += [pa.field(k, pa.list_(pa.float64())) for k in LIST_METRICS]
    fields += [pa.field(k, pa.float64()) for k in SCALAR_METRICS]
    return pa.schema(fields), text


def _batches(ids: Iterable[str], log: "_Log", schema, text: set[str], size: int = 1024):
    """The latest rows of ``ids`` (in that order) as record batches of ``schema``: parsed by
    Arrow's JSON reader straight from the log's lines; in Python where a column holds JSON text
    or a block does not fit the schema."""
    import io

    import pyarrow as pa
    import pyarrow.json as pj

    names = schema.names
    opts = pj.ParseOptions(explicit_schema=schema, unexpected_field_behavior="ignore")

    def python(lines: list[bytes]):
        rows = []
        for line in lines:
            r = json.loads(line)
            for k in text:
                if r.get(k) is not None and not isinstance(r[k], str):
                    r[k] = json.dumps(r[k], default=float)
            rows.append({k: r.get(k) for k in names})
        return pa.RecordBatch.from_pylist(rows, schema=schema)

    def batch(lines: list[bytes]):
        if text:
            return python(lines)
        block = b"".join(lines)
        try:
            t = pj.read_json(
                io.BytesIO(block),
                read_options=pj.ReadOptions(use_threads=False, block_size=len(block) + 1),
                parse_options=opts,
            )
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
            return python(lines)
        return t.combine_chunks().to_batches()[0] if t.num_rows else python(lines)

    pending: list[bytes] = []
    for rid in ids:
        line = log.line(rid)
        if line is None:
            continue
        pending.append(line)
        if len(pending) >= size:
            yield batch(pending)
            pending = []
    if pending:
        yield batch(pending)


def _build_table(log: _Log, index_of: dict[str, None], schema, text: set[str], out_dir: Path | None):
    """The grid's runs, each its latest row, in grid order: streamed batch by batch into
    ``table.parquet`` when there is a folder (the table then reads it when first asked), so the
    rows never sit in memory all at once; gathered in memory otherwise."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    with log.lines():
        if out_dir is None:
            return pa.Table.from_batches(list(_batches(index_of, log, schema, text)), schema=schema)
        with atomic_path(out_dir / "table.parquet") as tmp:
            with pq.ParquetWriter(tmp, schema) as writer:
                for batch in _batches(index_of, log, schema, text):
                    writer.write_batch(batch)
    return out_dir / "table.parquet"


def _write_csv(table: SweepTable, out_dir: Path) -> None:
    """``table.csv`` for up to :data:`CSV_MAX_ROWS` rows (a larger sweep removes a smaller one's,
    which would no longer match the table)."""
    if len(table) <= CSV_MAX_ROWS:
        atomic_write_text(out_dir / "table.csv", table.to_csv())
    else:
        (out_dir / "table.csv").unlink(missing_ok=True)


# ----------------------------------------------------------------------------- sweep files
def load_sweep(file: str | os.PathLike) -> tuple[Grid, dict[str, Any]]:
    """Read a sweep TOML: ``[base]`` (a scenario), ``[grid]`` (axes, Cartesian), optional ``[zip]``
    (lists of one length, taken together, crossed with the grid) and ``[options]``
    (``save_runs``, ``error_tol``, ``sliding_tol``, ``e0_direction``)."""
    p, data = read_toml(file, "sweep file")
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
        base = Scenario.from_dict(resolve_paths(data.get("base", {}), p.parent.resolve()), "base")
        grid = Grid(base, dict(data["grid"]), opts.get("e0_direction"), dict(data.get("zip", {})))
        grid.check()  # every value validated before anything runs
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc.path}", str(exc).split(": ", 1)[-1]) from None
    return grid, {k: v for k, v in opts.items() if k != "e0_direction"}


__all__ = ["Grid", "SweepLockedError", "SweepTable", "SweepVersionError", "load_sweep", "run_id", "run_one", "sweep"]
