"""``ftsmc tune``: gains for one law on one arm — its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

from .._io import check_markers
from ..errors import FtsmcError
from ..options import DEFAULT_ENGINE, ENGINES
from ._common import (
    _assignment,
    _executor_flags,
    _on_dask,
    _plugin_flag,
    _positive_float,
    _positive_int,
    _progress,
    _robot_arg,
)


def add(sub: Any) -> None:
    """``ftsmc tune``'s flags."""
    from ..robots import robot_names

    pt = sub.add_parser(
        "tune",
        help="gains for one law on one arm: robust over a set of cases, within the motors' "
        "limits and a chattering limit (Optuna CMA-ES, resumable)",
    )
    pt.add_argument(
        "--arm", required=True, help=f"robot: {', '.join(robot_names())}, a URDF path or an arm file ARM.toml"
    )
    pt.add_argument("--controller", required=True, type=str.lower, help="the law's kind (a --plugin's included)")
    pt.add_argument(
        "--out",
        default=None,
        help="output folder (default: results/tune/<arm>/<controller>; an unfinished tune there resumes)",
    )
    pt.add_argument(
        "--budget",
        type=_positive_int("--budget"),
        default=300,
        help="candidate gain sets (trials), each run on every search case (default 300)",
    )
    pt.add_argument(
        "--seconds",
        type=_positive_float("--seconds"),
        default=None,
        help="a wall-time budget [s]: ask for no new candidates after it",
    )
    pt.add_argument("--seed", type=int, default=0, help="the sampler's seed (default 0)")
    pt.add_argument("--cases", default=None, help="semicolon-separated search cases (default: compare's ten)")
    pt.add_argument(
        "--heldout",
        default=None,
        help="semicolon-separated held-out cases (default: the held-out set; none: no held-out case)",
    )
    pt.add_argument(
        "--cases-file",
        default=None,
        metavar="CASES.toml",
        help="cases of your own: [cases.NAME] tables of scenario fields (absolute values) searched, "
        "[heldout.NAME] tables held out",
    )
    pt.add_argument(
        "--space",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="search NAME in [LO, HI] (log scale if HI/LO >= 10; sensing.NAME: the velocity estimator's, "
        "e.g. sensing.lipschitz=20:2000); repeatable",
    )
    pt.add_argument(
        "--fix",
        action="append",
        type=_assignment("--fix", numbers_only=False),
        default=[],
        metavar="NAME=VALUE",
        help="hold a parameter (not searched); repeatable",
    )
    pt.add_argument("--T", type=_positive_float("--T"), default=3.0, help="horizon of every run [s] (default 3)")
    pt.add_argument(
        "--dt", type=_positive_float("--dt"), default=1e-3, help="RK4 step of the search's runs [s] (default 1e-3)"
    )
    pt.add_argument(
        "--validate-dt",
        type=_positive_float("--validate-dt"),
        default=5e-4,
        help="RK4 step at which the best and the reference gains are validated on every case [s] "
        "(default 5e-4, compare's)",
    )
    pt.add_argument(
        "--validate-engine",
        choices=tuple(ENGINES),
        default=DEFAULT_ENGINE,
        help="the plants' engine of the validation (the finalists, the reference gains, the held-out cases): "
        "pinocchio (default, the search's) or mujoco",
    )
    pt.add_argument(
        "--validate-mjcf",
        metavar="ARM.xml",
        help="validate on this MuJoCo model of the arm (implies --validate-engine mujoco): every case that keeps the "
        "plant; the cases that scale its model stay on ftsmc's robot",
    )
    pt.add_argument(
        "--population",
        type=_positive_int("--population"),
        default=None,
        help="candidates per CMA-ES generation (default 4 + 3 ln n)",
    )
    pt.add_argument(
        "--chattering-factor",
        type=_positive_float("--chattering-factor"),
        default=3.0,
        help="torque variation allowed, times the reference gains' in the same case (default 3)",
    )
    pt.add_argument(
        "--allow-startup",
        type=float,
        default=0.0,
        metavar="S",
        help="a start-up allowance [s]: the effort limit reached only in the first S seconds of a case is "
        "allowed (default 0: the effort, velocity and position limits are judged over the whole run; the "
        "velocity and position limits always are)",
    )
    pt.add_argument(
        "--no-reach",
        action="store_true",
        help="the cases' references as compare runs them, a start off the reference stepping (default: each case "
        "reaches its reference from its start within the arm's limits first; the tunes before 2026-12-25)",
    )
    pt.add_argument(
        "--no-prune",
        action="store_true",
        help="run every case of every candidate (default: a candidate's cases in stages, stopping at the first "
        "stage where it breaks a constraint; the same verdicts and best, in less time)",
    )
    _plugin_flag(pt)
    _executor_flags(pt)
    pt.add_argument(
        "--readme",
        default=None,
        metavar="PAGE.md",
        help="also regenerate this page's <!-- tune-ARM:begin --> … <!-- tune-ARM:end --> block (docs/tune.md) "
        "with the report's table (with --allow-startup S: the tune-ARM-allow-startup-S block)",
    )
    pt.add_argument("--no-progress", action="store_true", help="no progress bar")


def _space(items: list[str]) -> dict[str, tuple[float, float]]:
    out = {}
    for text in items:
        name, sep, rng = text.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            iv = (float(lo), float(hi))
        except ValueError:
            iv = None
        if not (sep and sep2 and name.strip() and iv):
            raise FtsmcError(f"--space must be NAME=LO:HI; got {text!r}")
        out[name.strip()] = iv
    return out


def _cases_file(path: str | None) -> tuple[dict[str, dict[str, Any]], list[str], list[str]]:
    """``(custom cases, searched names, held-out names)`` of a ``--cases-file``."""
    import tomllib

    from .. import compare as cmp

    if path is None:
        return {}, [], []
    p = Path(path)
    if not p.is_file():
        raise FtsmcError(f"--cases-file not found: {path}")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise FtsmcError(f"{path}: malformed TOML: {exc}") from None
    unknown = sorted(set(data) - {"cases", "heldout"})
    if unknown:
        raise FtsmcError(f"{path}: {unknown[0]}: unknown table; expected [cases.NAME] and [heldout.NAME]")
    custom: dict[str, Any] = {}
    names: dict[str, list[str]] = {"cases": [], "heldout": []}
    for table in ("cases", "heldout"):
        entries = data.get(table, {})
        if not isinstance(entries, dict):
            raise FtsmcError(f"{path}: {table}: expected tables [{table}.NAME] of scenario fields")
        for name, changes in entries.items():
            if not isinstance(changes, dict):
                raise FtsmcError(f"{path}: {table}.{name}: expected a table of scenario fields")
            own = sorted(set(changes) & set(cmp.STUDY_FIELDS))
            if own:
                raise FtsmcError(
                    f"{path}: {table}.{name}: {own[0]} is the tune's own setting (--T, --dt, --arm, --controller, "
                    "its gains; the engine and an MJCF are the validation's: --validate-engine, --validate-mjcf); "
                    "a case may change the plant, the disturbance, the reference, the start or the sensing, "
                    f"not {', '.join(cmp.STUDY_FIELDS)}"
                )
            custom[name] = changes
            names[table].append(name)
    if not custom:
        raise FtsmcError(f"{path}: holds no case; expected [cases.NAME] and [heldout.NAME] tables of scenario fields")
    return custom, names["cases"], names["heldout"]


def _split(text: str | None) -> list[str] | None:
    return None if text is None else [c.strip() for c in text.split(";") if c.strip()]


def run(args) -> int:
    from .. import compare as cmp
    from ..controllers import CONTROLLERS, load_plugin
    from ..tune import reference_params, report, tune

    for p in args.plugin:
        load_plugin(p)
    if args.controller not in CONTROLLERS:
        raise FtsmcError(
            f"--controller must be one of {', '.join(sorted(CONTROLLERS))} (or a --plugin's law); "
            f"got {args.controller!r}"
        )
    if args.workers is not None and (args.scheduler or args.scheduler_file):
        raise FtsmcError(
            "--workers sets a local process pool; with --scheduler / --scheduler-file the cluster's "
            "workers run the tune: give one or the other"
        )
    args.arm = _robot_arg(args.arm)
    custom, own_cases, own_held = _cases_file(args.cases_file)
    for flag, text in (("--cases", args.cases), ("--heldout", args.heldout)):
        if text is not None and not _split(text):
            raise FtsmcError(
                f"{flag} must name at least one case (semicolon-separated; see ftsmc compare --list)"
                + ("; --heldout none tunes without held-out cases" if flag == "--heldout" else "")
                + f"; got {text!r}"
            )
    cases = _split(args.cases) or (own_cases or None)
    heldout: list[str] | None = [] if (args.heldout or "").strip().lower() == "none" else _split(args.heldout)
    heldout = heldout if heldout is not None and (heldout or args.heldout is not None) else (own_held or None)
    # the folder of compare's label for these reference gains (ANFNFSMC's tune default: "ANFNFSMC (torque, on s)")
    label = cmp.gains_label(args.controller, {**reference_params(args.controller, dict(args.fix)), **dict(args.fix)})
    out = Path(args.out) if args.out else cmp.tune_dir("results/tune", args.arm, label)
    kw = dict(
        budget=args.budget,
        seed=args.seed,
        cases=cases,
        heldout=heldout,
        custom_cases=custom or None,
        space=_space(args.space),
        fixed=dict(args.fix),
        T=args.T,
        dt=args.dt,
        validate_dt=args.validate_dt,
        validate_engine=args.validate_engine,
        validate_mjcf=args.validate_mjcf,
        population=args.population,
        chattering_factor=args.chattering_factor,
        allow_startup=args.allow_startup,
        reach=not args.no_reach,
        prune=not args.no_prune,
        time_budget=args.seconds,
        progress=_progress(args),
        plugins=args.plugin,
    )
    # a tune with a start-up allowance has its own block: its verdicts are of another judge
    marker = f"tune-{Path(args.arm).stem}" + (f"-allow-startup-{args.allow_startup:g}" if args.allow_startup else "")
    if args.readme:  # the markers are checked before anything runs
        check_markers(args.readme, marker)
    import time

    t0 = time.perf_counter()
    if args.scheduler or args.scheduler_file:
        res = _on_dask(args, lambda executor: tune(args.controller, args.arm, out, executor=executor, **kw))
    else:
        res = tune(args.controller, args.arm, out, workers=args.workers, **kw)
    wall = time.perf_counter() - t0
    print((out / "report.md").read_text(encoding="utf-8"))
    steps = ", ".join(f"{step} {t:.1f} s" for step, t in res.timings.items())
    print(
        f"{res.trials} trials in {wall:.0f} s ({steps}); wrote {out / 'best.toml'}, trials.parquet, "
        "report.md, progress.png, pareto.png"
    )
    if args.readme:
        from .._io import replace_marked_section

        argv = " ".join(a if " " not in a and ";" not in a else f'"{a}"' for a in args.argv)
        replace_marked_section(
            args.readme,
            marker,
            f"`ftsmc {argv}` ({res.trials} trials in {wall / 60:.1f} min "
            f"on {os.cpu_count()} cores):\n\n" + report(res, title=False),
        )
        print(f"updated {args.readme}")
    held = res.heldout_verdict
    if held is not None and not held.feasible:  # the validation's finding, said on screen as in report.md
        print(
            "ftsmc: warning: the best gains break a constraint on held-out cases (never seen by the search): "
            + "; ".join(held.violations[:4]),
            file=sys.stderr,
        )
    if not res.verdict.feasible:
        from ..tune import binding, startup_hint

        what = (
            f"none of the {res.trials} candidates kept every constraint on the search cases"
            if res.feasible_trials == 0
            else "the best gains break a constraint on the search cases at the validation step"
        )
        print(
            f"ftsmc: warning: {what}; binding: {binding(res.verdict.violations)}; best.toml holds the closest "
            "anyway: " + "; ".join(res.verdict.violations[:4]),
            file=sys.stderr,
        )
        hint = startup_hint(res.verdict, args.T)
        if hint:
            print(f"ftsmc: note: {hint}", file=sys.stderr)
        return 1
    return 0
