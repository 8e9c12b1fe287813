r"""Section 5 of the source paper as data, and its reproduction: Figures 1–13, Table 1, claims.

:func:`experiments` gives every run of Section 5 as a :class:`~ftsmc.scenarios.Scenario`;
:func:`reproduce` runs them (in parallel processes), writes the figures, ``table1.csv`` /
``table1.md``, ``claims.json`` / ``claims.md`` and ``bounds.csv``, and returns a
:class:`PaperReport`. ``ftsmc paper`` is a thin layer over it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from concurrent.futures import Executor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Literal

import numpy as np

from ._io import atomic_write_text, csv_text, json_ready
from ._pool import run_jobs
from .bounds import theorem1_bound, theorem2_bound
from .controllers import ANFNFSMCParams
from .errors import FtsmcError, ParameterError, UnknownNameError
from .scenarios import Scenario
from .results import Result
from .verdict import run_warnings
from .surfaces import FNFSM, NFNFSM, NFSM, sliding_motion

Section = Literal["fig1", "5.1", "5.2", "5.3", "5.4"]
SECTIONS: tuple[str, ...] = ("fig1", "5.1", "5.2", "5.3", "5.4")

INITIAL_STATES = {"I1": (1.0, 1.0), "I2": (2.5, -0.5), "I3": (6.0, 5.0), "I4": (-2.0, 3.0)}
DESIRED = {"D1": 1.25, "D2": 2.0, "D3": 3.0, "D4": 5.0}
PARAMETER_SETS: dict[str, dict[str, float]] = {
    "P1": {},
    "P2": {"r1": 2.5, "phi1": 0.55, "r2": 3.0, "phi2": 0.55},
    "P3": {"alpha1": 2.0, "c1": 2.0},
    "P4": {"alpha2": 8.0, "c2": 8.0},
}
COMPARISON = {"controller1": "Controller 1", "controller2": "Controller 2", "controller3": "Controller 3",
              "proposed": "Proposed controller"}
_KIND = {"controller1": "controller1", "controller2": "controller2", "controller3": "controller3",
         "proposed": "anfnfsmc"}
#: Table 1 of the paper: (controller, joint) -> (IAE, ITAE)
TABLE1: dict[tuple[str, int], tuple[float, float]] = {
    ("controller1", 1): (1.1377, 0.6199), ("controller1", 2): (0.9725, 0.5155),
    ("controller2", 1): (0.9569, 0.5091), ("controller2", 2): (0.8429, 0.4496),
    ("controller3", 1): (1.1660, 0.6402), ("controller3", 2): (1.2657, 0.7525),
    ("proposed", 1): (0.6842, 0.2555), ("proposed", 2): (0.6009, 0.2208),
}
#: A tracking error or sliding variable counts as converged once it stays within this band [rad].
ERROR_TOL = 1e-2
SLIDING_TOL = 1e-2
#: A finer band, reported beside the claims (not used for pass/fail).
FINE_TOL = 1e-3
#: Figure 1: a sliding motion x1(t) from x1(0) = 5 counts as converged once |x1| <= this.
FIG1_TOL = 1e-2
TABLE1_RTOL = 0.10


def experiments(dt: float = 1e-4, T: float = 6.0) -> dict[str, dict[str, Scenario]]:
    """Every closed-loop run of Section 5, by section and case label."""
    base = Scenario(robot="two_link", controller="anfnfsmc", q0=(2.0, 0.5), T=T, dt=dt,
                    reference={"kind": "paper_exponential", "k": 1.25}, disturbance={"kind": "paper"})
    out: dict[str, dict[str, Scenario]] = {
        "5.1": {k: base.replace(q0=q0, name=f"5.1 {k}") for k, q0 in INITIAL_STATES.items()},
        "5.2": {k: base.replace(q0=(1.5, 1.0), reference={"kind": "paper_exponential", "k": kk}, name=f"5.2 {k}")
                for k, kk in DESIRED.items()},
        "5.3": {k: base.replace(q0=(1.5, 1.5), params=dict(p), name=f"5.3 {k}") for k, p in PARAMETER_SETS.items()},
        "5.4": {k: base.replace(controller=_KIND[k], name=f"5.4 {k}") for k in COMPARISON},
    }
    return out


def theorem_bounds(params: dict[str, float] | None = None, n: int = 2) -> dict[str, float]:
    """Theorem 1 and Theorem 2 (θ = 1) bounds [s] for a parameter set (P1 defaults)."""
    p = ANFNFSMCParams(**(params or {}))
    args = (p.alpha1, p.c1, p.r1, p.phi1, p.alpha2, p.c2, p.r2, p.phi2)
    b1 = theorem1_bound(*args)
    b2 = theorem2_bound(*args, n=n, theta=1.0)
    return {"thm1_reaching": b1.reaching, "thm1_sliding": b1.sliding, "thm1_total": b1.total,
            "thm2_reaching": b2.reaching, "thm2_sliding": b2.sliding, "thm2_total": b2.total}


@dataclass
class CaseOutcome:
    """One run of Section 5: its metrics at full resolution and a decimated result for plots."""

    section: str
    case: str
    scenario: Scenario
    metrics: dict[str, Any] | None = None
    fine: dict[str, Any] | None = None
    steady_max_error: list[float] | None = None
    steady_rms_error: list[float] | None = None
    result: Result | None = None
    error: str | None = None
    wall_s: float = 0.0


def run_case(section: str, case: str, scenario: Scenario, plot_dt: float = 1e-3) -> CaseOutcome:
    """Run one case; a diverged or failed run is recorded, not raised (top level: picklable)."""
    t0 = time.perf_counter()
    try:
        res = scenario.run()
    except FtsmcError as exc:
        return CaseOutcome(section, case, scenario, error=f"{type(exc).__name__}: {exc}",
                           wall_s=time.perf_counter() - t0)
    m = res.metrics(ERROR_TOL, SLIDING_TOL).to_dict()
    fine = res.metrics(FINE_TOL, FINE_TOL)
    late = res.t >= 3.0
    steady = np.max(np.abs(res.e[late]), axis=0).tolist() if late.any() else None
    rms = np.sqrt(np.mean(res.e[late] ** 2, axis=0)).tolist() if late.any() else None
    k = max(1, int(round(plot_dt / scenario.dt)))
    idx = np.unique(np.r_[np.arange(0, len(res.t), k), len(res.t) - 1])
    small = Result(**{a: getattr(res, a)[idx] for a in ("t", "q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc")},
                   meta=res.meta, warnings=run_warnings(res, ERROR_TOL))
    small.meta["decimated_every"] = k
    return CaseOutcome(section, case, scenario, metrics=m,
                       fine={"settling_time": fine.settling_time, "reaching_time": fine.reaching_time},
                       steady_max_error=steady, steady_rms_error=rms, result=small, wall_s=time.perf_counter() - t0)


def figure1_motions(T: float = 4.0, dt: float = 1e-4) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Figure 1: x1(t) on each sliding surface from x1(0) = 5 with the paper's parameters."""
    surfaces = {"NFNFSM (proposed)": NFNFSM(1.0, 1.0, 2.0, 0.6), "NFSM [39]": NFSM(1.0, 1.0, 2.0, 0.6),
                "FNFSM [34]": FNFSM(1.0, 1.0, 2.0, 0.6, 0.01)}
    return {k: sliding_motion(s, 5.0, T=T, dt=dt) for k, s in surfaces.items()}


@dataclass
class PaperReport:
    """What :func:`reproduce` found and wrote."""

    out: Path
    outcomes: dict[str, dict[str, CaseOutcome]] = field(default_factory=dict)
    claims: list[dict[str, Any]] = field(default_factory=list)
    table1: list[dict[str, Any]] = field(default_factory=list)
    bounds: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    wall_s: float = 0.0
    #: Figure 1's sliding motions, label -> (t, x1), when "fig1" was run
    fig1: dict[str, tuple[np.ndarray, np.ndarray]] | None = None

    @property
    def n_passed(self) -> int:
        return sum(1 for c in self.claims if c["passed"])

    def summary(self) -> str:
        lines = [f"ftsmc paper: wrote {len(self.files)} files to {self.out} in {self.wall_s:.0f} s",
                 f"claims: {self.n_passed} of {len(self.claims)} passed"]
        for c in self.claims:
            lines.append(f"  [{'PASS' if c['passed'] else 'FAIL'}] {c['claim']}")
        runs = [o for cases in self.outcomes.values() for o in cases.values() if o.result is not None]
        warned = [(o, w) for o in runs for w in o.result.warnings]
        lines.append(f"warnings: {len(warned)} in {len(runs)} runs" if warned else f"warnings: none in {len(runs)} runs")
        for o, w in warned:
            lines.append(f"  {o.section} {o.case}: warning [{w['kind']}] {w['message']}")
        return "\n".join(lines)


def _check_only(only: Iterable[str] | str | None) -> list[str]:
    if only is None:
        return list(SECTIONS)
    items = [only] if isinstance(only, str) else list(only)
    for s in items:
        if s not in SECTIONS:
            raise UnknownNameError("section", s, SECTIONS)
    return [s for s in SECTIONS if s in items]


def reproduce(out: str | os.PathLike = "results/paper", only: Iterable[str] | str | None = None,
              dt: float = 1e-4, T: float = 6.0, workers: int | None = None,
              executor: Executor | None = None, progress: bool = True) -> PaperReport:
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
    from .viz import paper_figures

    sections = _check_only(only)
    if not (isinstance(dt, (int, float)) and not isinstance(dt, bool) and math.isfinite(dt) and 0 < dt <= 0.01):
        raise ParameterError("dt", "lie in (0, 0.01] [s]", dt)
    if not (isinstance(T, (int, float)) and not isinstance(T, bool) and math.isfinite(T) and 0 < T <= 60):
        raise ParameterError("T", "lie in (0, 60] [s]", T)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ParameterError("workers", "be an integer >= 1", workers)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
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
    _tables_and_claims(report, sections)
    report.wall_s = time.perf_counter() - t_start
    report.files.append(atomic_write_text(out / "summary.json", json.dumps(
        {"wall_s": report.wall_s, "dt": dt, "T": T, "sections": sections, "claims_passed": report.n_passed,
         "claims_total": len(report.claims),
         "runs": {f"{s} {c}": {"wall_s": oc.wall_s, "error": oc.error,
                               "warnings": oc.result.warnings if oc.result is not None else None}
                  for s, cs in report.outcomes.items() for c, oc in cs.items()}}, indent=2) + "\n"))
    return report


# ----------------------------------------------------------------------------- claims
def _rel(a: float, b: float) -> float:
    return (a - b) / b


def _fmt(x: Any) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "not converged"
    if x != 0 and abs(x) < 0.01:
        return f"{x:.2e}"
    return f"{x:.3f}"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _tables_and_claims(report: PaperReport, sections: list[str]) -> None:
    oc = report.outcomes
    claims = report.claims

    def add(claim: str, passed: bool, measured: Any, tolerance: str, section: str) -> None:
        claims.append({"claim": claim, "passed": bool(passed), "measured": measured, "tolerance": tolerance,
                       "section": section})

    def st(o: CaseOutcome) -> float:
        return math.nan if o.metrics is None else o.metrics["total_settling_time"]

    def rt(o: CaseOutcome) -> float:
        return math.nan if o.metrics is None else o.metrics["total_reaching_time"]

    def below(x: float, lim: float) -> bool:
        return (not math.isnan(x)) and x < lim

    tol_txt = f"|e_i| <= {ERROR_TOL:g} rad from then on; |s_i| <= {SLIDING_TOL:g} from then on"
    p1 = theorem_bounds()
    if "fig1" in sections and report.fig1 is not None:
        times = {}
        for k, (t, x) in report.fig1.items():
            idx = np.flatnonzero(np.abs(x) > FIG1_TOL)
            times[k] = float(t[idx[-1] + 1]) if idx.size and idx[-1] + 1 < len(t) else (
                float(t[0]) if not idx.size else math.nan)
        nf = times["NFNFSM (proposed)"]
        others = [v for k, v in times.items() if not k.startswith("NFNFSM")]
        add("Figure 1: on its sliding surface the NFNFSM converges faster than the NFSM and the FNFSM",
            below(nf, min([o if not math.isnan(o) else math.inf for o in others])),
            {"convergence_time_s": times}, f"|x1| <= {FIG1_TOL:g} from then on, x1(0) = 5", "fig1")
    if "5.1" in oc:
        c = oc["5.1"]
        s_t = {k: st(o) for k, o in c.items()}
        r_t = {k: rt(o) for k, o in c.items()}
        add("5.1: the tracking errors of I1–I4 converge within 2 s", all(below(v, 2.0) for v in s_t.values()),
            {"settling_time_s": s_t, "settling_time_s_at_1e-3": {k: _maxnan(o.fine, "settling_time") for k, o in c.items()},
             "errors": {k: o.error for k, o in c.items() if o.error}}, tol_txt, "5.1")
        add("5.1: the sliding variables of I1–I4 converge within 1 s", all(below(v, 1.0) for v in r_t.values()),
            {"reaching_time_s": r_t, "reaching_time_s_at_1e-3": {k: _maxnan(o.fine, "reaching_time") for k, o in c.items()}},
            tol_txt, "5.1")
        add(f"5.1: I1–I4 reach s = 0 within Theorem 2's Tr = {p1['thm2_reaching']:.3f} s and converge within "
            f"T = Tr + Ts = {p1['thm2_total']:.3f} s",
            all(below(r_t[k], p1["thm2_reaching"]) and below(s_t[k], p1["thm2_total"]) for k in c),
            {"reaching_time_s": r_t, "settling_time_s": s_t, "bounds_s": p1}, tol_txt, "5.1")
    if "5.2" in oc:
        c = oc["5.2"]
        s_t = {k: st(o) for k, o in c.items()}
        add(f"5.2: D1–D4 all converge within a bounded time (Theorem 2: T <= {p1['thm2_total']:.3f} s)",
            all(below(v, p1["thm2_total"]) for v in s_t.values()),
            {"settling_time_s": s_t, "reaching_time_s": {k: rt(o) for k, o in c.items()},
             "spread_s": _spread(s_t)}, tol_txt, "5.2")
    if "5.3" in oc:
        c = oc["5.3"]
        s_t = {k: st(o) for k, o in c.items()}
        r_t = {k: rt(o) for k, o in c.items()}
        if "P3" in s_t:
            add("5.3: P3 (larger α1, c1) has the shortest total convergence time",
                all(below(s_t["P3"], v if not math.isnan(v) else math.inf) for k, v in s_t.items() if k != "P3"),
                {"settling_time_s": s_t}, tol_txt, "5.3")
        if "P4" in r_t:
            add("5.3: P4 (larger α2, c2) has the shortest reaching time",
                all(below(r_t["P4"], v if not math.isnan(v) else math.inf) for k, v in r_t.items() if k != "P4"),
                {"reaching_time_s": r_t}, tol_txt, "5.3")
        bnd = {k: theorem_bounds(PARAMETER_SETS[k]) for k in c}
        add("5.3: each of P1–P4 reaches s = 0 within its Theorem 2 Tr and converges within Tr + Ts",
            all(below(r_t[k], bnd[k]["thm2_reaching"]) and below(s_t[k], bnd[k]["thm2_total"]) for k in c),
            {"reaching_time_s": r_t, "settling_time_s": s_t,
             "bounds_s": {k: {"Tr": b["thm2_reaching"], "T": b["thm2_total"]} for k, b in bnd.items()}},
            tol_txt, "5.3")
        for k in c:
            b = bnd[k]
            report.bounds.append({"set": k, "measured_reaching_s": r_t[k], "measured_settling_s": s_t[k],
                                  **{kk: round(v, 6) for kk, v in b.items()}})
    if "5.4" in oc:
        c = oc["5.4"]
        for ctrl in COMPARISON:
            if ctrl not in c or c[ctrl].metrics is None:
                continue
            m = c[ctrl].metrics
            for j in (1, 2):
                piae, pitae = TABLE1[(ctrl, j)]
                report.table1.append({"controller": ctrl, "joint": j, "iae": m["iae"][j - 1], "itae": m["itae"][j - 1],
                                      "paper_iae": piae, "paper_itae": pitae})
        rows = {(r["controller"], r["joint"]): r for r in report.table1}
        if all((k, j) in rows for k in COMPARISON for j in (1, 2)):
            best = {f"{col}_joint{j}": min(COMPARISON, key=lambda k: rows[(k, j)][col])
                    for col in ("iae", "itae") for j in (1, 2)}
            add("5.4 / Table 1: the proposed controller has the smallest IAE and ITAE on both joints",
                all(v == "proposed" for v in best.values()), {"best": best}, "strict minimum of the four", "5.4")
            s_t = {k: st(c[k]) for k in COMPARISON}
            add("5.4 / Figs 11–12: the proposed controller converges faster than Controllers 1–3",
                all(below(s_t["proposed"], v if not math.isnan(v) else math.inf) for k, v in s_t.items()
                    if k != "proposed"), {"settling_time_s": s_t}, tol_txt, "5.4")
            ss = {k: max(c[k].steady_max_error) for k in COMPARISON if c[k].steady_max_error}
            rms = {k: max(c[k].steady_rms_error) for k in COMPARISON if c[k].steady_rms_error}
            add("5.4 / Fig 13: the proposed controller has the smallest steady-state fluctuation (RMS error)",
                len(rms) == 4 and all(rms["proposed"] < v for k, v in rms.items() if k != "proposed"),
                {"rms_error_t_ge_3s_rad": rms}, "RMS of e over t in [3, 6] s, worse joint", "5.4")
            add("5.4 / Fig 13: the proposed controller has the smallest steady-state peak error",
                len(ss) == 4 and all(ss["proposed"] < v for k, v in ss.items() if k != "proposed"),
                {"max_abs_error_t_ge_3s_rad": ss}, "max |e| over t in [3, 6] s, worse joint", "5.4")
        if ("proposed", 1) in rows and ("proposed", 2) in rows:
            rel = {f"{col}_joint{j}": _rel(rows[("proposed", j)][col], rows[("proposed", j)][f"paper_{col}"])
                   for col in ("iae", "itae") for j in (1, 2)}
            add("5.4 / Table 1: the proposed controller's IAE and ITAE are within 10 % of the paper's",
                all(abs(v) <= TABLE1_RTOL for v in rel.values()), {"relative_difference": rel},
                f"|relative difference| <= {TABLE1_RTOL:.0%}", "5.4")
    _write_tables(report)


def _maxnan(d: dict | None, key: str) -> float:
    if not d:
        return math.nan
    v = d[key]
    return math.nan if any(math.isnan(x) for x in v) else max(v)


def _spread(d: dict[str, float]) -> float:
    v = [x for x in d.values() if not math.isnan(x)]
    return max(v) - min(v) if v else math.nan


def table1_markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| controller | joint | IAE | paper IAE | Δ | ITAE | paper ITAE | Δ |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {COMPARISON[r['controller']]} | {r['joint']} | {r['iae']:.4f} | {r['paper_iae']:.4f} | "
                     f"{_rel(r['iae'], r['paper_iae']):+.1%} | {r['itae']:.4f} | {r['paper_itae']:.4f} | "
                     f"{_rel(r['itae'], r['paper_itae']):+.1%} |")
    return "\n".join(lines) + "\n"


def claims_markdown(claims: list[dict[str, Any]]) -> str:
    n = sum(c["passed"] for c in claims)
    lines = [f"{n} of {len(claims)} claims of Section 5 passed.", "",
             "| | claim | measured | tolerance |", "|---|---|---|---|"]
    fine = []
    for c in claims:
        lines.append(f"| {'✅' if c['passed'] else '❌'} | {_cell(c['claim'])} | {_cell(_measured_txt(c['measured']))} | "
                     f"{_cell(c['tolerance'])} |")
        m = c["measured"] if isinstance(c["measured"], dict) else {}
        for k, v in m.items():
            if k.endswith("at_1e-3") and isinstance(v, dict):
                what = "settling" if k.startswith("settling") else "reaching"
                fine.append(f"- {c['section']} {what} times with the finer band {FINE_TOL:g} rad: "
                            + ", ".join(f"{kk} {_fmt(vv)} s" for kk, vv in v.items()))
    if fine:
        lines += ["", "The same runs measured with a finer band (not used for pass/fail; large initial errors "
                  "take longer to settle into it):", "", *fine]
    return "\n".join(lines) + "\n"


def _measured_txt(m: Any) -> str:
    if isinstance(m, dict):
        parts = []
        for k, v in m.items():
            if k in ("errors",) and not v:
                continue
            if k.endswith("at_1e-3") or k == "bounds_s":
                continue
            if isinstance(v, dict):
                inner = ", ".join(f"{kk} {_fmt(vv) if not isinstance(vv, (dict, str)) else vv}" for kk, vv in v.items())
                parts.append(f"{k}: {inner}")
            else:
                parts.append(f"{k}: {_fmt(v) if not isinstance(v, str) else v}")
        return "; ".join(parts)
    return str(m)


def bounds_markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| set | measured reaching [s] | Thm 2 Tr [s] | measured convergence [s] | Thm 2 Tr+Ts [s] | "
             "Thm 1 T1+T2 [s] |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['set']} | {_fmt(r['measured_reaching_s'])} | {r['thm2_reaching']:.3f} | "
                     f"{_fmt(r['measured_settling_s'])} | {r['thm2_total']:.3f} | {r['thm1_total']:.3f} |")
    return "\n".join(lines) + "\n"


def _write_tables(report: PaperReport) -> None:
    out = report.out
    if report.table1:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["controller", "joint", "iae", "itae", "paper_iae", "paper_itae"])
        for r in report.table1:
            w.writerow([r["controller"], r["joint"], f"{r['iae']:.6f}", f"{r['itae']:.6f}", r["paper_iae"],
                        r["paper_itae"]])
        report.files.append(atomic_write_text(out / "table1.csv", buf.getvalue()))
        report.files.append(atomic_write_text(out / "table1.md", "# Table 1, reproduced\n\n"
                                              "Experiment 5.4, IAE = ∫|e|dt [rad·s] and ITAE = ∫t|e|dt [rad·s²] "
                                              "over t ∈ [0, 6] s; Δ is the relative difference to the paper.\n\n"
                                              + table1_markdown(report.table1)))
    if report.bounds:
        report.files.append(atomic_write_text(out / "bounds.csv", csv_text(report.bounds)))
    claims = json_ready(report.claims)
    report.files.append(atomic_write_text(out / "claims.json", json.dumps(claims, indent=2, ensure_ascii=False) + "\n"))
    md = ["# Section 5 claims, checked by measurement", "",
          f"Converged means: the tracking error stays within {ERROR_TOL:g} rad and the sliding variable within "
          f"{SLIDING_TOL:g} from then on (both joints); Figure 1 uses |x1| <= {FIG1_TOL:g}. "
          "Bounds use θ = 1 in Theorem 2.", "", claims_markdown(report.claims)]
    if report.bounds:
        md += ["", "## Theorem 1 and 2 bounds beside the measured times (Section 5.3)", "",
               bounds_markdown(report.bounds)]
    report.files.append(atomic_write_text(out / "claims.md", "\n".join(md)))


def readme_section(report: PaperReport, figure_rel: str) -> str:
    """The README block regenerated by ``ftsmc paper --readme``."""
    parts = [f"Reproduced by `ftsmc paper` in {report.wall_s:.0f} s (dt = {_dt_of(report):g} s). "
             f"{report.n_passed} of {len(report.claims)} claims passed.", ""]
    if report.table1:
        parts += ["**Table 1** (experiment 5.4, IAE [rad·s] and ITAE [rad·s²] over 6 s):", "",
                  table1_markdown(report.table1)]
    parts += [f"![Figure 12: tracking errors under the four controllers]({figure_rel})", "",
              "**Claims of Section 5**:", "", claims_markdown(report.claims)]
    if report.bounds:
        parts += ["**Bounds vs measured (5.3)**:", "", bounds_markdown(report.bounds)]
    return "\n".join(parts)


def _dt_of(report: PaperReport) -> float:
    for cases in report.outcomes.values():
        for oc in cases.values():
            return oc.scenario.dt
    return float("nan")


def update_readme(readme: str | os.PathLike, report: PaperReport, figure_rel: str) -> None:
    """Replace the text between ``<!-- paper:begin -->`` and ``<!-- paper:end -->`` in ``readme``."""
    from ._io import replace_marked_section

    replace_marked_section(readme, "paper", readme_section(report, figure_rel))


__all__ = ["COMPARISON", "DESIRED", "INITIAL_STATES", "PARAMETER_SETS", "SECTIONS", "TABLE1", "CaseOutcome",
           "PaperReport", "experiments", "figure1_motions", "reproduce", "run_case", "theorem_bounds",
           "update_readme"]
