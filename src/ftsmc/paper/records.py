"""The records of a reproduction: one run's outcome, one checked claim, the whole report."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..results import Result
from ..scenarios import Scenario


@dataclass(frozen=True)
class Claim:
    """One claim of Section 5, checked by measurement: a stable ``id`` (what tests and readers
    refer to), its ``section``, the sentence, whether it ``passed``, what was ``measured`` and
    the ``tolerance`` it was judged with."""

    id: str
    section: str
    text: str
    passed: bool
    measured: Any
    tolerance: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "claim": self.text,
            "passed": self.passed,
            "measured": self.measured,
            "tolerance": self.tolerance,
            "section": self.section,
        }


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


@dataclass
class PaperReport:
    """What :func:`reproduce` found and wrote."""

    out: Path
    outcomes: dict[str, dict[str, CaseOutcome]] = field(default_factory=dict)
    claims: list[Claim] = field(default_factory=list)
    table1: list[dict[str, Any]] = field(default_factory=list)
    bounds: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    wall_s: float = 0.0
    #: Figure 1's sliding motions, label -> (t, x1), when "fig1" was run
    fig1: dict[str, tuple[np.ndarray, np.ndarray]] | None = None

    def claim(self, id: str) -> Claim:
        """The claim with this id (``KeyError`` naming the ids there are)."""
        for c in self.claims:
            if c.id == id:
                return c
        raise KeyError(f"no claim {id!r}; claims: {', '.join(c.id for c in self.claims)}")

    @property
    def n_passed(self) -> int:
        return sum(1 for c in self.claims if c.passed)

    def summary(self) -> str:
        lines = [
            f"ftsmc paper: wrote {len(self.files)} files to {self.out} in {self.wall_s:.0f} s",
            f"claims: {self.n_passed} of {len(self.claims)} passed",
        ]
        for c in self.claims:
            lines.append(f"  [{'PASS' if c.passed else 'FAIL'}] {c.text}")
        runs = [o for cases in self.outcomes.values() for o in cases.values() if o.result is not None]
        warned = [(o, w) for o in runs for w in o.result.warnings]  # type: ignore[union-attr]
        lines.append(
            f"warnings: {len(warned)} in {len(runs)} runs" if warned else f"warnings: none in {len(runs)} runs"
        )
        for o, w in warned:
            lines.append(f"  {o.section} {o.case}: warning [{w['kind']}] {w['message']}")
        return "\n".join(lines)
