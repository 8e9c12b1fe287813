"""What a reproduction writes: Table 1, the claims and the bounds as CSV, JSON and Markdown, and
the README block."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from typing import Any

from .._io import atomic_write_text, csv_text, json_ready
from .claims import _rel
from .experiments import COMPARISON, ERROR_TOL, FIG1_TOL, FINE_TOL, SLIDING_TOL
from .records import Claim, PaperReport


def _fmt(x: Any) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "not converged"
    if x != 0 and abs(x) < 0.01:
        return f"{x:.2e}"
    return f"{x:.3f}"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def table1_markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| controller | joint | IAE | paper IAE | Δ | ITAE | paper ITAE | Δ |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {COMPARISON[r['controller']]} | {r['joint']} | {r['iae']:.4f} | {r['paper_iae']:.4f} | "
            f"{_rel(r['iae'], r['paper_iae']):+.1%} | {r['itae']:.4f} | {r['paper_itae']:.4f} | "
            f"{_rel(r['itae'], r['paper_itae']):+.1%} |"
        )
    return "\n".join(lines) + "\n"


def claims_markdown(claims: list[Claim]) -> str:
    n = sum(c.passed for c in claims)
    lines = [
        f"{n} of {len(claims)} claims of Section 5 passed.",
        "",
        "| | claim | measured | tolerance |",
        "|---|---|---|---|",
    ]
    fine = []
    for c in claims:
        lines.append(
            f"| {'✅' if c.passed else '❌'} | {_cell(c.text)} | {_cell(_measured_txt(c.measured))} | "
            f"{_cell(c.tolerance)} |"
        )
        m = c.measured if isinstance(c.measured, dict) else {}
        for k, v in m.items():
            if k.endswith("at_1e-3") and isinstance(v, dict):
                what = "settling" if k.startswith("settling") else "reaching"
                fine.append(
                    f"- {c.section} {what} times with the finer band {FINE_TOL:g} rad: "
                    + ", ".join(f"{kk} {_fmt(vv)} s" for kk, vv in v.items())
                )
    if fine:
        lines += [
            "",
            "The same runs measured with a finer band (not used for pass/fail; large initial errors "
            "take longer to settle into it):",
            "",
            *fine,
        ]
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
    lines = [
        "| set | measured reaching [s] | Thm 2 Tr [s] | measured convergence [s] | Thm 2 Tr+Ts [s] | Thm 1 T1+T2 [s] |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['set']} | {_fmt(r['measured_reaching_s'])} | {r['thm2_reaching']:.3f} | "
            f"{_fmt(r['measured_settling_s'])} | {r['thm2_total']:.3f} | {r['thm1_total']:.3f} |"
        )
    return "\n".join(lines) + "\n"


def write_tables(report: PaperReport) -> None:
    """``table1.csv``/``.md``, ``bounds.csv``, ``claims.json``/``.md`` into ``report.out``."""
    out = report.out
    if report.table1:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["controller", "joint", "iae", "itae", "paper_iae", "paper_itae"])
        for r in report.table1:
            w.writerow(
                [r["controller"], r["joint"], f"{r['iae']:.6f}", f"{r['itae']:.6f}", r["paper_iae"], r["paper_itae"]]
            )
        report.files.append(atomic_write_text(out / "table1.csv", buf.getvalue()))
        report.files.append(
            atomic_write_text(
                out / "table1.md",
                "# Table 1, reproduced\n\n"
                "Experiment 5.4, IAE = ∫|e|dt [rad·s] and ITAE = ∫t|e|dt [rad·s²] "
                "over t ∈ [0, 6] s; Δ is the relative difference to the paper.\n\n" + table1_markdown(report.table1),
            )
        )
    if report.bounds:
        report.files.append(atomic_write_text(out / "bounds.csv", csv_text(report.bounds)))
    claims = json_ready([c.to_dict() for c in report.claims])
    report.files.append(atomic_write_text(out / "claims.json", json.dumps(claims, indent=2, ensure_ascii=False) + "\n"))
    md = [
        "# Section 5 claims, checked by measurement",
        "",
        f"Converged means: the tracking error stays within {ERROR_TOL:g} rad and the sliding variable within "
        f"{SLIDING_TOL:g} from then on (both joints); Figure 1 uses |x1| <= {FIG1_TOL:g}. "
        "Bounds use θ = 1 in Theorem 2.",
        "",
        claims_markdown(report.claims),
    ]
    if report.bounds:
        md += [
            "",
            "## Theorem 1 and 2 bounds beside the measured times (Section 5.3)",
            "",
            bounds_markdown(report.bounds),
        ]
    report.files.append(atomic_write_text(out / "claims.md", "\n".join(md)))


def readme_section(report: PaperReport, figure_rel: str) -> str:
    """The README block regenerated by ``ftsmc paper --readme``."""
    parts = [
        f"Reproduced by `ftsmc paper` in {report.wall_s:.0f} s (dt = {_dt_of(report):g} s). "
        f"{report.n_passed} of {len(report.claims)} claims passed.",
        "",
    ]
    if report.table1:
        parts += [
            "**Table 1** (experiment 5.4, IAE [rad·s] and ITAE [rad·s²] over 6 s):",
            "",
            table1_markdown(report.table1),
        ]
    parts += [
        f"![Figure 12: tracking errors under the four controllers]({figure_rel})",
        "",
        "**Claims of Section 5**:",
        "",
        claims_markdown(report.claims),
    ]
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
    from .._io import replace_marked_section

    replace_marked_section(readme, "paper", readme_section(report, figure_rel))
