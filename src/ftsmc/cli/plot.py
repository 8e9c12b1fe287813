"""``ftsmc plot``: runs' figures — its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from ..errors import FtsmcError


def add(sub: Any) -> None:
    """``ftsmc plot``'s flags."""
    pl = sub.add_parser(
        "plot",
        help="plot runs side by side: positions against the reference, errors, torques and velocities "
        "against their limits",
    )
    pl.add_argument("run", nargs="+", help="run.npz file(s) of one arm (ftsmc simulate, sweep, compare, paper)")
    pl.add_argument("--out", required=True, metavar="FIG.png", help="the figure (.png, .svg or .pdf)")
    pl.add_argument(
        "--label", action="append", metavar="TEXT", help="a run's name in the legend, once per run (default: its file)"
    )
    pl.add_argument("--title", default=None, help="the figure's title")


#: the figure formats ``ftsmc plot`` writes
PLOT_FORMATS = (".png", ".svg", ".pdf")


def run(args) -> int:
    from ..results import Result
    from ..viz.plots import plot_runs

    if Path(args.out).suffix.lower() not in PLOT_FORMATS:
        raise FtsmcError(f"--out must end in {', '.join(PLOT_FORMATS)}; got {args.out!r}")
    if args.label is not None and len(args.label) != len(args.run):
        raise FtsmcError(f"--label given {len(args.label)} time(s) for {len(args.run)} run(s): give one per run")
    results = [Result.load(p) for p in args.run]
    for p, r in zip(args.run[1:], results[1:]):
        if r.nv != results[0].nv:
            raise FtsmcError(f"{p} has {r.nv} joints, {args.run[0]} has {results[0].nv}: plot runs of one arm together")
    labels = list(args.label) if args.label else _run_labels(args.run)
    if len(set(labels)) != len(labels):
        raise FtsmcError(f"--label names two runs alike ({', '.join(labels)}): give each its own")
    frame = {}
    for label, r in zip(labels, results):  # a Cartesian path's run: its frame's error in a bottom row
        if (r.meta.get("reference") or {}).get("kind") == "cartesian":
            from ..references import frame_errors
            from ..robots import robot_from_source

            plant = r.meta.get("plant") or {}
            frame[label] = frame_errors(r, robot_from_source(plant.get("source") or {}),
                                        (r.meta.get("reference_plan") or {}).get("frame"))  # fmt: skip
    path = plot_runs(dict(zip(labels, results)), args.out, title=args.title, frame_errors=frame or None)
    print(f"wrote {path}")
    return 0


def _run_labels(paths: Sequence[str]) -> list[str]:
    """Each run's legend name: its file's stem, with its folders where two stems are alike (``a/run``)."""
    parts = [Path(p).resolve().with_suffix("").parts for p in paths]
    for k in range(1, max(len(q) for q in parts) + 1):
        labels = ["/".join(q[-k:]) for q in parts]
        if len(set(labels)) == len(labels):
            return labels
    return [str(p) for p in paths]
