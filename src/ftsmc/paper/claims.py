"""The claims of Section 5 as checks on measurements, each with a stable id."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .experiments import (
    COMPARISON,
    ERROR_TOL,
    FIG1_TOL,
    PARAMETER_SETS,
    SLIDING_TOL,
    TABLE1,
    TABLE1_RTOL,
    theorem_bounds,
)
from .records import CaseOutcome, Claim, PaperReport


def _rel(a: float, b: float) -> float:
    return (a - b) / b


def evaluate(report: PaperReport, sections: list[str]) -> None:
    """Check the claims of the sections that ran against the report's outcomes; fill
    ``report.claims``, ``report.table1`` and ``report.bounds``."""
    oc = report.outcomes
    claims = report.claims

    def add(id: str, claim: str, passed: bool, measured: Any, tolerance: str, section: str) -> None:
        claims.append(Claim(id, section, claim, bool(passed), measured, tolerance))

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
            times[k] = (
                float(t[idx[-1] + 1])
                if idx.size and idx[-1] + 1 < len(t)
                else (float(t[0]) if not idx.size else math.nan)
            )
        nf = times["NFNFSM (proposed)"]
        others = [v for k, v in times.items() if not k.startswith("NFNFSM")]
        add(
            "fig1.nfnfsm_fastest",
            "Figure 1: on its sliding surface the NFNFSM converges faster than the NFSM and the FNFSM",
            below(nf, min([o if not math.isnan(o) else math.inf for o in others])),
            {"convergence_time_s": times},
            f"|x1| <= {FIG1_TOL:g} from then on, x1(0) = 5",
            "fig1",
        )
    if "5.1" in oc:
        c = oc["5.1"]
        s_t = {k: st(o) for k, o in c.items()}
        r_t = {k: rt(o) for k, o in c.items()}
        add(
            "5.1.errors_within_2s",
            "5.1: the tracking errors of I1–I4 converge within 2 s",
            all(below(v, 2.0) for v in s_t.values()),
            {
                "settling_time_s": s_t,
                "settling_time_s_at_1e-3": {k: _maxnan(o.fine, "settling_time") for k, o in c.items()},
                "errors": {k: o.error for k, o in c.items() if o.error},
            },
            tol_txt,
            "5.1",
        )
        add(
            "5.1.sliding_within_1s",
            "5.1: the sliding variables of I1–I4 converge within 1 s",
            all(below(v, 1.0) for v in r_t.values()),
            {
                "reaching_time_s": r_t,
                "reaching_time_s_at_1e-3": {k: _maxnan(o.fine, "reaching_time") for k, o in c.items()},
            },
            tol_txt,
            "5.1",
        )
        add(
            "5.1.within_theorem2",
            f"5.1: I1–I4 reach s = 0 within Theorem 2's Tr = {p1['thm2_reaching']:.3f} s and converge within "
            f"T = Tr + Ts = {p1['thm2_total']:.3f} s",
            all(below(r_t[k], p1["thm2_reaching"]) and below(s_t[k], p1["thm2_total"]) for k in c),
            {"reaching_time_s": r_t, "settling_time_s": s_t, "bounds_s": p1},
            tol_txt,
            "5.1",
        )
    if "5.2" in oc:
        c = oc["5.2"]
        s_t = {k: st(o) for k, o in c.items()}
        add(
            "5.2.bounded_time",
            f"5.2: D1–D4 all converge within a bounded time (Theorem 2: T <= {p1['thm2_total']:.3f} s)",
            all(below(v, p1["thm2_total"]) for v in s_t.values()),
            {"settling_time_s": s_t, "reaching_time_s": {k: rt(o) for k, o in c.items()}, "spread_s": _spread(s_t)},
            tol_txt,
            "5.2",
        )
    if "5.3" in oc:
        c = oc["5.3"]
        s_t = {k: st(o) for k, o in c.items()}
        r_t = {k: rt(o) for k, o in c.items()}
        if "P3" in s_t:
            add(
                "5.3.p3_fastest_convergence",
                "5.3: P3 (larger α1, c1) has the shortest total convergence time",
                all(below(s_t["P3"], v if not math.isnan(v) else math.inf) for k, v in s_t.items() if k != "P3"),
                {"settling_time_s": s_t},
                tol_txt,
                "5.3",
            )
        if "P4" in r_t:
            add(
                "5.3.p4_fastest_reaching",
                "5.3: P4 (larger α2, c2) has the shortest reaching time",
                all(below(r_t["P4"], v if not math.isnan(v) else math.inf) for k, v in r_t.items() if k != "P4"),
                {"reaching_time_s": r_t},
                tol_txt,
                "5.3",
            )
        bnd = {k: theorem_bounds(PARAMETER_SETS[k]) for k in c}
        add(
            "5.3.within_theorem2",
            "5.3: each of P1–P4 reaches s = 0 within its Theorem 2 Tr and converges within Tr + Ts",
            all(below(r_t[k], bnd[k]["thm2_reaching"]) and below(s_t[k], bnd[k]["thm2_total"]) for k in c),
            {
                "reaching_time_s": r_t,
                "settling_time_s": s_t,
                "bounds_s": {k: {"Tr": b["thm2_reaching"], "T": b["thm2_total"]} for k, b in bnd.items()},
            },
            tol_txt,
            "5.3",
        )
        for k in c:
            b = bnd[k]
            report.bounds.append(
                {
                    "set": k,
                    "measured_reaching_s": r_t[k],
                    "measured_settling_s": s_t[k],
                    **{kk: round(v, 6) for kk, v in b.items()},
                }
            )
    if "5.4" in oc:
        c = oc["5.4"]
        for ctrl in COMPARISON:
            if ctrl not in c or c[ctrl].metrics is None:
                continue
            m = c[ctrl].metrics
            for j in (1, 2):
                piae, pitae = TABLE1[(ctrl, j)]
                report.table1.append(
                    {
                        "controller": ctrl,
                        "joint": j,
                        "iae": m["iae"][j - 1],  # type: ignore[index]
                        "itae": m["itae"][j - 1],  # type: ignore[index]
                        "paper_iae": piae,
                        "paper_itae": pitae,
                    }
                )
        rows = {(r["controller"], r["joint"]): r for r in report.table1}
        if all((k, j) in rows for k in COMPARISON for j in (1, 2)):
            best = {
                f"{col}_joint{j}": min(COMPARISON, key=lambda k: rows[(k, j)][col])
                for col in ("iae", "itae")
                for j in (1, 2)
            }
            add(
                "5.4.table1_smallest",
                "5.4 / Table 1: the proposed controller has the smallest IAE and ITAE on both joints",
                all(v == "proposed" for v in best.values()),
                {"best": best},
                "strict minimum of the four",
                "5.4",
            )
            s_t = {k: st(c[k]) for k in COMPARISON}
            add(
                "5.4.fastest_convergence",
                "5.4 / Figs 11–12: the proposed controller converges faster than Controllers 1–3",
                all(
                    below(s_t["proposed"], v if not math.isnan(v) else math.inf)
                    for k, v in s_t.items()
                    if k != "proposed"
                ),
                {"settling_time_s": s_t},
                tol_txt,
                "5.4",
            )
            ss = {k: max(c[k].steady_max_error) for k in COMPARISON if c[k].steady_max_error}  # type: ignore[arg-type]
            rms = {k: max(c[k].steady_rms_error) for k in COMPARISON if c[k].steady_rms_error}  # type: ignore[arg-type]
            add(
                "5.4.smallest_steady_rms",
                "5.4 / Fig 13: the proposed controller has the smallest steady-state fluctuation (RMS error)",
                len(rms) == 4 and all(rms["proposed"] < v for k, v in rms.items() if k != "proposed"),
                {"rms_error_t_ge_3s_rad": rms},
                "RMS of e over t in [3, 6] s, worse joint",
                "5.4",
            )
            add(
                "5.4.smallest_steady_peak",
                "5.4 / Fig 13: the proposed controller has the smallest steady-state peak error",
                len(ss) == 4 and all(ss["proposed"] < v for k, v in ss.items() if k != "proposed"),
                {"max_abs_error_t_ge_3s_rad": ss},
                "max |e| over t in [3, 6] s, worse joint",
                "5.4",
            )
        if ("proposed", 1) in rows and ("proposed", 2) in rows:
            rel = {
                f"{col}_joint{j}": _rel(rows[("proposed", j)][col], rows[("proposed", j)][f"paper_{col}"])
                for col in ("iae", "itae")
                for j in (1, 2)
            }
            add(
                "5.4.table1_within_10pct",
                "5.4 / Table 1: the proposed controller's IAE and ITAE are within 10 % of the paper's",
                all(abs(v) <= TABLE1_RTOL for v in rel.values()),
                {"relative_difference": rel},
                f"|relative difference| <= {TABLE1_RTOL:.0%}",
                "5.4",
            )


def _maxnan(d: dict | None, key: str) -> float:
    if not d:
        return math.nan
    v = d[key]
    return math.nan if any(math.isnan(x) for x in v) else max(v)


def _spread(d: dict[str, float]) -> float:
    v = [x for x in d.values() if not math.isnan(x)]
    return max(v) - min(v) if v else math.nan
