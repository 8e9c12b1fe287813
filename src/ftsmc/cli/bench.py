"""``ftsmc bench``: the speed figures — its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

import json
import sys
from typing import Any

from .._io import check_markers


def add(sub: Any) -> None:
    """``ftsmc bench``'s flags."""
    pb = sub.add_parser("bench", help="performance figures: Pinocchio floor, controller, RK4 step, batch, memory")
    pb.add_argument("--json", default=None, metavar="FILE", help="also write the figures as JSON")
    pb.add_argument("--quick", action="store_true", help="fewer repeats and shorter runs (noisier figures)")
    pb.add_argument(
        "--readme",
        default=None,
        metavar="PAGE.md",
        help="also regenerate the marked performance section of this page (docs/performance.md)",
    )


def run(args) -> int:
    from .. import bench
    from .._io import atomic_write_text

    if args.readme:  # before 46 s of benchmarking
        check_markers(args.readme, "bench")
    res = bench.run(quick=args.quick, progress=lambda m: print(f"measuring {m} …", file=sys.stderr))
    print(bench.report(res))
    if args.json:
        atomic_write_text(args.json, json.dumps(res, indent=2) + "\n")
        print(f"wrote {args.json}")
    if args.readme:
        bench.update_readme(args.readme, res, "ftsmc bench" + (" --quick" if args.quick else ""))
    return 0
