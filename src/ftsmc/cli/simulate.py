"""``ftsmc simulate``: one closed-loop run — its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from ..errors import FtsmcError
from ..options import DEFAULT_ENGINE, ENGINES
from ..plants.flexible import FlexibleEngine
from ..plants.mujoco import INTEGRATORS, MujocoEngine
from ._common import (
    _assignment,
    _floats,
    _params_file,
    _params_flags,
    _plugin_flag,
    _positive_float,
    _positive_int,
    _progress,
    _robot_arg,
    _robot_flags,
)


def _limit_arg(text: str):
    return "urdf" if text.strip().lower() == "urdf" else _floats("--torque-limit")(text)


def add(sub: Any) -> None:
    """``ftsmc simulate``'s flags."""
    from ..controllers import CONTROLLERS
    from ..robots import robot_names
    from ..sensing import VELOCITY_SOURCES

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


def _engine_flags(p) -> None:
    """``--engine``, ``--integrator``, ``--mjcf``: the plant's engine (a scenario's engine and mujoco)."""
    p.add_argument(
        "--engine",
        choices=tuple(ENGINES),
        help="the plant's engine: pinocchio (ftsmc's loop, default), mujoco (needs ftsmc[mujoco]) or flexible "
        "(joints with elastic transmissions)",
    )
    p.add_argument("--integrator", choices=INTEGRATORS, help="with --engine mujoco: MuJoCo's integrator (default rk4)")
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
        if (args.engine or scn.engine) != MujocoEngine.name:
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
        if args.engine is None and "joint_stiffness" in flexible and scn.engine == DEFAULT_ENGINE:
            changes["engine"] = FlexibleEngine.name  # --joint-stiffness asks for the flexible plant
        if changes.get("engine", scn.engine) != FlexibleEngine.name:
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
    engine = str(res.meta.get("engine", DEFAULT_ENGINE))
    describe = getattr(ENGINES.get(engine), "describe", None)  # (a run of an engine not registered here: its name)
    engine += "" if describe is None else f" {describe(res.meta)}"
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


def run(args) -> int:
    from ..controllers import load_plugin
    from ..scenarios import Scenario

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
    from .._io import atomic_write_text, json_ready, staged_folder
    from ..viz.plots import plot_result, run_title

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
    from ..verdict import format_warnings

    print(format_warnings(res.warnings) if res.warnings else "no warnings: settled, within the limits")
    return 0


def _waypoints_csv(path: str, robot: Any) -> list[list[float]]:
    """``--waypoints FILE.csv``: one row per waypoint [rad]; a first row of joint names orders the columns as the
    robot's joints (each named once), else the columns are the robot's joints in order."""
    import csv

    from ..robots import load_robot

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
        from ..identification import measured

        log = measured(res, args.log_encoder_counts, args.log_torque_noise or 0.0, seed=scn.seed)
    frame_error = None
    if (res.meta.get("reference") or {}).get("kind") == "cartesian":
        from ..references import frame_errors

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


#: the fields whose defaults change what a run is; a scenario file leaving them out is told what it took
_SAID = ("robot", "controller", "q0", "reference", "disturbance", "T", "dt")


def _say_inherited(path: str, scn) -> None:
    """One line naming the defaults a scenario file took for the fields it left out."""
    from ..scenarios import ScenarioError, read_toml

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
    from ..tomlfiles import load_tuned_for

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
    from ..compare import arm_identity
    from ..tomlfiles import load_tuned_for

    made = load_tuned_for(params_file) or {}
    if "arm_model" in made and isinstance(robot, str) and arm_identity(robot) != made["arm_model"]:
        print(
            f"ftsmc: warning: {params_file} holds gains tuned on {made.get('arm')} (model {made['arm_model']}); this "
            f"run's robot {robot} is another model: the gains' limits and robustness were judged on that one",
            file=sys.stderr,
        )


def _params_file_sensing(path: str) -> dict[str, Any]:
    """A parameters file's ``[sensing]`` table (a tune's estimator parameters), or ``{}``."""
    from ..scenarios import read_toml

    _, data = read_toml(path, "parameters file")
    table = data.get("sensing")
    if table is None:
        return {}
    if not isinstance(table, dict):
        raise FtsmcError(f"{path}: sensing must be a table of the estimator's parameters; got {table!r}")
    return dict(table)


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
