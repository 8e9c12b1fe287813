r"""A robustness benchmark beyond the paper: arms × cases × controllers, on the sweep machinery.

Every arm tracks per-joint sinusoids (amplitude 0.2 rad at 0.4 Hz) about a home pose inside its
joint limits, starting 0.05 rad off; every case changes one thing (:data:`CASES`); every
controller runs with the gains of :data:`GAINS` on every arm and in every case.

**Gain rule** (the same for every arm and case, one per controller family): the paper's
Section 5 gains for the sliding-mode laws (the defaults of each law's parameters), adaptation
rate 10 for the adaptive ones (the paper's 1 builds the bound too slowly on arms far lighter than
its J = 5 kg·m² rotors), the fixed bound of NFNFSMC at its defaults, and ω_n = 5 rad/s, ζ = 1 for
computed torque. Nothing is tuned per arm or per case.

**Torque scale** of a joint: its URDF effort limit, or 50 N·m where the description has none
(or a placeholder ≥ 1e5 N·m, as the paper's arm). Disturbances and friction are fractions of it,
so a wrist with a 12 N·m motor is disturbed by what a 12 N·m motor would meet. The friction's
Coulomb part is smoothed over 0.01 rad/s, or wider where the arm's lightest joint needs it for RK4 at
the comparison's step to resolve it (:func:`friction_smoothing`; the xArm7's wrist, 1.4e-4 kg·m²,
at dt = 5e-4: 2.2 rad/s), so that the case measures the law, not the integrator.

The runs go through :func:`ftsmc.sweep.sweep` (a local pool or a Dask executor); the result is a
table (one row per run: arm, case, controller, settling time, IAE, RMS error over the second half,
peak torque, effort-limit excess, ∫τ², warnings), a heat map per arm (controllers × cases, the
late RMS error) and the error curves of each arm's hardest case.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ._io import atomic_write_text, csv_text, staged_folder
from .controllers import CONTROLLERS
from .errors import ParameterError
from .options import DEFAULT_ENGINE
from .references import reaching
from .robots import load_robot
from .scenarios import Scenario
from .sweep import parse_warnings, sweep
from .verdict import RK4_STABILITY

#: arms of the benchmark (names of :func:`ftsmc.load_robot`)
ARMS = ("two_link", "ur5", "panda", "xarm7")

#: the controllers and their parameters (the gain rule of the module docstring)
GAINS: dict[str, tuple[str, dict[str, Any]]] = {
    "ANFNFSMC (paper)": ("anfnfsmc", {"adaptation_rate": 10.0}),
    "ANFNFSMC (per joint)": ("anfnfsmc", {"adaptation_rate": 10.0, "adaptation": "per_joint"}),
    # the per-joint bound in N·m capped at each motor; then the same with its switching term on s (what
    # ftsmc tune holds for ANFNFSMC by default)
    "ANFNFSMC (torque)": ("anfnfsmc", {"adaptation_rate": 10.0, "adaptation": "torque"}),
    "ANFNFSMC (torque, on s)": ("anfnfsmc", {"adaptation_rate": 10.0, "adaptation": "torque", "switching_on": "s"}),
    "NFNFSMC": ("nfnfsmc", {}),
    "Controller 1": ("controller1", {}),
    "Controller 2": ("controller2", {}),
    "Controller 3": ("controller3", {}),
    "computed torque": ("computed_torque", {}),
}

#: torque scale of a joint without a usable effort limit [N·m]
DEFAULT_TORQUE_SCALE = 50.0


def gains_label(kind: str, params: dict[str, Any]) -> str:
    """The label of :data:`GAINS` for law ``kind`` with reference gains ``params``: the entry with exactly
    these parameters, else the law's first entry, else ``kind`` (a plug-in's law)."""
    mine = [(label, p) for label, (k, p) in GAINS.items() if k == kind]
    return next((label for label, p in mine if p == params), mine[0][0] if mine else kind)


def arm_label(arm: str) -> str:
    """An arm's name in tables and file names: a robot name as given, a URDF path or an arm file by
    its file's stem (not the whole path)."""
    return Path(arm).stem if arm.endswith((".urdf", ".toml", ".xml")) or "/" in arm or os.sep in arm else arm


def arm_identity(arm: str) -> str:
    """What a tune was made on, beyond the arm's name or path: a hash (SHA-256, 16 hex digits) of the
    plant's and the nominal model's every member (Pinocchio's serialisation), so that a folder keyed by a
    file's stem is never taken for another arm of the same stem, nor for the same file edited."""
    plant, nominal = load_robot(arm), load_robot(arm, nominal=True)
    digest = hashlib.sha256(plant.model.saveToString().encode() + b"|" + nominal.model.saveToString().encode())
    return digest.hexdigest()[:16]


def check_labels(arms: Sequence[str]) -> None:
    """Arms of one comparison need distinct labels (:func:`arm_label`: a file's stem): two files of one
    stem would share a table row, a heat map and a tune folder."""
    seen: dict[str, str] = {}
    for a in arms:
        label = arm_label(a)
        if label in seen and seen[label] != a:
            raise ParameterError(
                "arms",
                f"have distinct names: {seen[label]!r} and {a!r} are both labelled {label!r} (rename one file)",
                list(arms),
            )
        seen[label] = a


def torque_scale(robot) -> list[float]:
    """Per joint: the URDF effort limit, or :data:`DEFAULT_TORQUE_SCALE` without one (or ≥ 1e5)."""
    return [float(e) if e is not None and 0 < e < 1e5 else DEFAULT_TORQUE_SCALE for e in robot.limits()["effort"]]


def friction_smoothing(viscous: Any, coulomb: Any, inv_inertia: Any, dt: float) -> float:
    """The friction cases' ``smoothing`` [rad/s]: :data:`FRICTION_SMOOTHING`, or wider where a joint
    needs it for the RK4 step to resolve the friction: its steepest slope over the joint's inertia,
    ``(viscous + coulomb/smoothing) (M⁻¹)_ii dt``, at most half of RK4's stability limit (at most
    0.9 of it where the viscous part alone takes half; the verdict's ``stiff_friction``: a light wrist
    otherwise makes the case the integrator's, not the law's). ``inv_inertia`` is ``(M⁻¹(q0))_ii``
    per joint."""
    need = FRICTION_SMOOTHING
    for v, c, m in zip(np.asarray(viscous, float), np.asarray(coulomb, float), np.asarray(inv_inertia, float)):
        share = 0.5 if v * m * dt < 0.5 * RK4_STABILITY else 0.9
        room = share * RK4_STABILITY / (m * dt) - v  # what the Coulomb slope may take
        if c > 0 and room > 0:
            need = max(need, c / room)
    return float(need)


#: the friction cases' smoothing where the step resolves it [rad/s] (see :func:`friction_smoothing`)
FRICTION_SMOOTHING = 0.01


def _fixed_smoothing(viscous: Any, coulomb: Any) -> float:
    """:data:`FRICTION_SMOOTHING` for any friction (the case tables' names, read off no arm)."""
    return FRICTION_SMOOTHING


def _cases(tau: list[float], T: float = 3.0, sm: Any = _fixed_smoothing) -> dict[str, dict[str, Any]]:
    """Scenario changes per case, for joints of torque scale ``tau`` [N·m] and a horizon ``T`` [s]
    (the impact comes at 0.4 T); ``sm(viscous, coulomb)`` the friction's smoothing [rad/s]."""
    t = np.asarray(tau)
    return {
        "nominal": {},
        "mass +15 %, 1 kg payload": {"mass_scale": 1.15, "payload": 1.0},
        "paper's d(t)": {"disturbance": {"kind": "paper"}},
        "sinusoid 5 %": {"disturbance": {"kind": "sinusoid", "amplitude": (0.05 * t).tolist(), "frequency": 1.0}},
        "impact 30 %, 20 ms": {
            "disturbance": {"kind": "step", "amplitude": (0.3 * t).tolist(), "t0": 0.4 * T, "duration": 0.02}
        },
        "random 3 %, 5 Hz": {
            "disturbance": {"kind": "random", "std": (0.03 * t).tolist(), "bandwidth": 5.0, "seed": 1}
        },
        "friction": {
            "friction": {
                "viscous": (0.01 * t).tolist(),
                "coulomb": (0.02 * t).tolist(),
                "smoothing": sm(0.01 * t, 0.02 * t),
            }
        },
        "noise": {"noise_std": [1e-4, 1e-3]},
        "ZOH 1 kHz": {"control_period": 1e-3},
        "delay 2 ms": {"control_period": 1e-3, "delay": 2},
    }


#: the cases (names; their changes scale with each arm's torques, see :func:`_cases`)
CASES = tuple(_cases([1.0]))


def _heldout_cases(
    tau: list[float], T: float, home: list[float], sm: Any = _fixed_smoothing
) -> dict[str, dict[str, Any]]:
    """Cases that no tuning sees (``ftsmc tune`` validates on them): other amplitudes, frequencies,
    instants and seeds than :func:`_cases`, a faster reference and combinations of changes
    (``sm`` as in :func:`_cases`)."""
    t = np.asarray(tau)
    n = len(home)
    return {
        "sinusoid 8 %, 2.5 Hz": {
            "disturbance": {"kind": "sinusoid", "amplitude": (0.08 * t).tolist(), "frequency": 2.5, "phase": 1.0}
        },
        "random 5 %, 8 Hz, seed 7": {
            "disturbance": {"kind": "random", "std": (0.05 * t).tolist(), "bandwidth": 8.0, "seed": 7}
        },
        "impact 40 %, 10 ms, late": {
            "disturbance": {"kind": "step", "amplitude": (-0.4 * t).tolist(), "t0": 0.3 * T, "duration": 0.01}
        },
        "mass +25 %, 2 kg payload": {"mass_scale": 1.25, "payload": 2.0},
        "faster reference 0.6 Hz": {
            "reference": {"kind": "sinusoid", "offset": list(home), "amplitude": [0.15] * n, "frequency": [0.6] * n}
        },
        "friction + ZOH 1 kHz": {
            "control_period": 1e-3,
            "friction": {
                "viscous": (0.02 * t).tolist(),
                "coulomb": (0.01 * t).tolist(),
                "smoothing": sm(0.02 * t, 0.01 * t),
            },
        },
    }


#: the held-out cases (see :func:`_heldout_cases`)
HELDOUT_CASES = tuple(_heldout_cases([1.0], 3.0, [0.0]))


def _robustness_cases(home: Sequence[float], within: Any = np.asarray) -> dict[str, dict[str, Any]]:
    """Cases of the start and of the model (issue 36): ``ftsmc tune``'s default robustness set holds them
    beside :data:`CASES`, so that gains are never tuned for one start and one exact plant. A start 0.3 rad
    above and one 0.3 rad below the reference on every joint (at rest, ``within(q)`` keeping it inside the
    joint limits; gravity makes the two directions differ), and the
    plant's rotor inertia halved and doubled and its damping doubled — the plant's alone: the law's nominal
    model keeps the description's (an arm without rotor inertia or damping runs them as the nominal case)."""
    h = np.asarray(home, dtype=float)
    return {
        "start 0.3 rad above": {"q0": np.asarray(within(h + 0.3), dtype=float).tolist()},
        "start 0.3 rad below": {"q0": np.asarray(within(h - 0.3), dtype=float).tolist()},
        "rotor inertia × 0.5": {"armature_scale": 0.5},
        "rotor inertia × 2": {"armature_scale": 2.0},
        "damping × 2": {"damping_scale": 2.0},
    }


def _heldout_robustness_cases(home: Sequence[float], within: Any = np.asarray) -> dict[str, dict[str, Any]]:
    """The held-out cases of the start and of the model (as :func:`_robustness_cases`, other values): a start
    0.2 rad off with the sign alternating from joint to joint, the rotor inertia at 0.3 of the description's
    with half its damping, and the friction doubled with a 1 kg payload."""
    h = np.asarray(home, dtype=float)
    signs = np.where(np.arange(h.size) % 2 == 0, 1.0, -1.0)
    return {
        "start 0.2 rad, alternating": {"q0": np.asarray(within(h + 0.2 * signs), dtype=float).tolist()},
        "rotor inertia × 0.3, damping × 0.5": {"armature_scale": 0.3, "damping_scale": 0.5},
        "friction × 2, 1 kg payload": {"friction_scale": 2.0, "payload": 1.0},
    }


#: the model-error scales of a case and what each multiplies (the robot's attribute, its name in words)
MODEL_SCALES = {
    "armature_scale": ("armature", "rotor inertia"),
    "damping_scale": ("damping", "damping"),
    "friction_scale": ("coulomb_friction", "Coulomb friction"),
}


def nominal_plant_cases(
    arm: str, cases: Sequence[str], custom: dict[str, dict[str, Any]] | None = None
) -> dict[str, str]:
    """The cases of ``cases`` that would run ``arm``'s nominal plant, each with why: a case whose every change
    scales a model quantity (:data:`MODEL_SCALES`) the arm's description leaves at zero (the UR5 has no
    rotor inertia or damping: "rotor inertia × 2" is its nominal case). A tune leaves them out and says so,
    rather than claim a robustness it never tested."""
    robot = load_robot(arm)
    home = [0.0] * robot.nv
    table = {**_robustness_cases(home), **_heldout_robustness_cases(home), **(custom or {})}
    out = {}
    for case in cases:
        changes = table.get(case)
        if not isinstance(changes, dict) or not changes or any(k not in MODEL_SCALES for k in changes):
            continue
        zero = [MODEL_SCALES[k][1] for k in changes if not np.any(getattr(robot, MODEL_SCALES[k][0]))]
        if len(zero) == len(changes):
            out[case] = f"the arm's description has no {' or '.join(zero)} to scale"
    return out


#: the cases of the start and of the model in ``ftsmc tune``'s default robustness set (see
#: :func:`_robustness_cases`); ``ftsmc compare`` runs them when named
ROBUSTNESS_CASES = tuple(_robustness_cases([0.0]))
#: ... and in its default held-out cases (see :func:`_heldout_robustness_cases`)
HELDOUT_ROBUSTNESS_CASES = tuple(_heldout_robustness_cases([0.0]))


def _sensing_cases() -> dict[str, dict[str, Any]]:
    """Cases of real sensors and motors (:mod:`ftsmc.sensing`), the same on every arm: 14-bit encoders
    with the velocity estimated by the fixed-time differentiator at 1 kHz (L = 100 rad/s²); motors
    lagging at 50 Hz; a torque slew limit of 5 kN·m/s."""
    return {
        "encoder 14 bit, velocity estimated": {
            "control_period": 1e-3,
            "sensing": {"encoder_counts": 16384, "velocity": "fixed_time", "lipschitz": 100.0},
        },
        "motor 50 Hz": {"actuator": {"bandwidth": 50.0}},
        "slew 5 kN·m/s": {"actuator": {"slew_rate": 5000.0}},
    }


#: the sensing and actuator cases (see :func:`_sensing_cases`): compared by default, not in tune's
#: default robustness set (name them with ``--cases``)
SENSING_CASES = tuple(_sensing_cases())
#: a run whose late RMS error exceeds this flails: its figure is chaotic, the table says "flails" [rad]
FLAIL_RAD = 1.0
#: a run whose torque sat at its limit for more than this share of its samples is "saturated": its
#: error is a property of the clipping (deterministic, but chaotic in the inputs), not of the law
SATURATED_SHARE = 0.5


#: the scenario fields a comparison or a tune sets itself, which a case may not change
STUDY_FIELDS = ("robot", "controller", "params", "T", "dt", "name", "plugins", "engine", "mujoco", "log_every")


def scenarios(
    arms: Sequence[str] = ARMS,
    cases: Sequence[str] | None = None,
    controllers: dict[str, tuple[str, dict[str, Any]]] | None = None,
    *,
    T: float = 3.0,
    dt: float = 5e-4,
    plugins: Sequence[str] = (),
    custom: dict[str, dict[str, Any]] | None = None,
    per_arm: dict[str, dict[str, tuple[str, dict[str, Any]]]] | None = None,
    engine: str = DEFAULT_ENGINE,
    reach: bool = False,
) -> list[Scenario]:
    """The benchmark's scenarios, named ``"arm | case | controller"``; ``custom`` adds cases of
    one's own, ``{name: scenario changes}`` (absolute values, the same on every arm), which
    ``cases`` may then name; ``per_arm`` adds controllers to one arm only (``{arm: {label: (kind,
    params)}}``, e.g. gains tuned for it); ``engine`` the plants' (``"pinocchio"`` or ``"mujoco"``);
    ``reach``: every case's reference reached first from the case's start (:func:`ftsmc.references.reaching`:
    a ruckig segment within the arm's limits, then the reference delayed by it), no step at the start
    (``ftsmc tune``'s cases; off by default: the benchmark's figures start from an error, as the paper's do)."""
    controllers = GAINS if controllers is None else controllers
    custom = dict(custom or {})
    cases = list(CASES + SENSING_CASES) if cases is None else list(cases)
    known = CASES + SENSING_CASES + HELDOUT_CASES + ROBUSTNESS_CASES + HELDOUT_ROBUSTNESS_CASES
    for c in cases:
        if c not in known and c not in custom:
            raise ParameterError("cases", "name cases of " + "; ".join(known + tuple(custom)), c)
    for name, changes in custom.items():
        if not isinstance(changes, dict) or "|" in name:
            raise ParameterError(f"case {name!r}", "be a table of scenario fields, its name without '|'", changes)
        own = sorted(set(changes) & set(STUDY_FIELDS))
        if own:
            raise ParameterError(
                f"case {name!r}",
                f"not set {', '.join(own)}: a case changes the plant, the disturbance, the reference, the start or the "
                f"sensing; {', '.join(STUDY_FIELDS)} are the study's own settings (its --arm, --controller, "
                "--T, --dt …)",
                {k: changes[k] for k in own},
            )
    out = []
    for arm in arms:
        robot = load_robot(arm)
        home = robot.home().tolist()
        n = robot.nv
        base = dict(
            robot=arm,
            q0=[h + 0.05 for h in home],
            T=T,
            dt=dt,
            disturbance={"kind": "none"},
            torque_limit="urdf" if all(e is not None and e < 1e5 for e in robot.limits()["effort"]) else None,
            reference={"kind": "sinusoid", "offset": home, "amplitude": [0.2] * n, "frequency": [0.4] * n},
            plugins=list(plugins),
        )
        q0 = np.array(base["q0"])
        inv_m = np.diag(np.linalg.inv(robot.mass_matrix(q0)))  # at the runs' start, as the verdict judges it
        smoothing = lambda v, c, inv_m=inv_m: friction_smoothing(v, c, inv_m, dt)  # noqa: E731
        table = {
            **_cases(torque_scale(robot), T, smoothing),
            **_sensing_cases(),
            **_heldout_cases(torque_scale(robot), T, home, smoothing),
            **_robustness_cases(home, robot.within_limits),
            **_heldout_robustness_cases(home, robot.within_limits),
            **custom,
        }
        mine = {**controllers, **(per_arm or {}).get(arm, {})}
        for case in cases:
            for label, (kind, params) in mine.items():
                d = {
                    **base,
                    **table[case],
                    "controller": kind,
                    "params": dict(params),
                    "name": f"{arm_label(arm)} | {case} | {label}",
                }
                if engine != DEFAULT_ENGINE:
                    d["engine"] = engine
                if reach:
                    d["reference"] = reaching(d["reference"])
                out.append(Scenario.from_dict(d))
    return out


def compare(
    out: str | os.PathLike,
    *,
    arms: Sequence[str] = ARMS,
    cases: Sequence[str] | None = None,
    controllers: dict[str, tuple[str, dict[str, Any]]] | None = None,
    T: float = 3.0,
    dt: float = 5e-4,
    executor: Any = None,
    workers: int | None = None,
    progress: bool = True,
    plugins: Sequence[str] = (),
    figures: bool = True,
    per_arm: dict[str, dict[str, tuple[str, dict[str, Any]]]] | None = None,
    engine: str = DEFAULT_ENGINE,
):
    """Run the benchmark into ``out``: ``runs/`` and the sweep's files, ``compare.csv`` and
    ``compare.md`` (the table), ``heatmap_<arm>.png`` and ``worst_<arm>.png``. Returns the rows.
    ``per_arm``: controllers of one arm only (:func:`scenarios`; :func:`tuned_gains`)."""
    arms = list(arms)
    for a in arms:
        if not isinstance(a, str) or not a:
            raise ParameterError("arms", "be robot names, URDF paths or arm files", a)
    check_labels(arms)
    scns = scenarios(arms, cases, controllers, T=T, dt=dt, plugins=plugins, per_arm=per_arm, engine=engine)
    out = Path(out)
    table = sweep(scns, out / "sweep", executor=executor, workers=workers, save_runs=figures, progress=progress)
    rows = [_row(r) for r in table.rows]
    joints = {arm_label(a): load_robot(a).joint_names for a in arms}  # numbering the joints of a cell's !
    for r in rows:
        r["limits"] = limit_marks(r["warnings"], joints.get(r["arm"]))
    with staged_folder(out) as stage:
        cols = [
            "arm",
            "case",
            "controller",
            "status",
            "settling_time_s",
            "iae",
            "rms_error_late_rad",
            "peak_torque_Nm",
            "effort_excess",
            "torque_energy",
            "torque_variation_Nm_s",
            "torque_hf_share",
            "saturated_share",
            "warnings",
            "limits",
            "run_id",
        ]
        atomic_write_text(stage / "compare.csv", csv_text(rows, cols))
        atomic_write_text(stage / "compare.md", markdown(rows))
        if figures:
            for arm in map(arm_label, arms):
                _heatmap(rows, arm, stage / f"heatmap_{arm}.png")
                _worst(rows, arm, out / "sweep" / "runs", stage / f"worst_{arm}.png")
    return rows


TUNED = " (tuned)"


def tuned_gains(
    root: str | os.PathLike, arms: Sequence[str], controllers: dict[str, tuple[str, dict[str, Any]]]
) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """``(per_arm, missing)``: for each arm and law label, the gains of ``ftsmc tune``'s
    ``best.toml`` in :func:`tune_dir` as a controller ``"LABEL (tuned)"``, and the
    folders that hold none."""
    from .scenarios import load_params_file

    per_arm: dict[str, dict[str, Any]] = {}
    missing = []
    root = Path(root)
    if root.is_file() or (root / "tune.json").is_file():
        raise ParameterError(
            "gains",
            "be the folder holding ARM/LAW/ tunes (ftsmc tune's default results/tune), not one tune's folder or "
            "its best.toml; for one tune pass --params-file to ftsmc simulate, or tune into ROOT/{arm}/{law}",
            str(root),
        )
    check_labels(arms)
    for arm in arms:
        identity = None
        for label, (kind, _) in controllers.items():
            d = tune_dir(root, arm, label)
            if not (d / "best.toml").is_file():
                missing.append(str(d))
                continue
            try:
                made = json.loads((d / "tune.json").read_text(encoding="utf-8"))
            except (OSError, ValueError, UnicodeDecodeError):
                made = None
            if not isinstance(made, dict) or not isinstance(made.get("arm_model"), str):
                raise ParameterError(
                    f"{d / 'tune.json'}",
                    "hold the tune's settings with its arm's identity (arm_model; a tune of ftsmc 2026-12-22 or "
                    "later); tune this arm again",
                    "missing or unreadable",
                )
            identity = identity or arm_identity(arm)
            if made["arm_model"] != identity:
                raise ParameterError(
                    f"{d}",
                    f"hold a tune of {arm!r} (its model {identity}); it holds one of {made.get('arm')!r} (model "
                    f"{made['arm_model']}): another arm, or this arm's files changed since; tune it again or "
                    "point --gains elsewhere",
                    str(d),
                )
            k, params = load_params_file(d / "best.toml")
            try:  # the gains checked here, naming the file (a run would name only the scenario)
                CONTROLLERS[kind].Params(**params)
            except (TypeError, ValueError) as exc:
                raise ParameterError(f"{d / 'best.toml'}: params", f"be gains {kind} takes ({exc})", params) from None
            if k is not None and k != kind:
                raise ParameterError(f"{d / 'best.toml'}: controller", f"be {kind!r} (the law of {label!r})", k)
            per_arm.setdefault(arm, {})[label + TUNED] = (kind, params)
    return per_arm, missing


def tune_dir(root: str | os.PathLike, arm: str, label: str) -> Path:
    """Where ``ftsmc tune`` puts (and ``ftsmc compare --gains ROOT`` looks for) the tune of the law
    labelled ``label`` on ``arm``: ``ROOT/<arm stem>/<label in lower case, words joined by ->``
    (``"ANFNFSMC (per joint)"`` → ``anfnfsmc-per-joint``)."""
    name = "".join(c.lower() if c.isalnum() else "-" for c in label)
    return Path(root) / Path(arm).stem / ("-".join(p for p in name.split("-") if p) or "law")


def _row(r: dict[str, Any]) -> dict[str, Any]:
    arm, case, label = (r["name"].split(" | ") + ["", "", ""])[:3]
    ok = r["status"] == "ok"
    return {
        "arm": arm,
        "case": case,
        "controller": label,
        "status": r["status"] if ok else f"failed: {r['error'][:80]}",
        "settling_time_s": r.get("total_settling_time"),
        "iae": sum(r["iae"]) if ok else None,
        "rms_error_late_rad": r.get("rms_error_late"),
        "peak_torque_Nm": r.get("peak_torque_max"),
        "effort_excess": r.get("effort_excess"),
        "torque_energy": sum(r["torque_energy"]) if ok else None,
        "torque_variation_Nm_s": r.get("worst_torque_variation"),
        "torque_hf_share": r.get("worst_torque_hf_share"),
        "saturated_share": r.get("saturated_share"),
        "warnings": r.get("warnings") or "",
        "run_id": r["run_id"],
    }


#: warnings that earn a cell its ``!``
LIMIT_WARNINGS = ("effort_limit", "torque_saturated", "position_limit", "velocity_limit", "adaptive_runaway")
#: the letter of each limit in a cell's ``!`` (``!v7``: joint 7's velocity limit)
LIMIT_CODES = {
    "effort_limit": "e",
    "torque_saturated": "e",
    "velocity_limit": "v",
    "position_limit": "q",
    "adaptive_runaway": "a",
}


def limit_marks(warned: str, joints: Sequence[str] | None = None) -> str:
    """The ``!`` of a row's warnings (``"kind:joint; …"``): ``!`` and, for each limit reached or broken, its
    letter (:data:`LIMIT_CODES`) and the joint's number (1-based in ``joints``; its name where ``joints``
    does not hold it), e.g. ``!e2,v7``; empty where no limit was reached."""
    index = {j: str(k + 1) for k, j in enumerate(joints or ())}
    marks = []
    for kind, joint in parse_warnings(warned):
        if kind == "adaptive_runaway":  # its "joint" is the state that ran away: the letter alone
            marks.append("a")
        elif kind in LIMIT_CODES:
            marks.append(LIMIT_CODES[kind] + index.get(joint, joint))
    return "!" + ",".join(dict.fromkeys(sorted(marks, key=lambda m: ("evqa".index(m[0]), m)))) if marks else ""


#: the legend of :func:`limit_marks`
LIMIT_LEGEND = (
    "`!`: a limit was reached or broken, its letter and joint number after it: `e` the torque at or beyond the "
    "effort limit, `v` the velocity limit, `q` the position range (each with the joint's number), `a` an adaptive "
    "gain ran away (e.g. `!v7`: joint 7 beyond its velocity limit)"
)


def cell(r: dict[str, Any], joints: Sequence[str] | None = None) -> str:
    """A table cell of a row: its late RMS error [rad]; ``flails`` above :data:`FLAIL_RAD` (the
    figure of a run thrashing at its limits is chaotic, not a measurement), ``saturated`` where the
    torque sat at its limit for more than :data:`SATURATED_SHARE` of the run, ``unresolved`` where the
    step did not resolve the closed loop (the verdict's ``unresolved_step``: the figure is the
    integrator's); ``×`` a failed run; a trailing ``!`` a run that broke or sat at a limit, naming
    the limits and joints (:func:`limit_marks`, joint numbers from ``joints``), ``~`` one that chatters."""
    if r["status"] != "ok":
        return "×"
    v = r["rms_error_late_rad"] if "rms_error_late_rad" in r else r.get("rms_error_late")  # a table's or a sweep's row
    sat = r.get("saturated_share")
    warned = r.get("warnings") or ""
    text = (
        "flails"
        if v is None or not v <= FLAIL_RAD
        else "saturated"
        if sat is not None and sat > SATURATED_SHARE
        else "unresolved"
        if "unresolved_step" in warned
        else f"{v:.2e}"
    )
    marks = r["limits"] if "limits" in r else limit_marks(warned, joints)
    return text + (f" {marks}" if marks else "") + (" ~" if "chattering" in warned else "")


def markdown(rows: list[dict[str, Any]]) -> str:
    """The table per arm: one row per controller, one column per case, each a :func:`cell`."""
    lines = []
    for arm in dict.fromkeys(r["arm"] for r in rows):
        mine = [r for r in rows if r["arm"] == arm]
        cases = list(dict.fromkeys(r["case"] for r in mine))
        ctrls = list(dict.fromkeys(r["controller"] for r in mine))
        lines += [
            f"**{arm}**: RMS tracking error over the second half [rad]",
            "",
            "| controller | " + " | ".join(cases) + " |",
            "|---|" + "---|" * len(cases),
        ]
        for c in ctrls:
            cells = [cell(next(x for x in mine if x["controller"] == c and x["case"] == case)) for case in cases]
            lines.append(f"| {c} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        f"`flails`: late RMS error above {FLAIL_RAD:g} rad (the run thrashes; its figure is not a "
        f"measurement); `saturated`: the torque sat at its limit for more than {100 * SATURATED_SHARE:g} % of "
        "the run (its error is the clipping's, chaotic in the inputs); `unresolved`: the RK4 step did not resolve "
        "the closed loop (its figure is the integrator's); `×`: the run failed; " + LIMIT_LEGEND + "; `~`: the "
        "torque chatters (`ftsmc.verdict`).",
        "",
    ]
    return "\n".join(lines)


def _heatmap(rows, arm, path) -> None:
    from .viz.plots import plt, save_figure

    mine = [r for r in rows if r["arm"] == arm]
    cases = list(dict.fromkeys(r["case"] for r in mine))
    ctrls = list(dict.fromkeys(r["controller"] for r in mine))
    z = np.full((len(ctrls), len(cases)), np.nan)
    for r in mine:
        if r["status"] == "ok" and r["rms_error_late_rad"] is not None:
            z[ctrls.index(r["controller"]), cases.index(r["case"])] = np.log10(max(r["rms_error_late_rad"], 1e-12))
    # wide enough for the controllers' names and the colour bar beside even one case (issue 36, 7: one case
    # left no room, and matplotlib said "Tight layout not applied")
    fig, ax = plt.subplots(figsize=(max(6.0, 1.0 + 0.9 * len(cases)), 1.2 + 0.45 * len(ctrls)))
    im = ax.imshow(z, cmap="viridis_r", aspect="auto")
    ax.set_xticks(range(len(cases)), cases, rotation=35, ha="right", fontsize=8)
    ax.set_yticks(range(len(ctrls)), ctrls, fontsize=8)
    for i in range(len(ctrls)):
        for j in range(len(cases)):
            ax.text(
                j,
                i,
                "×" if np.isnan(z[i, j]) else f"{z[i, j]:.1f}",
                ha="center",
                va="center",
                fontsize=7,
                color="red" if np.isnan(z[i, j]) else "white",
            )
    fig.colorbar(im, ax=ax, label="log10 RMS error, 2nd half [rad]")
    ax.set_title(f"{arm}: tracking error by controller and case (× failed)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def _worst(rows, arm, runs_dir: Path, path) -> None:
    """The error norm over time of every controller in the arm's hardest case (the largest median
    late error among the cases)."""
    from .results import Result
    from .viz.plots import plt, save_figure

    mine = [r for r in rows if r["arm"] == arm]
    by_case: dict[str, list[float]] = {}
    for r in mine:
        v = r["rms_error_late_rad"] if r["status"] == "ok" and r["rms_error_late_rad"] is not None else np.inf
        by_case.setdefault(r["case"], []).append(v)
    worst = max(by_case, key=lambda c: np.median(by_case[c]))
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for r in (x for x in mine if x["case"] == worst):
        f = runs_dir / f"{r['run_id']}.npz"
        if r["status"] != "ok" or not f.is_file():
            ax.plot([], [], label=f"{r['controller']} (failed)")
            continue
        res = Result.load(f)
        ax.semilogy(res.t, np.maximum(np.linalg.norm(res.e, axis=1), 1e-12), label=r["controller"], lw=1)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("‖e‖ [rad]")
    ax.set_title(f"{arm}, hardest case: {worst}", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def readme_section(rows: list[dict[str, Any]], command: str, wall_s: float, figure_rel: str, table_rel: str) -> str:
    """The README block of ``ftsmc compare --readme``: what ran, one arm's table, a figure, and what
    the table shows, computed from the rows: the best law per arm, and where the paper's law loses."""
    arms = list(dict.fromkeys(r["arm"] for r in rows))
    paper = "ANFNFSMC (paper)"
    lines = [
        f"Regenerated by `{command}` ({len(rows)} runs in {wall_s / 60:.1f} min on {os.cpu_count()} cores); "
        f"every arm's table in [`{table_rel}`]({table_rel}).",
        "",
    ]
    show = "panda" if "panda" in arms else arms[-1]
    lines += [
        markdown([r for r in rows if r["arm"] == show]),
        f"![{show}: log10 RMS tracking error by controller and case]({figure_rel})",
        "",
        "What it shows (computed from the table):",
        "",
    ]
    for arm in arms:
        mine = [r for r in rows if r["arm"] == arm]
        ok = [r for r in mine if r["status"] == "ok" and r["rms_error_late_rad"] is not None]
        by: dict[str, list[float]] = {}
        for r in mine:
            by.setdefault(r["controller"], []).append(r["rms_error_late_rad"] if r in ok else math.inf)
        best = min(by, key=lambda c: float(np.median(by[c])))
        failed = [f"{r['controller']} in “{r['case']}”" for r in mine if r["status"] != "ok"]
        loses = []
        for case in dict.fromkeys(r["case"] for r in mine):
            here = [r for r in ok if r["case"] == case]
            p = next((r for r in mine if r["case"] == case and r["controller"] == paper), None)
            if not here or p is None:
                continue
            low = min(here, key=lambda r: r["rms_error_late_rad"])
            if p["status"] != "ok":
                loses.append(f"“{case}” (it fails)")
            elif p["rms_error_late_rad"] > 10 * low["rms_error_late_rad"]:
                loses.append(
                    f"“{case}” ({p['rms_error_late_rad']:.1e} rad vs {low['controller']}'s "
                    f"{low['rms_error_late_rad']:.1e})"
                )
        lines.append(
            f"- **{arm}**: smallest median error: {best}; the paper's law is 10× or more behind the best "
            f"in "
            + (", ".join(loses) if loses else "no case")
            + "; "
            + (
                f"{len(failed)} run(s) failed ({'; '.join(failed[:4])}{' …' if len(failed) > 4 else ''})"
                if failed
                else "no run failed"
            )
            + "."
            + _tuned_summary(mine, by)
        )
    return "\n".join(lines) + "\n"


def _tuned_summary(mine: list[dict[str, Any]], by: dict[str, list[float]]) -> str:
    """Among the tuned laws of one arm: the best by median late error, the paper's law's rank, and
    the cases each tuned law is best in."""
    tuned = [c for c in by if c.endswith(TUNED)]
    if not tuned:
        return ""
    med = {c: float(np.median(by[c])) for c in tuned}
    order = sorted(tuned, key=lambda c: med[c])
    paper = "ANFNFSMC (paper)" + TUNED
    wins: dict[str, int] = {}
    for case in dict.fromkeys(r["case"] for r in mine):
        here = [
            r
            for r in mine
            if r["case"] == case
            and r["controller"] in tuned
            and r["status"] == "ok"
            and r["rms_error_late_rad"] is not None
        ]
        if here:
            w = min(here, key=lambda r: r["rms_error_late_rad"])["controller"]
            wins[w] = wins.get(w, 0) + 1
    rank = f"; the paper's law tuned ranks {order.index(paper) + 1} of {len(order)}" if paper in order else ""
    return (
        f" Tuned, each law with the same budget: smallest median error {order[0]} ({med[order[0]]:.1e} rad)"
        f"{rank}; best per case: " + ", ".join(f"{c} {n}" for c, n in sorted(wins.items(), key=lambda x: -x[1])) + "."
    )


def update_readme(
    readme: str | os.PathLike, rows: list[dict[str, Any]], out: str | os.PathLike, command: str, wall_s: float
) -> None:
    """Copy the table and figures into ``compare/`` beside the page ``readme`` (for ``docs/real-arms.md``:
    ``docs/compare/``) and regenerate its ``<!-- compare:begin -->`` … ``<!-- compare:end -->`` block."""
    import shutil

    from ._io import replace_marked_section

    readme = Path(readme)
    docs = readme.parent / "compare"
    docs.mkdir(parents=True, exist_ok=True)
    for f in Path(out).iterdir():
        if f.suffix in (".png", ".md") or f.name == "compare.csv":
            shutil.copyfile(f, docs / f.name)
    arms = list(dict.fromkeys(r["arm"] for r in rows))
    show = "panda" if "panda" in arms else arms[-1]
    replace_marked_section(
        readme,
        "compare",
        readme_section(rows, command, wall_s, f"compare/heatmap_{Path(show).stem}.png", "compare/compare.md"),
    )


__all__ = [
    "ARMS",
    "CASES",
    "FLAIL_RAD",
    "GAINS",
    "HELDOUT_CASES",
    "HELDOUT_ROBUSTNESS_CASES",
    "MODEL_SCALES",
    "ROBUSTNESS_CASES",
    "SENSING_CASES",
    "LIMIT_CODES",
    "LIMIT_LEGEND",
    "LIMIT_WARNINGS",
    "limit_marks",
    "nominal_plant_cases",
    "SATURATED_SHARE",
    "TUNED",
    "arm_label",
    "gains_label",
    "cell",
    "compare",
    "markdown",
    "readme_section",
    "scenarios",
    "torque_scale",
    "tune_dir",
    "tuned_gains",
    "update_readme",
]
