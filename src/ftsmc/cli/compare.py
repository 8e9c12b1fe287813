"""``ftsmc compare``: the laws against each other on arms and cases:
its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from .._io import check_markers
from ..errors import FtsmcError
from ..options import DEFAULT_ENGINE, ENGINES
from ._common import _executor_flags, _on_dask, _plugin_flag, _positive_float, _positive_int, _progress, _robot_arg


def add(sub: Any) -> None:
    """``ftsmc compare``'s flags."""
    pc = sub.add_parser(
        "compare", help="robustness benchmark: arms x cases x controllers, one gain rule, a table and heat maps"
    )
    pc.add_argument("--out", default="results/compare", help="output folder (default: results/compare)")
    pc.add_argument(
        "--quick",
        action="store_true",
        help="two arms (two_link, ur5), four cases, 1 s runs at dt = 1e-3 (a smoke test)",
    )
    pc.add_argument(
        "--arms",
        default=None,
        help="comma-separated robot names, URDF paths or arm files (default: two_link,ur5,panda,xarm7)",
    )
    pc.add_argument("--cases", default=None, help="semicolon-separated case names (default: all; see --list)")
    pc.add_argument(
        "--engine",
        choices=tuple(ENGINES),
        default=DEFAULT_ENGINE,
        help="the plants' engine: pinocchio (ftsmc's, default) or mujoco (MuJoCo's step; ftsmc[mujoco])",
    )
    pc.add_argument(
        "--controller",
        action="append",
        default=None,
        metavar="KIND",
        help="also run this law (e.g. a --plugin's kind) with its default parameters (repeatable)",
    )
    _plugin_flag(pc)
    pc.add_argument("--T", type=_positive_float("--T"), default=None, help="horizon [s] (default 3, 1 with --quick)")
    pc.add_argument(
        "--dt", type=_positive_float("--dt"), default=None, help="RK4 step [s] (default 5e-4, 1e-3 with --quick)"
    )
    _executor_flags(pc)
    pc.add_argument(
        "--gains",
        default=None,
        metavar="DIR",
        help="also run every law with the gains ftsmc tune wrote for it in DIR/<arm>/<law>/best.toml, "
        "as 'LAW (tuned)' beside the fixed gain rule",
    )
    pc.add_argument(
        "--tuned",
        action="store_true",
        help="like --gains (DIR default results/tune), first tuning every law on every arm with the "
        "same --budget and protocol where DIR holds no finished tune",
    )
    pc.add_argument(
        "--budget", type=_positive_int("--budget"), default=300, help="with --tuned: trials per tune (default 300)"
    )
    pc.add_argument("--list", action="store_true", help="list the arms, cases and controllers, then stop")
    pc.add_argument(
        "--readme",
        default=None,
        metavar="PAGE.md",
        help="also regenerate this page's marked compare section (docs/real-arms.md; the figures go to compare/ "
        "beside it)",
    )
    pc.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from .. import compare as cmp
    from ..controllers import CONTROLLERS, load_plugin

    for p in args.plugin:
        load_plugin(p)
    if args.list:
        print("arms:", ", ".join(cmp.ARMS))
        print("cases:", "; ".join(cmp.CASES + cmp.SENSING_CASES))
        print("more cases (tune's default robustness set; name them with --cases):", "; ".join(cmp.ROBUSTNESS_CASES))
        print(
            "held-out cases (tune's): " + "; ".join(cmp.HELDOUT_CASES + cmp.HELDOUT_ROBUSTNESS_CASES),
        )
        print("controllers:", "; ".join(f"{k} ({v[0]} {v[1]})" for k, v in cmp.GAINS.items()))
        return 0
    if args.arms is not None and not [a for a in args.arms.split(",") if a.strip()]:
        raise FtsmcError(f"--arms must name at least one robot (comma-separated); got {args.arms!r}")
    if args.cases is not None and not [c for c in args.cases.split(";") if c.strip()]:
        raise FtsmcError(f"--cases must name at least one case (semicolon-separated); got {args.cases!r}")
    arms = (
        [_robot_arg(a.strip()) or a for a in args.arms.split(",") if a.strip()]
        if args.arms is not None
        else (["two_link", "ur5"] if args.quick else list(cmp.ARMS))
    )
    cases = (
        [c.strip() for c in args.cases.split(";") if c.strip()]
        if args.cases is not None
        else (["nominal", "mass +15 %, 1 kg payload", "impact 30 %, 20 ms", "delay 2 ms"] if args.quick else None)
    )
    controllers = dict(cmp.GAINS)
    for kind in args.controller or []:
        if kind not in CONTROLLERS:
            raise FtsmcError(
                f"--controller must be one of {', '.join(sorted(CONTROLLERS))} (or a --plugin's law); got {kind!r}"
            )
        controllers[kind] = (kind, {})
    T = args.T or (1.0 if args.quick else 3.0)
    dt = args.dt or (1e-3 if args.quick else 5e-4)
    kw = dict(
        arms=arms,
        cases=cases,
        controllers=controllers,
        T=T,
        dt=dt,
        progress=_progress(args),
        plugins=args.plugin,
        engine=args.engine,
    )

    if args.tuned or args.gains:
        root = Path(args.gains or "results/tune")
        per_arm, missing = cmp.tuned_gains(root, arms, controllers)
        if missing and args.tuned:
            _tune_missing(args, root, arms, controllers, T, dt)
            per_arm, missing = cmp.tuned_gains(root, arms, controllers)
        if missing and not per_arm:
            raise FtsmcError(
                f"--gains {root} holds no tune of these arms and laws (looked for {missing[0]}/best.toml and "
                f"{len(missing) - 1} more); it takes the folder holding ARM/LAW/best.toml (ftsmc tune's default "
                "results/tune), or --tuned tunes them"
            )
        if missing:
            print(
                f"ftsmc: {len(missing)} law(s) have no tune in {root} and run with the fixed gain rule only: "
                + ", ".join(missing[:6])
                + (" …" if len(missing) > 6 else "")
                + " (ftsmc compare --tuned tunes them)",
                file=sys.stderr,
            )
        kw["per_arm"] = per_arm
    if args.readme:  # the markers are checked before anything runs
        check_markers(args.readme, "compare")
    import time

    t0 = time.perf_counter()
    if args.scheduler or args.scheduler_file:
        rows = _on_dask(args, lambda executor: cmp.compare(args.out, executor=executor, **kw))
    else:
        rows = cmp.compare(args.out, workers=args.workers, **kw)
    wall = time.perf_counter() - t0
    print(cmp.markdown(rows))
    if args.readme:
        cmd = (
            "ftsmc compare"
            + (" --quick" if args.quick else "")
            + (" --tuned" if args.tuned else "")
            + (f" --budget {args.budget}" if args.tuned and args.budget != 300 else "")
            + (f" --gains {args.gains}" if args.gains else "")
            + (f" --out {args.out}" if args.out != "results/compare" else "")
            + f" --readme {args.readme}"
        )
        cmp.update_readme(args.readme, rows, args.out, cmd, wall)
        print(f"updated {args.readme} and {Path(args.readme).parent / 'compare'}/")
    bad = sum(1 for r in rows if r["status"] != "ok")
    print(
        f"{len(rows)} runs ({bad} failed); wrote {Path(args.out) / 'compare.csv'}, compare.md, heatmap_*.png, "
        "worst_*.png"
    )
    return 0


def _tune_missing(args, root: Path, arms, controllers, T: float, dt: float) -> None:
    """``compare --tuned``: tune every (arm, law) that has no finished tune under ``root``, with one
    budget and protocol (the tune's default robustness and held-out sets at the comparison's T and dt)."""
    from .. import compare as cmp
    from ..tune import tune

    for arm in arms:
        for label, (kind, params) in controllers.items():
            d = cmp.tune_dir(root, arm, label)
            if (d / "best.toml").is_file():
                continue
            print(f"ftsmc compare --tuned: tuning {label} on {arm} into {d}", file=sys.stderr)
            work = lambda executor=None, arm=arm, kind=kind, params=params, d=d: tune(  # noqa: E731
                kind,
                arm,
                d,
                budget=args.budget,
                reference=params,
                T=T,
                validate_dt=dt,
                executor=executor,
                workers=None if executor else args.workers,
                progress=_progress(args),
                plugins=args.plugin,
            )
            if args.scheduler or args.scheduler_file:
                _on_dask(args, work)
            else:
                work()
