"""``ftsmc paper``: reproduce the paper's Section 5 — its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path
from typing import Any

from .._io import check_markers
from ..errors import FtsmcError
from ._common import _positive_float, _positive_int, _progress


def add(sub: Any) -> None:
    """``ftsmc paper``'s flags."""
    from ..paper import SECTIONS

    pp = sub.add_parser("paper", help="reproduce Section 5 of the paper: Figures 1-13, Table 1, claims")
    pp.add_argument("--out", default="results/paper", help="output folder (default: results/paper)")
    pp.add_argument(
        "--only",
        action="append",
        choices=SECTIONS,
        metavar="SECTION",
        help=f"run only this section (repeatable): {', '.join(SECTIONS)}",
    )
    pp.add_argument("--dt", type=_positive_float("--dt"), default=1e-4, help="RK4 step [s] (default 1e-4)")
    pp.add_argument("--T", type=_positive_float("--T"), default=6.0, help=argparse.SUPPRESS)
    pp.add_argument("--workers", type=_positive_int("--workers"), default=None, help="processes (default: up to 2)")
    pp.add_argument(
        "--readme",
        default=None,
        metavar="PAGE.md",
        help="also regenerate the marked results section of this page (docs/paper.md; Figure 12 goes to paper/ "
        "beside it)",
    )
    pp.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from ..paper import reproduce, update_readme

    if args.readme:
        if args.only:
            raise FtsmcError(
                "--readme regenerates the page's whole Section 5 block; it cannot be combined with "
                "--only (run all sections)"
            )
        check_markers(args.readme, "paper")

    report = reproduce(
        out=args.out, only=args.only, dt=args.dt, T=args.T, workers=args.workers, progress=_progress(args)
    )
    if args.readme:
        readme = Path(args.readme)
        fig = Path(args.out) / "fig12.png"
        rel = "paper/fig12.png"  # beside the page (docs/paper.md: docs/paper/)
        if fig.is_file():
            dest = readme.parent / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(fig, dest)
        update_readme(readme, report, rel)
    print(report.summary())
    return 0
