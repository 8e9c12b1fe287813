r"""How a sweep's runs execute: one run (:func:`run_one`), a batched chunk of runs on one robot
(:func:`run_chunk`, what a worker does), the rows they give, and which exceptions are faults of the
machinery rather than of a run.
"""

from __future__ import annotations

import json
import time
from typing import Any, Sequence

import numpy as np

from ..errors import FtsmcError
from ..metrics import batch_metrics, late_start
from ..metrics import rms as rms_over_time
from ..scenarios import PER_RUN_FIELDS, Scenario
from ..verdict import DEFAULT_ERROR_TOL, batch_warnings, joint_limits
from .table import LIST_METRICS, warnings_text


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


#: (plant, nominal) per :meth:`Scenario.robots_key`, built once per worker process (the 8 latest keys:
#: a tune's ten cases share two, where their chunk keys are ten)
_ROBOTS: dict[str, tuple[Any, Any]] = {}


def _robots(scn: Scenario) -> tuple[Any, Any]:
    """(plant, nominal) of a chunk's scenarios (``scn`` any of them: they share what builds the
    robots), built once per worker process and robots key."""
    rkey = scn.robots_key()
    got = _ROBOTS.pop(rkey, None)
    if got is None:
        got = scn.robots()
        if len(_ROBOTS) >= 8:
            _ROBOTS.pop(next(iter(_ROBOTS)))
    _ROBOTS[rkey] = got  # the latest used last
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
    figures (:mod:`ftsmc.metrics`); ``velocity_error_rms_max`` the largest per-joint RMS error of the
    velocity estimate (``Metrics.velocity_error_rms``; None for measured q̇).

    The limits over the **whole run** (every logged sample, the start included), each None where no joint
    has that limit: ``effort_ratio`` the largest ``|τ| / limit`` (the limit as for ``effort_ratio_late``;
    1 where a clipped torque reached it), ``velocity_ratio`` the largest ``|q̇| / velocity limit``,
    ``position_excess`` the farthest a joint went outside its position range [rad] (0 within); and
    ``effort_until``, ``velocity_until``, ``position_until`` the last time [s, from the run's start] at
    which some joint was at or beyond that limit (None: never), so that a judge can allow a start-up
    transient (``ftsmc tune --allow-startup``). Which joints: the run's warnings."""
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
    effort = joint_limits(first.meta, "effort", first.nv)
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
    whole = _whole_run_limits(results, t, TAU, bound, has)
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
        est = results[b].dq_est
        row["velocity_error_rms_max"] = None if est is None else float(np.max(rms_over_time(t, est - results[b].dq)))
        row.update({k: v[b] for k, v in whole.items()})
        row["warnings"] = warnings_text(warned[b])
        rows.append(row)
    return rows


def _whole_run_limits(results, t: np.ndarray, TAU: np.ndarray, bound: np.ndarray, has: np.ndarray):
    """The whole-run limit columns of :func:`_rows` (its docstring), one list per column, a value per run."""
    n = len(results)
    rel = t - t[0]
    out: dict[str, list[Any]] = {}

    def last_time(mask: np.ndarray) -> list[Any]:  # mask (runs, samples): the last sample flagged, per run
        any_ = np.asarray(mask.any(axis=1))
        last = mask.shape[1] - 1 - np.argmax(mask[:, ::-1], axis=1)
        return [float(rel[last[b]]) if any_[b] else None for b in range(n)]

    if has.any():
        ratio = np.abs(TAU[:, :, has]) / bound[has]
        out["effort_ratio"] = ratio.max(axis=(1, 2)).tolist()
        out["effort_until"] = last_time((ratio >= 1.0 - 1e-9).any(axis=2))
    else:
        out["effort_ratio"] = out["effort_until"] = [None] * n
    meta, nv = results[0].meta, results[0].nv
    vel = joint_limits(meta, "velocity", nv)
    fin = np.isfinite(vel) & (vel > 0)
    if fin.any():
        DQ = results[0].dq[None] if n == 1 else np.stack([r.dq for r in results])
        speed = np.abs(DQ[:, :, fin]) / vel[fin]
        out["velocity_ratio"] = speed.max(axis=(1, 2)).tolist()
        out["velocity_until"] = last_time((speed > 1.0).any(axis=2))
    else:
        out["velocity_ratio"] = out["velocity_until"] = [None] * n
    lower, upper = joint_limits(meta, "lower", nv), joint_limits(meta, "upper", nv)
    ranged = np.isfinite(lower) | np.isfinite(upper)
    lower, upper = np.where(np.isnan(lower), -np.inf, lower), np.where(np.isnan(upper), np.inf, upper)
    if ranged.any():
        Q = results[0].q[None] if n == 1 else np.stack([r.q for r in results])
        Q = Q[:, :, ranged]
        excess = np.maximum(np.maximum(lower[ranged] - Q, Q - upper[ranged]), 0.0)
        out["position_excess"] = excess.max(axis=(1, 2)).tolist()
        out["position_until"] = last_time((excess > 0).any(axis=2))
    else:
        out["position_excess"] = out["position_until"] = [None] * n
    return out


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
    from ..controllers import CONTROLLERS, load_plugin
    from ..simulate import simulate_batch

    save_paths = list(save_paths or [None] * len(scns))
    t0 = time.perf_counter()
    try:
        for plugin in scns[0].plugins:
            load_plugin(plugin)
        plant, nominal = _robots(scns[0])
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


def _warm_up(scn: Scenario) -> None:
    """Load what a chunk of ``scn``'s kind needs (plugins, robots, numba and the law's compiled kernel,
    the compiled loop) in this process, so that the workers of a local pool forked after it inherit it
    instead of each loading it again."""
    from ..controllers import load_plugin, make_controller
    from ..options import RunOptions
    from ..simulate import simulate_batch

    try:
        for plugin in scn.plugins:
            load_plugin(plugin)
        plant, nominal = _robots(scn)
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


__all__ = ["chunk_key", "run_chunk", "run_one"]
