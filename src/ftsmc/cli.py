"""The ``ftsmc`` command line: ``paper``, ``simulate``, ``replay``, ``sweep``, ``compare``, ``tune``, ``bench``.

Errors of the toolkit are printed as one line, ``ftsmc: error: …``, with exit status 2;
nothing is half-written (every file is replaced atomically).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import sys
import warnings
from pathlib import Path
from typing import Any, Sequence

from ._io import check_markers, file_in_the_way
from .errors import FtsmcError, MissingMeshWarning
from .options import ENGINES, MUJOCO_INTEGRATORS


def _positive_float(name: str):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number; got {text!r}") from None
        if not math.isfinite(v) or v <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be a finite number > 0; got {text!r}")
        return v

    return parse


def _positive_int(name: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer; got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= 1; got {text!r}")
        return v

    return parse


def _floats(name: str):
    def parse(text: str) -> list[float]:
        try:
            vals = [float(x) for x in text.replace(",", " ").split()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be numbers separated by commas; got {text!r}") from None
        if not vals or not all(math.isfinite(v) for v in vals):
            raise argparse.ArgumentTypeError(f"{name} must be finite numbers separated by commas; got {text!r}")
        return vals

    return parse


def _assignment(name: str, numbers_only: bool = True):
    def parse(text: str) -> tuple[str, Any]:
        key, sep, val = text.partition("=")
        try:
            v: Any = float(val)
        except ValueError:
            v = None if numbers_only or not val.strip() else val.strip()
        if not sep or not key.strip() or v is None:
            raise argparse.ArgumentTypeError(
                f"{name} must be NAME={'NUMBER' if numbers_only else 'VALUE'}; got {text!r}"
            )
        if isinstance(v, float) and not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} {key.strip()}: expected a finite number, got {val.strip()!r}")
        return key.strip(), v

    return parse


def _limit_arg(text: str):
    return "urdf" if text.strip().lower() == "urdf" else _floats("--torque-limit")(text)


def _progress(args) -> bool:
    """Whether to draw progress bars: not with ``--no-progress``, and not where stderr is no terminal (a log
    file would keep a frozen ``0%|`` bar line before the command's own output)."""
    return not args.no_progress and sys.stderr.isatty()


def _robot_arg(text: str | None) -> str | None:
    """A robot given on the command line: a name as given, a file (a URDF, an arm file) as its
    absolute path, so that the scenarios a command writes (``scenario.toml``, a sweep's log) name it
    from any folder (a scenario file's relative paths are its own folder's)."""
    from .robots import robot_names

    if text is None or text in robot_names() or not Path(text).is_file():
        return text
    return str(Path(text).resolve())


def _lock(text: str) -> tuple[str, float]:
    if "=" not in text:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"--lock-joint must be NAME or NAME=ANGLE; got {text!r}")
        return text.strip(), 0.0
    return _assignment("--lock-joint")(text)


def _robot_flags(p: argparse.ArgumentParser, ee: bool = True) -> None:
    p.add_argument(
        "--package-dir",
        action="append",
        metavar="DIR",
        help="a folder searched first for package:// meshes (repeatable; then ROS_PACKAGE_PATH, "
        "the URDF's ancestors and example-robot-data are searched)",
    )
    p.add_argument(
        "--lock-joint",
        action="append",
        type=_lock,
        metavar="NAME[=ANGLE]",
        help="lock a joint at ANGLE [rad] (default 0; repeatable)",
    )
    if ee:
        p.add_argument(
            "--ee-frame",
            metavar="FRAME",
            help="frame where --payload is attached (default: the child link of the last joint)",
        )


def _executor_flags(p: argparse.ArgumentParser) -> None:
    """Where a study's runs go: a local pool or a Dask cluster (sweep, compare, tune)."""
    p.add_argument("--workers", type=_positive_int("--workers"), default=None, help="local processes")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="a Dask scheduler address (tcp://host:port); needs ftsmc[dask]",
    )
    p.add_argument(
        "--scheduler-file",
        default=None,
        metavar="FILE",
        help="a Dask scheduler file (as dask-jobqueue and dask-mpi write it)",
    )
    p.add_argument(
        "--connect-timeout",
        type=_positive_float("--connect-timeout"),
        default=5.0,
        metavar="SECONDS",
        help="how long to try to reach the scheduler (default 5)",
    )


class _Parser(argparse.ArgumentParser):
    """argparse with ftsmc's one error format: ``ftsmc: error: …`` and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(2, f"ftsmc: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    """The command line: each command's flags from its own function (the flags several share from
    ``_plugin_flag``, ``_executor_flags``, ``_engine_flags``, …, defined once)."""
    from ._version import __version__

    p = _Parser(prog="ftsmc", description="Fixed-time sliding-mode control of robot manipulators.")
    p.add_argument("--version", action="version", version=f"ftsmc {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in (
        _paper_command,
        _simulate_command,
        _replay_command,
        _plot_command,
        _sweep_command,
        _compare_command,
        _tune_command,
        _export_command,
        _identify_command,
        _excite_command,
        _bench_command,
    ):
        command(sub)
    return p


def _paper_command(sub: Any) -> None:
    """``ftsmc paper``'s flags."""
    from .paper import SECTIONS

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


def _simulate_command(sub: Any) -> None:
    """``ftsmc simulate``'s flags."""
    from .controllers import CONTROLLERS
    from .robots import robot_names
    from .sensing import VELOCITY_SOURCES

    ps = sub.add_parser("simulate", help="run one scenario file and write run.npz, metrics and plots")
    ps.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help="scenario TOML file (default: the paper's 5.4); plug-ins it names are trusted code and run",
    )
    ps.add_argument("--out", default="results/run", help="output folder (default: results/run)")
    ps.add_argument(
        "--robot",
        help=f"robot: {', '.join(robot_names())}, a URDF path or an arm file ARM.toml (default: the "
        "scenario's; without a scenario the paper's two_link and its 5.4; another robot without a "
        "scenario takes the scenario defaults: no disturbance, a motion fitted to it)",
    )
    ps.add_argument(
        "--controller",
        type=str.lower,
        help=f"controller kind, any case: {', '.join(sorted(CONTROLLERS))}, or a --plugin's kind (default: anfnfsmc)",
    )
    ps.add_argument("--q0", type=_floats("--q0"), help="initial positions [rad], comma-separated")
    ps.add_argument(
        "--T",
        type=_positive_float("--T"),
        help="horizon [s] (default: the scenario's, 6)",
    )
    ps.add_argument(
        "--dt",
        type=_positive_float("--dt"),
        help="RK4 step [s] (default: the scenario's, 1e-4)",
    )
    ps.add_argument("--control-period", type=_positive_float("--control-period"), help="ZOH period [s]")
    ps.add_argument(
        "--encoder-counts", type=_positive_int("--encoder-counts"), help="encoders' counts per revolution (q quantised)"
    )
    ps.add_argument(
        "--velocity",
        choices=VELOCITY_SOURCES,
        help="the law's q̇: measured (default) or estimated from the measured angles",
    )
    ps.add_argument(
        "--sensing",
        action="append",
        type=_assignment("--sensing"),
        metavar="NAME=NUMBER",
        help="a velocity estimator's parameter (repeatable): cutoff [Hz]; lipschitz [rad/s²], lambda1, lambda0, beta",
    )
    ps.add_argument(
        "--actuator",
        action="append",
        type=_assignment("--actuator"),
        metavar="NAME=NUMBER",
        help="the motors (repeatable; every joint): bandwidth [Hz] of a first-order torque lag, slew_rate [N·m/s]",
    )
    ps.add_argument(
        "--torque-limit",
        type=_limit_arg,
        help="|τ| limit [N·m], one or per joint, or 'urdf' (the URDF's effort limits)",
    )
    ps.add_argument("--mass-scale", type=_positive_float("--mass-scale"), help="plant link inertia factor")
    ps.add_argument("--payload", type=float, help="plant payload [kg]")
    ps.add_argument(
        "--disturbance",
        metavar="KIND[:NAME=NUMBER,…]",
        help="the torque disturbance [N·m]: none, paper, or a kind with its fields, e.g. "
        "sinusoid:amplitude=2,frequency=1 or step:amplitude=5,t0=1,duration=0.05 (as the scenario's [disturbance])",
    )
    _engine_flags(ps)
    ps.add_argument("--seed", type=int, help="noise seed")
    _params_flags(ps)
    _plugin_flag(ps, "; then --controller KIND runs it")
    _robot_flags(ps)
    ps.add_argument("--no-progress", action="store_true", help="no progress bar")
    ps.add_argument(
        "--waypoints",
        metavar="FILE.csv",
        help="the reference: joint waypoints [rad], one row each (a first row of joint names matches columns by "
        "name), planned from the run's start within half the velocity limits (the scenario's reference = "
        '{kind = "waypoints", …})',
    )
    ps.add_argument(
        "--goal",
        type=_floats("--goal"),
        metavar="Q1,…",
        help="the reference: one waypoint [rad], reached from the run's start within the limits",
    )
    ps.add_argument(
        "--log-encoder-counts",
        type=_positive_int("--log-encoder-counts"),
        metavar="COUNTS",
        help="also write log.npz, the run as an arm's sensors would log it (ftsmc identify reads it): angles "
        "rounded to COUNTS per revolution (e.g. 1048576, 20 bit), no velocity column",
    )
    ps.add_argument(
        "--log-torque-noise",
        type=float,
        metavar="NM",
        help="with log.npz: Gaussian noise [N·m] on its logged torques (default 0; seeded by --seed)",
    )


def _replay_command(sub: Any) -> None:
    """``ftsmc replay``'s flags."""
    pr = sub.add_parser(
        "replay",
        help="replay runs in meshcat: a self-contained HTML file, a video or a still "
        "(rendered headless by Chromium), or a live viewer",
    )
    pr.add_argument(
        "run",
        nargs="+",
        help="run.npz file(s) written by ftsmc simulate / ftsmc paper; several runs of "
        "one arm are drawn together (the first opaque, the others translucent)",
    )
    g = pr.add_mutually_exclusive_group(required=True)
    g.add_argument("--html", metavar="OUT.html", help="write a self-contained recording (no server, no port)")
    g.add_argument("--video", metavar="OUT.mp4", help="render a video (.mp4, .webm or .gif) headless; needs chromium")
    g.add_argument("--still", metavar="OUT.png", help="render one picture at --at SECONDS headless; needs chromium")
    g.add_argument("--live", action="store_true", help="serve a live viewer on 127.0.0.1 until Ctrl-C")
    pr.add_argument("--fps", type=_positive_float("--fps"), default=30.0, help="frames per second (default 30)")
    pr.add_argument(
        "--ghost-reference",
        action="store_true",
        help="also draw the first run's reference q_d(t) as a ghost arm (translucent, in the legend)",
    )
    pr.add_argument(
        "--at", type=float, default=0.0, metavar="SECONDS", help="with --still: the instant shown (default 0)"
    )
    pr.add_argument("--size", default="800x600", metavar="WxH", help="video / still size in pixels (default 800x600)")
    pr.add_argument(
        "--speed",
        type=_positive_float("--speed"),
        default=1.0,
        help="with --video: run seconds per video second (default 1)",
    )
    pr.add_argument("--camera", default="iso", help="view: iso (default), front, side, top, back; framed on the motion")
    pr.add_argument(
        "--camera-position", default=None, metavar="X,Y,Z", help="explicit camera position [m] (world frame)"
    )
    pr.add_argument(
        "--camera-target",
        default=None,
        metavar="X,Y,Z",
        help="with --camera-position: the point looked at [m] (default: the centre of the motion)",
    )
    pr.add_argument(
        "--label",
        action="append",
        default=None,
        metavar="NAME",
        help="legend name of each run, in order (default: its controller)",
    )
    pr.add_argument("--antialias", action="store_true", help="with --video / --still: smoother edges, ~3x slower")
    pr.add_argument(
        "--span",
        type=_floats("--span"),
        metavar="START,END",
        help="replay this part of the run only [s] (a recording holds at most 18,000 frames; a --still "
        "of a longer run records the second around --at by itself)",
    )
    pr.add_argument(
        "--render-timeout",
        type=_positive_float("--render-timeout"),
        default=60.0,
        metavar="SECONDS",
        help="with --video / --still: how long to wait for the page and each frame (default 60)",
    )
    pr.add_argument("--no-progress", action="store_true", help="no progress bar")
    pr.add_argument(
        "--exit-after",
        type=_positive_float("--exit-after"),
        default=None,
        metavar="SECONDS",
        help="with --live: stop after this many seconds",
    )
    pr.add_argument(
        "--robot",
        default=None,
        metavar="NAME_OR_PATH",
        help="the robot description to draw (default: the one the run names; use this when "
        "it moved); its joints must match the run's",
    )
    _robot_flags(pr, ee=False)


def _plot_command(sub: Any) -> None:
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


def _sweep_command(sub: Any) -> None:
    """``ftsmc sweep``'s flags."""
    pw = sub.add_parser("sweep", help="run a sweep file on a local process pool or a Dask cluster")
    pw.add_argument("sweep_file", metavar="SWEEP.toml")
    pw.add_argument("--out", default=None, help="output folder (default: results/sweeps/<file stem>)")
    _executor_flags(pw)
    pw.add_argument(
        "--chunk-size",
        type=_positive_int("--chunk-size"),
        default=None,
        help="runs per task, batched on the worker (default: about 4 tasks per worker, at most 64)",
    )
    pw.add_argument(
        "--retries", type=int, default=1, help="resubmissions of a task lost to a cluster fault (default 1)"
    )
    pw.add_argument("--retry-failed", action="store_true", help="re-run the runs recorded as failed")
    pw.add_argument(
        "--max-runs",
        type=_positive_int("--max-runs"),
        default=None,
        help="the largest grid taken (default 1,000,000); a larger one is refused before it starts",
    )
    pw.add_argument(
        "--allow-version-change",
        action="store_true",
        help="resume a folder whose log another ftsmc version wrote (refused otherwise)",
    )
    pw.add_argument(
        "--params-file",
        default=None,
        metavar="BEST.toml",
        help="the base scenario's controller parameters from a TOML's [params] table (ftsmc tune's best.toml)",
    )
    pw.add_argument("--no-progress", action="store_true", help="no progress bar")


def _compare_command(sub: Any) -> None:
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
        default="pinocchio",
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


def _tune_command(sub: Any) -> None:
    """``ftsmc tune``'s flags."""
    from .robots import robot_names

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
        default="pinocchio",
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


def _export_command(sub: Any) -> None:
    """``ftsmc export``'s flags."""
    from .robots import robot_names

    px = sub.add_parser(
        "export",
        help="a law and its gains as a C library that runs without Python (header, shared library, "
        "CMake package, C example, manifest)",
    )
    px.add_argument("--controller", required=True, type=str.lower, help="the law's kind (a --plugin's included)")
    px.add_argument(
        "--arm",
        default=None,
        help=f"the nominal model: {', '.join(robot_names())}, a URDF path or an arm file ARM.toml (default: the arm "
        "a --params-file's tune was made on, else two_link)",
    )
    px.add_argument("--out", required=True, help="the export folder (an earlier export there is replaced)")
    _params_flags(px)
    _plugin_flag(px)
    px.add_argument(
        "--target",
        default="host",
        help="the CPU the law's code is compiled for: host (this machine's, default), x86-64, x86-64-v2, "
        "x86-64-v3 or x86-64-v4; the manifest names it",
    )
    px.add_argument(
        "--period",
        type=_positive_float("--period"),
        default=1e-3,
        metavar="SECONDS",
        help="the control period the library runs at (default 1e-3; the first step's torque-rate limit)",
    )
    px.add_argument(
        "--rate-limit",
        type=float,
        default=0.0,
        metavar="NM_PER_S",
        help="the safety layer's torque-rate limit per joint [N·m/s] (default 0: none; libfranka's is 1000)",
    )


def _identify_command(sub: Any) -> None:
    """``ftsmc identify``'s flags."""
    from .robots import robot_names

    pi = sub.add_parser(
        "identify",
        help="measure the arm's rotor inertia, damping and friction from its logs; write an arm file",
    )
    pi.add_argument(
        "--arm", required=True, help=f"the arm: {', '.join(robot_names())}, a URDF path or an arm file ARM.toml"
    )
    pi.add_argument(
        "--log",
        action="append",
        required=True,
        metavar="LOG",
        help="a log (repeatable): .npz (t, q, tau, joint_names; or an ftsmc run.npz), .csv / .parquet (columns t, "
        "q.<joint>, tau.<joint>, optional v.<joint>), a ROS 2 bag (folder, .db3, .mcap) or a ROS 1 .bag",
    )
    pi.add_argument(
        "--topic", default="/joint_states", help="a bag's sensor_msgs/msg/JointState topic (default /joint_states)"
    )
    pi.add_argument("--out", required=True, help="the output folder: arm.toml, report.md, fit.png, identified.json")
    pi.add_argument(
        "--cutoff", type=_positive_float("--cutoff"), metavar="HZ", help="the low-pass cutoff (default: from the data)"
    )
    pi.add_argument(
        "--velocity-threshold",
        type=float,
        default=0.05,
        metavar="RAD_PER_S",
        help="samples slower than this are left out of a joint's fit (default 0.05)",
    )
    pi.add_argument(
        "--validate", action="append", metavar="LOG", help="a held-out log: print the prediction error on it"
    )
    pi.add_argument(
        "--fit",
        choices=("joints", "payload"),
        default="joints",
        help="joints: each joint's armature, damping, friction (default); payload: also a point-mass payload's mass "
        "and centre at --frame",
    )
    pi.add_argument(
        "--frame", help="with --fit payload: the frame the payload is fixed at (default: the arm's tool frame)"
    )


def _excite_command(sub: Any) -> None:
    """``ftsmc excite``'s flags."""
    from .robots import robot_names

    pe = sub.add_parser(
        "excite",
        help="design a Fourier excitation within the arm's limits: a scenario and a trajectory CSV for identify",
    )
    pe.add_argument(
        "--arm", required=True, help=f"the arm: {', '.join(robot_names())}, a URDF path or an arm file ARM.toml"
    )
    pe.add_argument("--T", type=_positive_float("--T"), default=30.0, help="the log's length [s] (default 30)")
    pe.add_argument("--out", required=True, help="the output folder: excitation.toml, trajectory.csv")
    pe.add_argument(
        "--rate", type=_positive_float("--rate"), default=1000.0, help="the CSV's sample rate [Hz] (default 1000)"
    )
    pe.add_argument(
        "--base-frequency", type=_positive_float("--base-frequency"), default=0.1, help="[Hz] (default 0.1)"
    )
    pe.add_argument("--harmonics", type=_positive_int("--harmonics"), default=5, help="per joint (default 5)")
    pe.add_argument(
        "--speed-fraction",
        type=_positive_float("--speed-fraction"),
        default=0.8,
        help="of the velocity limits (default 0.8)",
    )
    pe.add_argument("--seed", type=int, default=0, help="the optimiser's seed (default 0)")


def _bench_command(sub: Any) -> None:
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


def _cmd_paper(args) -> int:
    from .paper import reproduce, update_readme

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


def _params_flags(p: argparse.ArgumentParser) -> None:
    """A law's parameters: ``--params-file`` (a best.toml) and ``--param NAME=VALUE`` over it."""
    p.add_argument(
        "--params-file",
        default=None,
        metavar="BEST.toml",
        help="the law's parameters from a TOML's [params] table (ftsmc tune's best.toml); --param "
        "overrides single values",
    )
    p.add_argument(
        "--param",
        action="append",
        type=_assignment("--param", numbers_only=False),
        metavar="NAME=VALUE",
        help="a parameter of the law (repeatable), checked like a scenario's [params]",
    )


def _plugin_flag(p: argparse.ArgumentParser, then: str = "") -> None:
    """``--plugin``: a file or module defining a law, imported first (trusted code)."""
    p.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="FILE.py|MODULE",
        help="import a file or module defining a law first (trusted code: importing it runs it, as does a "
        f"scenario naming it; repeatable){then}",
    )


def _engine_flags(p) -> None:
    """``--engine``, ``--integrator``, ``--mjcf``: the plant's engine (a scenario's engine and mujoco)."""
    p.add_argument(
        "--engine",
        choices=tuple(ENGINES),
        help="the plant's engine: pinocchio (ftsmc's loop, default), mujoco (needs ftsmc[mujoco]) or flexible "
        "(joints with elastic transmissions)",
    )
    p.add_argument(
        "--integrator", choices=MUJOCO_INTEGRATORS, help="with --engine mujoco: MuJoCo's integrator (default rk4)"
    )
    p.add_argument(
        "--mjcf",
        metavar="ARM.xml",
        help="with --engine mujoco: an MJCF file as the plant (its joints matched to the robot's; servos "
        "replaced by torque motors)",
    )
    p.add_argument(
        "--joint-stiffness",
        metavar="K[,K...]",
        help="with --engine flexible (implied): the joints' transmission stiffness [N·m/rad], one number or one "
        "per joint (default: the arm file's joint_stiffness)",
    )
    p.add_argument(
        "--transmission-damping",
        metavar="D[,D...]",
        help="with --engine flexible: the transmissions' damping [N·m·s/rad], one number or one per joint (default 0)",
    )
    p.add_argument(
        "--measure",
        choices=("link", "motor"),
        help="with --engine flexible: what the law reads, the link side (default) or the motors",
    )


def _engine_changes(args, scn) -> dict[str, Any]:
    """The scenario fields ``--engine``, ``--integrator`` and ``--mjcf`` change."""
    changes: dict[str, Any] = {}
    if args.engine is not None:
        changes["engine"] = args.engine
    table = dict(scn.mujoco or {})
    if args.integrator is not None:
        table["integrator"] = args.integrator
    if args.mjcf is not None:
        table["mjcf"] = str(Path(args.mjcf).resolve())
    if table != dict(scn.mujoco or {}):
        if (args.engine or scn.engine) != "mujoco":
            raise FtsmcError("--integrator and --mjcf apply to --engine mujoco")
        changes["mujoco"] = table
    flexible = dict(scn.flexible or {})
    for flag, key in (("joint_stiffness", "joint_stiffness"), ("transmission_damping", "damping")):
        text = getattr(args, flag, None)
        if text is not None:
            flexible[key] = _numbers(f"--{flag.replace('_', '-')}", text)
    if getattr(args, "measure", None) is not None:
        flexible["measure"] = args.measure
    if flexible != dict(scn.flexible or {}):
        if args.engine is None and "joint_stiffness" in flexible and scn.engine == "pinocchio":
            changes["engine"] = "flexible"  # --joint-stiffness asks for the flexible plant
        if changes.get("engine", scn.engine) != "flexible":
            raise FtsmcError("--joint-stiffness, --transmission-damping and --measure apply to --engine flexible")
        changes["flexible"] = flexible
    return changes


def _numbers(flag: str, text: str) -> float | tuple[float, ...]:
    """``A[,B...]`` as one number or a tuple of them (their range checked by the options)."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise FtsmcError(
            f"{flag} must be one number or one per joint, comma-separated (e.g. 1e5); got {text!r}"
        ) from None
    return values[0] if len(values) == 1 else values


def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while handling a KeyboardInterrupt (its context or cause chain holds one)."""
    todo: list[BaseException] = [exc]
    seen: set[int] = set()
    while todo:
        e = todo.pop()
        if id(e) in seen:
            continue
        seen.add(id(e))
        if isinstance(e, KeyboardInterrupt):
            return True
        todo += [c for c in (e.__cause__, e.__context__) if c is not None]
    return False


def _disturbance_arg(text: str) -> dict[str, Any]:
    """``KIND[:NAME=NUMBER,…]`` as a scenario's disturbance table (checked by the scenario)."""
    kind, _, rest = text.partition(":")
    out: dict[str, Any] = {"kind": kind.strip()}
    for item in filter(None, (x.strip() for x in rest.split(","))):
        name, sep, value = item.partition("=")
        try:
            number = float(value)
        except ValueError:
            number = None
        if not sep or not name.strip() or number is None or not math.isfinite(number):
            raise FtsmcError(f"--disturbance fields must be NAME=NUMBER (e.g. step:amplitude=5,t0=1); got {item!r}")
        out[name.strip()] = number
    return out


def _plant_line(res) -> str:
    """What the plant applied, in one line: its engine and its joints' dynamics, each with its source."""
    jd = res.meta.get("joint_dynamics") or {}
    sources = jd.get("sources") or {}
    parts = []
    for key, unit in (("armature", "kg·m²"), ("damping", "N·m·s/rad"), ("friction", "N·m")):
        values = [float(x) for x in jd.get(key) or []]
        if any(values):
            lo, hi = min(values), max(values)
            where = " + ".join(_short_source(s) for s in str(sources.get(key, "")).split(" + ") if s)
            parts.append(
                f"{key} {lo:.3g}" + ("" if lo == hi else f"–{hi:.3g}") + f" {unit}" + (f" ({where})" if where else "")
            )
    engine = res.meta.get("engine", "pinocchio")
    if engine == "mujoco":
        mj = res.meta.get("mujoco") or {}
        engine += f" ({mj.get('integrator', 'rk4')}" + (f", {Path(mj['mjcf']).name}" if mj.get("mjcf") else "") + ")"
    if engine == "flexible":
        fl = res.meta.get("flexible") or {}
        K = fl.get("joint_stiffness")
        stiffness = (
            "the arm file's stiffness"
            if K is None
            else f"stiffness {min(K):.3g}" + ("" if min(K) == max(K) else f"–{max(K):.3g}") + " N·m/rad"
        )
        engine += f" ({stiffness}, the law reads the {fl.get('measure', 'link')} side)"
    mj_plant = res.meta.get("mjcf_plant") or {}
    pairing = ""
    if mj_plant.get("pairing") == "order":  # never silent: the MJCF's joints stand for the robot's by position
        pairing = "; joints paired by order: " + ", ".join(
            f"{a} ↔ {b}" for a, b in zip(res.meta.get("joint_names") or [], mj_plant.get("joints") or [])
        )
    return f"plant: {engine}; joint dynamics: " + ("; ".join(parts) if parts else "none (rigid bodies only)") + pairing


def _short_source(source: str) -> str:
    """``/long/path/urdf/arm.urdf <dynamics damping>`` as ``urdf/arm.urdf <dynamics damping>``."""
    path, _, tag = source.partition(" <")
    return f"{Path(path).parent.name}/{Path(path).name}" + (f" <{tag}" if tag else "")


def _sensing_of(args, scn) -> dict[str, Any]:
    """The run's sensing: the scenario's, then ``--velocity`` (another estimator drops the scenario's parameters), a
    ``--params-file``'s tuned estimator parameters, ``--sensing`` / ``--encoder-counts``; each override said."""
    sensing = dict(scn.sensing or {})
    if args.velocity is not None:
        if args.velocity != sensing.get("velocity", "measured"):  # another estimator: the scenario's parameters go
            sensing = {k: v for k, v in sensing.items() if k == "encoder_counts"}
        sensing["velocity"] = args.velocity
    tuned = _params_file_sensing(args.params_file) if args.params_file else {}
    if tuned and args.velocity is not None and tuned.get("velocity", args.velocity) != args.velocity:
        # the flag wins over the file, and says so: the file's estimator parameters belong to its estimator
        print(
            f"ftsmc: note: --velocity {args.velocity} overrides {args.params_file}'s velocity = "
            f"{tuned['velocity']!r}; its estimator parameters "
            f"({', '.join(k for k in tuned if k != 'velocity') or 'none'}) are not used",
            file=sys.stderr,
        )
        tuned = {k: v for k, v in tuned.items() if k == "encoder_counts"}
    if tuned:  # a tune's estimator parameters (best.toml's [sensing]), for a run that estimates q̇ too
        if sensing.get("velocity", "measured") == "measured":
            print(
                f"ftsmc: note: {args.params_file} holds estimator parameters ([sensing]) but this run "
                "measures q̇; they are not used",
                file=sys.stderr,
            )
        else:
            sensing.update(tuned)
    explicit = dict(args.sensing or ())
    if args.encoder_counts is not None:
        explicit["encoder_counts"] = args.encoder_counts
    for key, value in explicit.items():  # a flag over a tuned value: said, never silent
        if key in tuned and sensing.get("velocity", "measured") != "measured" and tuned[key] != value:
            print(
                f"ftsmc: note: --sensing {key}={value} overrides the tuned {key} = {tuned[key]} of {args.params_file}",
                file=sys.stderr,
            )
    sensing.update(explicit)
    return sensing


def _cmd_simulate(args) -> int:
    from .controllers import load_plugin
    from .scenarios import Scenario

    for plugin in args.plugin or ():
        load_plugin(plugin)
    args.robot = _robot_arg(args.robot)
    robot_opts: dict[str, Any] = {}
    if args.package_dir:
        robot_opts["package_dirs"] = [str(Path(d).resolve()) for d in args.package_dir]
    if args.lock_joint:
        robot_opts["lock_joints"] = dict(args.lock_joint)
    if args.ee_frame:
        robot_opts["ee_frame"] = args.ee_frame
    if args.scenario:
        scn = Scenario.load(args.scenario)
    elif args.robot not in (None, "two_link"):  # another arm: the scenario defaults (no d(t), a motion that fits it)
        # built with its loading options at once: a description that loads only with a joint locked (a mimic
        # joint) was refused before --lock-joint reached it (issue 38, 19)
        scn = Scenario(
            robot=args.robot,
            name=f"{args.controller or 'anfnfsmc'} on {Path(args.robot).stem}",
            **{k: (tuple(v) if isinstance(v, list) else v) for k, v in robot_opts.items()},  # type: ignore[arg-type]
        )
    else:
        scn = Scenario(name="paper 5.4", disturbance={"kind": "paper"})  # the paper's 5.4 names its d(t)
    if args.scenario:
        _say_inherited(args.scenario, scn)
    changes: dict[str, Any] = {}
    if args.plugin:
        changes["plugins"] = list(scn.plugins) + list(args.plugin)
    changes.update(robot_opts)
    if args.params_file:
        changes.update(_params_file(args.params_file, args.controller or scn.controller, "--params-file"))
    if args.param:
        changes["params"] = {
            **(changes.get("params") or (scn.params if args.controller in (None, scn.controller) else {})),
            **dict(args.param),
        }
    for flag, key in (
        ("robot", "robot"),
        ("controller", "controller"),
        ("T", "T"),
        ("dt", "dt"),
        ("control_period", "control_period"),
        ("mass_scale", "mass_scale"),
        ("payload", "payload"),
        ("seed", "seed"),
    ):
        v = getattr(args, flag)
        if v is not None:
            changes[key] = v
    if args.q0 is not None:
        changes["q0"] = tuple(args.q0)
    if args.waypoints is not None and args.goal is not None:
        raise FtsmcError("--waypoints and --goal each give the reference: give one")
    if args.waypoints is not None:
        changes["reference"] = {
            "kind": "waypoints",
            "points": _waypoints_csv(args.waypoints, changes.get("robot") or scn.robot),
        }
    elif args.goal is not None:
        changes["reference"] = {"kind": "waypoints", "points": [list(args.goal)]}
    changes.update(_engine_changes(args, scn))
    if args.disturbance is not None:
        changes["disturbance"] = _disturbance_arg(args.disturbance)
    sensing = _sensing_of(args, scn)
    if args.params_file:
        _say_tuned_for(args.params_file, sensing.get("velocity", "measured"))
        _say_tuned_arm(args.params_file, changes.get("robot") or scn.robot)
    if sensing != dict(scn.sensing or {}):
        changes["sensing"] = sensing
    if args.actuator:
        changes["actuator"] = {**(scn.actuator or {}), **dict(args.actuator)}
    if args.torque_limit is not None:
        tl = args.torque_limit
        changes["torque_limit"] = tl if tl == "urdf" else (tl[0] if len(tl) == 1 else tuple(tl))
    if changes:  # q0 and reference the scenario took by default are fitted again (robot, T)
        scn = scn.replace(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in changes.items()})
    if args.log_torque_noise is not None and args.log_encoder_counts is None:
        raise FtsmcError("--log-torque-noise needs --log-encoder-counts (the log.npz it adds noise to)")
    if args.log_torque_noise is not None and not (math.isfinite(args.log_torque_noise) and args.log_torque_noise >= 0):
        raise FtsmcError(f"--log-torque-noise must be a noise level >= 0 [N·m]; got {args.log_torque_noise!r}")
    res = scn.run(progress=_progress(args))
    out = Path(args.out)
    m = res.metrics()
    log, frame_error = _run_extras(args, res, scn)
    from ._io import atomic_write_text, json_ready, staged_folder
    from .viz.plots import plot_result, run_title

    with staged_folder(out) as stage:  # the folder holds the old run or this one, never a mix
        res.save(stage / "run.npz")
        atomic_write_text(
            stage / "metrics.json",
            json.dumps(
                json_ready(
                    {**m.to_dict(), "warnings": res.warnings, **({"frame_error": frame_error} if frame_error else {})}
                ),
                indent=2,
            )
            + "\n",
        )
        scn.save(stage / "scenario.toml")
        if log is not None:
            log.save(stage / "log.npz")
        auto = run_title(res)  # the scenario's name only where it says more than the title does
        plot_result(res, stage / "run.png", title=(f"{scn.name}: " if scn.name and scn.name not in auto else "") + auto)
    print(
        f"wrote {out / 'run.npz'}, {out / 'metrics.json'}, {out / 'scenario.toml'}, {out / 'run.png'}"
        + (f", {out / 'log.npz'}" if log is not None else "")
    )
    print(_plant_line(res))
    _say_plan(res, frame_error)
    print(_metrics_table(m, res.meta.get("joint_names")))
    from .verdict import format_warnings

    print(format_warnings(res.warnings) if res.warnings else "no warnings: settled, within the limits")
    return 0


def _waypoints_csv(path: str, robot: Any) -> list[list[float]]:
    """``--waypoints FILE.csv``: one row per waypoint [rad]; a first row of joint names orders the columns as the
    robot's joints (each named once), else the columns are the robot's joints in order."""
    import csv

    from .robots import load_robot

    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    except OSError as exc:
        raise FtsmcError(f"--waypoints: cannot read {path}: {exc.strerror or exc}") from None
    if not rows:
        raise FtsmcError(f"--waypoints: {path} holds no waypoint")
    names = load_robot(robot).joint_names if isinstance(robot, str) else robot.joint_names
    order = list(range(len(names)))
    try:
        [float(x) for x in rows[0]]
    except ValueError:
        header = [h.strip() for h in rows[0]]
        unknown = [h for h in header if h not in names]
        missing = [n for n in names if n not in header]
        if unknown or missing:
            raise FtsmcError(
                f"--waypoints: {path}'s header names "
                + (
                    f"joint {unknown[0]!r}, which the robot does not have"
                    if unknown
                    else f"no column for joint {missing[0]!r}"
                )
                + f"; the robot's joints: {', '.join(names)}"
            ) from None
        order = [header.index(n) for n in names]
        rows = rows[1:]
    out = []
    for i, r in enumerate(rows, start=1):
        if len(r) != len(order):
            raise FtsmcError(f"--waypoints: {path} row {i} has {len(r)} values for {len(names)} joints")
        try:
            out.append([float(r[k]) for k in order])
        except ValueError:
            raise FtsmcError(f"--waypoints: {path} row {i} holds {r!r}, not numbers [rad]") from None
    return out


def _run_extras(args, res, scn) -> tuple[Any, dict[str, Any] | None]:
    """What a run writes besides its own files: ``log.npz``'s log (``--log-encoder-counts``: the run as its sensors
    would log it) and, for a Cartesian path, the frame's path error (maxima and RMS, for metrics.json)."""
    log = None
    if args.log_encoder_counts is not None:
        from .identification import measured

        log = measured(res, args.log_encoder_counts, args.log_torque_noise or 0.0, seed=scn.seed)
    frame_error = None
    if (res.meta.get("reference") or {}).get("kind") == "cartesian":
        from .references import frame_errors

        fe = frame_errors(res, scn.robots()[0], (res.meta.get("reference_plan") or {}).get("frame"))
        frame_error = {k: v for k, v in fe.items() if k not in ("t", "position", "orientation")}
    return log, frame_error


def _say_plan(res, frame_error: dict[str, Any] | None) -> None:
    """What a planned reference came to (its notes, when it passes its waypoints) and a frame's path error."""
    if frame_error:
        print(
            f"{frame_error['frame']}: path error max {frame_error['position_max']:.3g} m (RMS "
            f"{frame_error['position_rms']:.3g}), orientation max {frame_error['orientation_max']:.3g} rad (RMS "
            f"{frame_error['orientation_rms']:.3g})"
        )
    plan = res.meta.get("reference_plan") or {}
    for note in plan.get("notes", []):
        print(f"ftsmc: note: the reference: {note}", file=sys.stderr)
    if plan.get("passing_times"):
        print(
            "the reference passes its waypoints at t = " + ", ".join(f"{x:.4g}" for x in plan["passing_times"]) + " s"
        )


def _xyz(flag: str, text: str) -> list[float]:
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise FtsmcError(f"{flag} must be three numbers X,Y,Z [m]; got {text!r}")
    return v


#: the figure formats ``ftsmc plot`` writes
PLOT_FORMATS = (".png", ".svg", ".pdf")


def _cmd_plot(args) -> int:
    from .results import Result
    from .viz.plots import plot_runs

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
            from .references import frame_errors
            from .robots import robot_from_source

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


def _cmd_replay(args) -> int:
    from .results import Result
    from .viz import meshcat as mc

    results = [Result.load(p) for p in args.run]
    if args.span is not None and len(args.span) != 2:
        raise FtsmcError(f"--span must be START,END [s]; got {len(args.span)} number(s)")
    span = mc.run_span(results, None if args.span is None else tuple(args.span))  # checked before any work
    span_arg = None if args.span is None else span
    if args.still:  # the names and the instant checked before any mesh is loaded
        mc.check_still(args.still, args.at, *span)
        span_arg = span_arg or mc.still_span(results, args.at, args.fps)
    if args.video:
        mc.check_video(args.video)
    robot = mc.robot_of(
        results[0],
        args.robot,
        package_dirs=args.package_dir or (),
        lock_joints=dict(args.lock_joint) if args.lock_joint else None,
    )
    camera: Any = args.camera
    if args.camera_position:
        camera = {"position": _xyz("--camera-position", args.camera_position)}
        if args.camera_target:
            camera["target"] = _xyz("--camera-target", args.camera_target)
    elif args.camera_target:
        raise FtsmcError("--camera-target needs --camera-position")
    if args.label is not None and len(args.label) != len(results):
        raise FtsmcError(f"--label given {len(args.label)} time(s) for {len(results)} run(s): give one per run")
    if (args.video or args.still) is None and (args.size != "800x600" or args.speed != 1.0 or args.antialias):
        raise FtsmcError("--size, --speed and --antialias apply to --video and --still")
    if args.live and len(results) > 1:
        raise FtsmcError("--live shows one run; for several, write --html or --video")
    if args.ghost_reference:
        if args.live:
            raise FtsmcError("--ghost-reference applies to --html, --video and --still")
        results, args.label = mc.with_reference(results, args.label)
    runs = results if len(results) > 1 else results[0]
    if args.html:
        path = mc.record(
            runs,
            args.html,
            robot=robot,
            fps=args.fps,
            camera=camera,
            labels=args.label,
            title=f"ftsmc replay of {', '.join(Path(p).name for p in args.run)}",
            span=span_arg,
        )
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
        return 0
    if args.video or args.still:
        import time

        from .viz.render import frame_times

        try:
            w, h = (int(x) for x in args.size.lower().split("x"))
        except ValueError:
            raise FtsmcError(f"--size must be WIDTHxHEIGHT in pixels, e.g. 800x600; got {args.size!r}") from None
        t0 = time.perf_counter()
        rp = mc.Replay(runs, robot=robot, fps=args.fps, camera=camera, labels=args.label, span=span_arg)
        if args.video:
            path = rp.to_video(
                args.video,
                size=(w, h),
                fps=args.fps,
                speed=args.speed,
                progress=_progress(args),
                antialias=args.antialias,
                timeout=args.render_timeout,
            )
            n = len(frame_times(rp.t0, rp.duration, args.fps, args.speed))
            print(
                f"wrote {path} ({n} frames at {args.fps:g} fps, {w}x{h}, {path.stat().st_size / 1e6:.1f} MB) "
                f"in {time.perf_counter() - t0:.1f} s"
            )
        else:
            path = rp.still(args.still, at=args.at, size=(w, h), antialias=args.antialias, timeout=args.render_timeout)
            print(f"wrote {path} (t = {args.at:g} s, {w}x{h}) in {time.perf_counter() - t0:.1f} s")
        return 0
    import time

    server, _ = mc.replay_live(runs, robot=robot, fps=args.fps, span=span_arg)
    try:
        print(f"meshcat viewer (loopback only): {server.web_url}", flush=True)
        print("Ctrl-C to stop", flush=True)
        t_end = None if args.exit_after is None else time.monotonic() + args.exit_after
        while t_end is None or time.monotonic() < t_end:
            time.sleep(0.1)
    finally:
        server.close()
    return 0


def _cmd_sweep(args) -> int:
    from .sweep import load_sweep, sweep

    if args.workers is not None and (args.scheduler or args.scheduler_file):
        raise FtsmcError(
            "--workers sets a local process pool; with --scheduler / --scheduler-file the cluster's "
            "workers run the sweep: give one or the other"
        )
    if args.scheduler and args.scheduler_file:
        raise FtsmcError("give --scheduler or --scheduler-file, not both")
    grid, opts = load_sweep(args.sweep_file)
    if args.params_file:
        import dataclasses

        from .scenarios import Scenario

        changes = _params_file(args.params_file, grid.base.controller, "--params-file")
        grid = dataclasses.replace(grid, base=Scenario.from_dict({**grid.base.to_dict(), **changes}))
    out = Path(args.out) if args.out else Path("results/sweeps") / Path(args.sweep_file).stem
    kw = dict(
        progress=_progress(args),
        retry_failed=args.retry_failed,
        chunk_size=args.chunk_size,
        retries=args.retries,
        allow_version_change=args.allow_version_change,
        **opts,
    )
    if args.max_runs is not None:
        kw["max_runs"] = args.max_runs
    if args.scheduler or args.scheduler_file:
        table = _on_dask(args, lambda executor: sweep(grid, out, executor=executor, **kw))
    else:
        table = sweep(grid, out, workers=args.workers, **kw)
    n_bad = len(table) - table.count("ok")
    n_warn = table.count(warned=True)
    files = [out / "table.parquet"] + ([out / "table.csv"] if (out / "table.csv").is_file() else [])
    print(
        f"{len(table)} runs: {len(table) - n_bad} ok, {n_bad} failed, {n_warn} with warnings (column 'warnings'); "
        f"table in {' and '.join(map(str, files))}"
    )
    if table.unfinished:
        print(
            f"ftsmc: error: {table.unfinished} run(s) unfinished after cluster faults ({table.faults[-1]}); "
            "run the same command again to finish them",
            file=sys.stderr,
        )
        return 3
    if len(table) and n_bad == len(table):
        print(f"ftsmc: error: every run failed; the first: {table.failed()[0]['error']}", file=sys.stderr)
        return 1
    return 0


def _on_dask(args, work):
    """``work(executor)`` on the Dask cluster the arguments name; an unreachable or malformed
    address is a one-line error."""
    try:
        from distributed import Client
    except ImportError:
        raise FtsmcError("--scheduler needs Dask: pip install 'ftsmc[dask]'") from None
    where = args.scheduler or args.scheduler_file
    if args.scheduler and "://" not in args.scheduler and ":" not in args.scheduler:
        raise FtsmcError(f"--scheduler must be an address like tcp://127.0.0.1:8786; got {args.scheduler!r}")
    if args.scheduler_file and not Path(args.scheduler_file).is_file():
        raise FtsmcError(f"--scheduler-file not found: {args.scheduler_file}")
    if args.scheduler_file:
        try:
            info = json.loads(Path(args.scheduler_file).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise FtsmcError(
                f"--scheduler-file {args.scheduler_file} is not a Dask scheduler file (JSON): {exc}"
            ) from None
        if not (isinstance(info, dict) and isinstance(info.get("address"), str)):
            raise FtsmcError(
                f"--scheduler-file {args.scheduler_file} names no scheduler address (a JSON table "
                'with "address", as dask scheduler --scheduler-file writes)'
            )
    try:
        client = (
            Client(args.scheduler, timeout=args.connect_timeout)
            if args.scheduler
            else Client(scheduler_file=args.scheduler_file, timeout=args.connect_timeout)
        )
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise FtsmcError(f"cannot reach the Dask scheduler {where} within {args.connect_timeout:g} s: {msg}") from None
    with client:
        return work(client.get_executor())


def _cmd_compare(args) -> int:
    from . import compare as cmp
    from .controllers import CONTROLLERS, load_plugin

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


#: the fields whose defaults change what a run is; a scenario file leaving them out is told what it took
_SAID = ("robot", "controller", "q0", "reference", "disturbance", "T", "dt")


def _say_inherited(path: str, scn) -> None:
    """One line naming the defaults a scenario file took for the fields it left out."""
    from .scenarios import ScenarioError, read_toml

    try:
        _, data = read_toml(path, "scenario file")
    except ScenarioError:
        return
    left = [k for k in _SAID if k not in data]
    if not left:
        return

    def show(k: str) -> str:
        v = getattr(scn, k)
        if isinstance(v, dict):
            return f"{k} = {v.get('kind', v)}"
        if isinstance(v, tuple):
            return f"{k} = {list(v)}"
        return f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"

    print(f"{path} leaves out {', '.join(left)}: the defaults " + ", ".join(show(k) for k in left), file=sys.stderr)


def _say_tuned_for(path: str, velocity: str) -> None:
    """A warning where a run estimates q̇ (``velocity``) with gains a tune found for measured velocities, or
    for another estimator (``best.toml``'s ``[tuned_for]``; issue 36: full-state gains under an estimate
    left the Gen3 37 rad off, and nothing said the gains were tuned for measured velocities)."""
    from .tomlfiles import load_tuned_for

    made = load_tuned_for(path)
    if made is None or velocity == "measured":
        return
    if made["velocity"] == "measured":
        why = f"with measured velocities (none of its {made['cases']} search cases estimated q̇)"
    elif made.get("estimator") not in (None, velocity):
        why = f"with q̇ estimated by {made['estimator']}, not {velocity}"
    else:
        return
    print(
        f"ftsmc: warning: {path} holds gains tuned {why}; this run estimates q̇ ({velocity}): the estimate's "
        "error meets gains never tried with it (tune with a case that estimates q̇, e.g. --cases naming "
        "'encoder 14 bit, velocity estimated')",
        file=sys.stderr,
    )


def _say_tuned_arm(params_file: str, robot: Any) -> None:
    """A warning where ``params_file``'s gains were tuned on another model than the run's ``robot``."""
    from .compare import arm_identity
    from .tomlfiles import load_tuned_for

    made = load_tuned_for(params_file) or {}
    if "arm_model" in made and isinstance(robot, str) and arm_identity(robot) != made["arm_model"]:
        print(
            f"ftsmc: warning: {params_file} holds gains tuned on {made.get('arm')} (model {made['arm_model']}); this "
            f"run's robot {robot} is another model: the gains' limits and robustness were judged on that one",
            file=sys.stderr,
        )


def _tuned_arm(params_file: str, given: str | None, flag: str) -> str:
    """The arm gains of ``params_file`` are for: the one its tune was made on (``[tuned_for] arm``) where ``given``
    is ``None`` (said), else ``given``, refused where it is another model than the tune's (``arm_model``)."""
    from .compare import arm_identity
    from .tomlfiles import load_tuned_for

    made = load_tuned_for(params_file) or {}
    if given is None:
        if "arm" not in made:
            return "two_link"
        print(f"ftsmc: note: {flag} {made['arm']} (the arm {params_file} was tuned on)", file=sys.stderr)
        return str(made["arm"])
    given = _robot_arg(given) or given
    if "arm_model" in made and arm_identity(given) != made["arm_model"]:
        raise FtsmcError(
            f"{params_file} holds gains tuned on {made.get('arm', 'another arm')} (model {made['arm_model']}); {flag} "
            f"{given} is another model (its rotor inertia, masses or joints differ): pass {flag} {made.get('arm')} or "
            "tune on this arm"
        )
    return given


def _params_file_sensing(path: str) -> dict[str, Any]:
    """A parameters file's ``[sensing]`` table (a tune's estimator parameters), or ``{}``."""
    from .scenarios import read_toml

    _, data = read_toml(path, "parameters file")
    table = data.get("sensing")
    if table is None:
        return {}
    if not isinstance(table, dict):
        raise FtsmcError(f"{path}: sensing must be a table of the estimator's parameters; got {table!r}")
    return dict(table)


def _params_file(path: str, controller: str, flag: str) -> dict[str, Any]:
    """``{"params": …}`` (and ``controller``) of a parameters file for a scenario of ``controller``."""
    from .scenarios import load_params_file

    kind, params = load_params_file(path)
    if kind is not None and kind != controller:
        raise FtsmcError(
            f"{flag} {path} holds parameters of {kind!r}, not of the scenario's controller "
            f"{controller!r}; pass --controller {kind} or another file"
        )
    return {"params": params}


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

    from . import compare as cmp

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


def _cmd_tune(args) -> int:
    from . import compare as cmp
    from .controllers import CONTROLLERS, load_plugin
    from .tune import reference_params, report, tune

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
        from ._io import replace_marked_section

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
        from .tune import binding, startup_hint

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


def _tune_missing(args, root: Path, arms, controllers, T: float, dt: float) -> None:
    """``compare --tuned``: tune every (arm, law) that has no finished tune under ``root``, with one
    budget and protocol (the tune's default robustness and held-out sets at the comparison's T and dt)."""
    from . import compare as cmp
    from .tune import tune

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


def _cmd_bench(args) -> int:
    from . import bench
    from ._io import atomic_write_text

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


def _cmd_identify(args) -> int:
    import time

    from .identification import identify, read_log, write_outputs
    from .robots import load_robot

    t0 = time.perf_counter()
    robot = load_robot(_robot_arg(args.arm) or args.arm)
    logs = [read_log(p, topic=args.topic) for p in args.log]
    held = [read_log(p, topic=args.topic) for p in args.validate or ()]
    if args.frame is not None and args.fit != "payload":
        raise FtsmcError("--frame names the payload's frame: give it with --fit payload")
    frame = (args.frame or robot.end_effector) if args.fit == "payload" else None
    ident = identify(robot, logs, cutoff=args.cutoff, velocity_threshold=args.velocity_threshold, payload_frame=frame)
    validation = [ident.validate(g) for g in held]
    out = write_outputs(ident, args.out, validation)
    el = time.perf_counter() - t0
    print(
        f"identified {robot.name} from {len(logs)} log(s) in {el:.1f} s (cutoff {ident.cutoff:.3g} Hz): wrote "
        f"{out / 'arm.toml'}, {out / 'report.md'}, {out / 'fit.png'}, {out / 'identified.json'}"
    )
    w = max(5, *(len(n) for n in ident.joint_names))
    print(
        f"{'joint':<{w}}  {'armature [kg·m²]':>22}  {'damping [N·m·s/rad]':>22}  {'friction [N·m]':>22}  residual [N·m]"
    )
    for j, name in enumerate(ident.joint_names):
        cells = [
            f"{ident.estimate[k][j]:.5g} ± {ident.interval[k][j]:.2g}" for k in ("armature", "damping", "friction")
        ]
        print(f"{name:<{w}}  " + "  ".join(f"{c:>22}" for c in cells) + f"  {ident.residual_rms[j]:.3g}")
    if ident.payload is not None:
        pl = ident.payload
        com = ", ".join(f"{c:.4g} ± {h:.2g}" for c, h in zip(pl.com, pl.com_interval))
        print(f"payload at {pl.frame}: {pl.mass:.5g} ± {pl.mass_interval:.2g} kg, centre ({com}) m")
    for val in validation:
        rel = ", ".join(f"{100 * r:.2f} %" for r in val["relative"])
        print(f"held-out {val['log']['name']}: RMS torque error per joint {rel} of the torque's RMS")
    for msg in ident.notes:
        print(f"ftsmc: note: {msg}", file=sys.stderr)
    for msg in ident.warnings:
        print(f"ftsmc: warning: {msg}", file=sys.stderr)
    return 0


def _cmd_excite(args) -> int:
    import tomli_w

    from ._io import staged_folder
    from .identification import excite, scenario_table
    from .robots import load_robot, robot_names

    arm = _robot_arg(args.arm) or args.arm
    robot = load_robot(arm)
    ex = excite(
        robot,
        args.T,
        base_frequency=args.base_frequency,
        harmonics=args.harmonics,
        speed_fraction=args.speed_fraction,
        seed=args.seed,
    )
    arm_ref = arm if arm in robot_names() else str(Path(arm).resolve())
    rows = ex.samples(args.rate)
    n = robot.nv
    header = ["t"] + [f"{k}.{j}" for k in ("q", "v", "a") for j in robot.joint_names]
    out = Path(args.out)
    with staged_folder(out) as stage:
        text = (
            f"# An excitation of {robot.name} for ftsmc identify (ftsmc excite); ftsmc simulate runs it\n"
            + tomli_w.dumps(scenario_table(ex, arm_ref))
        )
        (stage / "excitation.toml").write_text(text, encoding="utf-8")
        with open(stage / "trajectory.csv", "w", encoding="utf-8") as fh:
            fh.write(",".join(header) + "\n")
            for r in rows:
                fh.write(",".join(f"{x:.10g}" for x in r) + "\n")
    use = ex.usage
    print(
        f"wrote {out / 'excitation.toml'}, {out / 'trajectory.csv'} ({rows.shape[0]} rows at {args.rate:g} Hz, "
        f"{n} joints)"
    )
    for j, name in enumerate(robot.joint_names):
        print(
            f"{name}: condition {ex.condition[j]:.3g}; uses {100 * use['position_range'][j]:.0f} % of its range, "
            f"{100 * use['velocity'][j]:.0f} % of its velocity limit, "
            f"{100 * use['effort'][j]:.0f} % of its effort limit"
        )
    return 0


def _cmd_export(args) -> int:
    import time

    from .export import export

    t0 = time.perf_counter()
    params = dict(args.param or [])
    arm = _tuned_arm(args.params_file, args.arm, "--arm") if args.params_file else (args.arm or "two_link")
    manifest = export(
        args.controller,
        args.out,
        arm=arm,
        params=params,
        params_file=args.params_file,
        plugins=args.plugin,
        target=args.target,
        period=args.period,
        rate_limit=args.rate_limit,
    )
    chk = manifest["checks"]["against_controller_step"]
    tgt = manifest["target"]
    if chk is None:
        print(f"exported {manifest['law']['label']} on {manifest['arm']['name']} to {args.out} (target "
              f"{tgt['triple']}, {tgt['cpu']})")  # fmt: skip
        print(f"ftsmc: warning: {manifest['checks']['skipped']}", file=sys.stderr)
        return 0
    print(
        f"exported {manifest['law']['label']} on {manifest['arm']['name']} ({manifest['arm']['nv']} joints) to "
        f"{args.out} in {time.perf_counter() - t0:.1f} s: lib/libftsmc_law.so, include/ftsmc_law.h, model.txt, "
        f"example/, manifest.json"
    )
    print(
        f"target {tgt['triple']} ({tgt['cpu']}); checked against Controller.step on {chk['states']} random "
        f"states: largest relative difference {chk['max_rel_diff']:.2g}"
    )
    return 0


def _metrics_table(m, names: Any = None) -> str:
    """The metrics per joint, each row named as the warnings name it (the plant's joint names)."""

    def t(v: float) -> str:
        return f"{v:>12.4f}" if math.isfinite(v) else f"{'not settled':>12}"

    n = len(m.iae)
    names = [str(x) for x in names] if isinstance(names, list) and len(names) == n else [str(j + 1) for j in range(n)]
    w = max(5, *(len(x) for x in names))
    rows = [
        f"{'joint':<{w}}  IAE [rad·s]  ITAE [rad·s²]  settling [s]  reaching [s]  peak |τ| [N·m]  variation [N·m/s]"
    ]
    for j in range(n):
        rows.append(
            f"{names[j]:<{w}}  {m.iae[j]:>11.5f}  {m.itae[j]:>13.5f}  {t(m.settling_time[j])}  "
            f"{t(m.reaching_time[j])}  {m.peak_torque[j]:>14.3f}  {m.torque_variation[j]:>17.4g}"
        )
    return "\n".join(rows)


def _on_sigterm(signum, frame):  # turn SIGTERM into a clean exit so finally-blocks and cleanups run
    raise SystemExit(128 + signum)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """ftsmc's own warnings as one line (``ftsmc: warning: …``); others as Python prints them."""
    if issubclass(category, MissingMeshWarning):
        print(f"ftsmc: warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def _check_outputs(args) -> None:
    """Every output folder the command will write can be made: a file in the way is an error before
    any work is done (not after the run, its results thrown away)."""
    places = []
    if getattr(args, "out", None):  # a folder, but ftsmc plot's is a figure: its folder then
        places.append(("--out", Path(args.out).parent if args.command == "plot" else Path(args.out)))
    for flag in ("html", "video", "still", "readme"):
        if getattr(args, flag, None):
            places.append((f"--{flag}", Path(getattr(args, flag)).parent))
    for flag, folder in places:
        blocker = file_in_the_way(folder)
        if blocker is not None:
            raise FtsmcError(f"{flag}: cannot make the folder {folder}: {blocker} is a file")


def main(argv: Sequence[str] | None = None) -> int:
    os.environ.setdefault("MPLBACKEND", "Agg")
    signal.signal(signal.SIGTERM, _on_sigterm)
    args = _parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command as given, for a page's block
    shown, warnings.showwarning = warnings.showwarning, _show_warning
    try:
        _check_outputs(args)
        if args.command == "paper":
            return _cmd_paper(args)
        if args.command == "simulate":
            return _cmd_simulate(args)
        if args.command == "bench":
            return _cmd_bench(args)
        if args.command == "replay":
            return _cmd_replay(args)
        if args.command == "plot":
            return _cmd_plot(args)
        if args.command == "sweep":
            return _cmd_sweep(args)
        if args.command == "compare":
            return _cmd_compare(args)
        if args.command == "tune":
            return _cmd_tune(args)
        if args.command == "export":
            return _cmd_export(args)
        if args.command == "identify":
            return _cmd_identify(args)
        if args.command == "excite":
            return _cmd_excite(args)
    except FtsmcError as exc:
        print(f"ftsmc: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ftsmc: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (``ftsmc … | head``): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:  # e.g. an output folder that cannot be written
        print(f"ftsmc: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except ImportError as exc:  # a Ctrl-C inside a module's import surfaces as the import failing
        if _interrupted(exc):
            print("ftsmc: interrupted", file=sys.stderr)
            return 130
        raise
    finally:
        warnings.showwarning = shown
    return 1  # pragma: no cover


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
