r"""Section 5 of the source paper as data, and its reproduction: Figures 1–13, Table 1, claims.

:mod:`~ftsmc.paper.experiments` gives every run of Section 5 as a :class:`~ftsmc.scenarios.Scenario`;
:func:`reproduce` (:mod:`~ftsmc.paper.run`) runs them in parallel processes; :mod:`~ftsmc.paper.claims`
checks each claim (a :class:`Claim` with a stable id) against the measurements;
:mod:`~ftsmc.paper.report` writes ``table1.csv`` / ``table1.md``, ``claims.json`` / ``claims.md``,
``bounds.csv`` and the README block. ``ftsmc paper`` is a thin layer over it.
"""

from .claims import evaluate
from .experiments import (
    COMPARISON,
    DESIRED,
    ERROR_TOL,
    FIG1_TOL,
    FINE_TOL,
    INITIAL_STATES,
    PARAMETER_SETS,
    SECTIONS,
    SLIDING_TOL,
    TABLE1,
    TABLE1_RTOL,
    experiments,
    figure1_motions,
    theorem_bounds,
)
from .records import CaseOutcome, Claim, PaperReport
from .report import bounds_markdown, claims_markdown, readme_section, table1_markdown, update_readme, write_tables
from .run import reproduce, run_case

__all__ = [
    "COMPARISON",
    "DESIRED",
    "ERROR_TOL",
    "FIG1_TOL",
    "FINE_TOL",
    "INITIAL_STATES",
    "PARAMETER_SETS",
    "SECTIONS",
    "SLIDING_TOL",
    "TABLE1",
    "TABLE1_RTOL",
    "CaseOutcome",
    "Claim",
    "PaperReport",
    "bounds_markdown",
    "claims_markdown",
    "evaluate",
    "experiments",
    "figure1_motions",
    "readme_section",
    "reproduce",
    "run_case",
    "table1_markdown",
    "theorem_bounds",
    "update_readme",
    "write_tables",
]
