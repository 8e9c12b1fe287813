"""Running Section 5: each case in a worker, the report gathered, its files written."""

from __future__ import annotations

import json
import math
import os
import time
from concurrent.futures import Executor
from pathlib import Path
from typing import Iterable

import numpy as np

from .._io import atomic_write_text, staged_folder
from .._pool import run_jobs
from ..errors import FtsmcError, ParameterError, UnknownNameError
from ..results import Result
from ..scenarios import Scenario
from ..verdict import run_warnings
from .claims import evaluate
from .experiments import COMPARISON, ERROR_TOL, FINE_TOL, SECTIONS, SLIDING_TOL, experiments, figure1_motions
from .records import CaseOutcome, PaperReport
from .report import write_tables


def run_case(section: str, case: str, scenario: Scenario, plot_dt: float = 1e-3) -> CaseOutcome:
    """Run one case; a diverged or failed run is recorded, not raised (top level: picklable)."""
    t0 = time.perf_counter()
    try:
        res = scenario.run()
    except FtsmcError as exc:
        return CaseOutcome(
            section, case, scenario, error=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0
        )
    m = res.metrics(ERROR_TOL, SLIDING_TOL).to_dict()
    fine = res.metrics(FINE_TOL, FINE_TOL)
    late = res.t >= 3.0
    steady = np.max(np.abs(res.e[late]), axis=0).tolist() if late.any() else None
    rms = np.sqrt(np.mean(res.e[late] ** 2, axis=0)).tolist() if late.any() else None
    k = max(1, int(round(plot_dt / scenario.dt)))
    idx = np.unique(np.r_[np.arange(0, len(res.t), k), len(res.t) - 1])
    small = Result(
        **{a: getattr(res, a)[idx] for a in ("t", "q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc")},
        meta=res.meta,
        warnings=run_warnings(res, ERROR_TOL),
    )
    small.meta["decimated_every"] = k
    return CaseOutcome(
        section,
        case,
        scenario,
        metrics=m,
        fine={"settling_time": fine.settling_time, "reaching_time": fine.reaching_time},
        steady_max_error=steady,
        steady_rms_error=rms,
        result=small,
        wall_s=time.perf_counter() - t0,
    )


def _check_only(only: Iterable[str] | str | None) -> list[str]:
    if only is None:
        return list(SECTIONS)
    items = [only] if isinstance(only, str) else list(only)
    for s in items:
        if s not in SECTIONS:
            raise UnknownNameError("section", s, SECTIONS)
    return [s for s in SECTIONS if s in items]


def reproduce(
    out: str | os.PathLike = "results/paper",
    only: Iterable[str] | str | None = None,
    dt: float = 1e-4,
    T: float = 6.0,
    workers: int | None = None,
    executor: Executor | None = None,
    progress: bool = True,
) -> PaperReport:
    """Run Section 5 and write its figures, Table 1, claims and bounds into ``out``.

    Args:
        out: output folder (created).
        only: a section or list of sections among ``fig1, 5.1, 5.2, 5.3, 5.4`` (default all).
        dt: RK4 step [s] (the paper's runs use 1e-4; I3 diverges at 1e-3).
        T: horizon [s] (6 s in the paper; shorter only for tests).
        workers: processes to use (default: up to 2); 1 runs in this process.
        executor: any ``concurrent.futures.Executor`` to use instead.
        progress: show a progress bar.
    """
    sections = _check_only(only)
    if not (isinstance(dt, (int, float)) and not isinstance(dt, bool) and math.isfinite(dt) and 0 < dt <= 0.01):
        raise ParameterError("dt", "lie in (0, 0.01] [s]", dt)
    if not (isinstance(T, (int, float)) and not isinstance(T, bool) and math.isfinite(T) and 0 < T <= 60):
        raise ParameterError("T", "lie in (0, 60] [s]", T)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ParameterError("workers", "be an integer >= 1", workers)
    out = Path(out)
    with staged_folder(out) as stage:  # any kill leaves the old set of outputs or the new one, never a mix
        report = _reproduce(stage, sections, dt, T, workers, executor, progress)
    report.files = [out / Path(f).relative_to(stage) for f in report.files]
    report.out = out
    return report


def _reproduce(out: Path, sections, dt: float, T: float, workers, executor, progress) -> PaperReport:
    """:func:`reproduce`'s work, every file written into ``out`` (the staging folder)."""
    from ..viz import paper_figures

    t_start = time.perf_counter()
    report = PaperReport(out=out)
    exps = experiments(dt=dt, T=T)
    jobs = [(sec, case, sc) for sec in sections if sec in exps for case, sc in exps[sec].items()]
    total = len(jobs) + (1 if "fig1" in sections else 0)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=total, unit="run", desc="ftsmc paper")
    if "fig1" in sections:
        motions = figure1_motions(T=min(4.0, T), dt=dt)
        report.files.append(paper_figures.figure1(motions, out / "fig01.png"))
        report.outcomes["fig1"] = {}
        report.fig1 = motions
        if bar is not None:
            bar.update(1)
    results = []
    try:
        for _, oc, exc in run_jobs(run_case, jobs, executor=executor, workers=workers):
            if exc is not None:
                raise exc
            results.append(oc)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    for oc in results:
        report.outcomes.setdefault(oc.section, {})[oc.case] = oc
    # keep the paper's order of cases
    for sec in list(report.outcomes):
        if sec in exps:
            report.outcomes[sec] = {c: report.outcomes[sec][c] for c in exps[sec] if c in report.outcomes[sec]}
    runs_dir = out / "runs"
    for sec, cases in report.outcomes.items():
        for case, oc in cases.items():
            if oc.result is not None:
                report.files.append(oc.result.save(runs_dir / f"{sec.replace('.', '_')}_{case}.npz"))
    report.files += paper_figures.section_figures(report.outcomes, out, COMPARISON)
    evaluate(report, sections)
    write_tables(report)
    report.wall_s = time.perf_counter() - t_start
    report.files.append(
        atomic_write_text(
            out / "summary.json",
            json.dumps(
                {
                    "wall_s": report.wall_s,
                    "dt": dt,
                    "T": T,
                    "sections": sections,
                    "claims_passed": report.n_passed,
                    "claims_total": len(report.claims),
                    "runs": {
                        f"{s} {c}": {
                            "wall_s": oc.wall_s,
                            "error": oc.error,
                            "warnings": oc.result.warnings if oc.result is not None else None,
                        }
                        for s, cs in report.outcomes.items()
                        for c, oc in cs.items()
                    },
                },
                indent=2,
            )
            + "\n",
        )
    )
    return report
