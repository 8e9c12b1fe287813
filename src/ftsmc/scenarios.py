r"""Experiments as data: a :class:`Scenario` is a small typed spec of one closed-loop run.

The CLI, the paper reproduction, the notebooks and the sweeps all build runs from a
Scenario, so any run can be written down (TOML), shipped to another process, and re-run.

Robot and uncertainty: ``robot`` is an example-robot-data name, ``"two_link"`` or a URDF
path. The nominal model (what the controller believes) is the description as its files give
it, with the ``nominal_masses`` of its sidecar ``NAME.toml`` where it has them; the plant is
the description itself with link inertias scaled by ``mass_scale`` and a ``payload`` [kg] at
the end effector. The paper's arm (``"two_link"``) is such a folder: its nominal model has
``m10 = 0.4, m20 = 1.2 kg`` and the plant starts from the true ``m1 = 0.5, m2 = 1.5 kg``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from . import _validate as _v
from .controllers import CONTROLLERS, PluginError, load_plugin
from .controllers.plugins import plugin_path
from .disturbances import as_disturbance
from .errors import FtsmcError, ParameterError, ParameterTypeError, ScenarioError, ShapeError, UnknownNameError
from .export.library import ExportedLaw
from .options import DEFAULT_ENGINE, RunOptions
from .references import Quintic, is_plan, reference_from_dict
from .robots import TWO_LINK, Robot, load_robot
from .tomlfiles import check_tuned_for, load_params_file, read_toml

_OPTIONAL = ("dq0", "control_period", "torque_limit", "noise_std")


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run, as data.

    Attributes:
        robot: example-robot-data name, ``"two_link"``, a URDF path or an arm file (:func:`ftsmc.load_robot`).
        controller: one of :data:`ftsmc.CONTROLLERS`.
        q0: initial joint positions [rad] (default: on the paper's arm, experiment 5.4's
            ``[2.0, 0.5]``; on another robot, the reference's start moved 0.1 rad on every joint,
            kept 0.05 rad inside the joint limits: :func:`default_motion`).
        reference: a reference as a dict (``kind`` plus its fields; default: on the paper's arm,
            its D1, ``{"kind": "paper_exponential", "k": 1.25}``; on another robot, a quintic from
            its home pose (:meth:`~ftsmc.robots.Robot.home`) to 0.3 rad further on every joint,
            inside the limits, over the first half of ``T``).
        params: controller parameters overriding the defaults.
        disturbance: the torque disturbance of the plant (default ``{"kind": "none"}``, as in
            :func:`ftsmc.simulate`; the paper's experiments name theirs, ``{"kind": "paper"}``).
        mass_scale: plant link inertia factor(s) relative to the nominal model.
        payload: plant payload at the end effector [kg], unknown to the controller.
        dq0: initial velocities [rad/s] (default zeros).
        T: horizon [s]; dt: RK4 step [s]; control_period: ZOH period [s] or None.
        torque_limit: ``|τ|`` limit [N·m] (scalar or per joint), ``"urdf"`` (the URDF's effort limits) or None.
        noise_std: ``[σ_q, σ_q̇]`` or None; seed: noise seed.
        log_every: keep every k-th step in the result.
        name: a label.
        package_dirs: folders searched first for ``package://`` meshes (viewing only).
        lock_joints: joints to lock: a list of names (at 0) or a table ``{joint = angle [rad]}``
            (default: grippers' fingers for named robots, none for URDF paths).
        ee_frame: the frame where ``payload`` is attached (default: the robot's tool frame for
            named robots, the child link of the last joint for URDF paths).
        plugins: Python files (or module names) imported first; they define user laws usable
            as ``controller``.
        friction: the plant's joint friction, unknown to the controller: ``{viscous = …
            [N·m·s/rad], coulomb = … [N·m], smoothing = … [rad/s]}`` (one value or one per joint).
        delay: measurement delay in control periods (needs ``control_period``).
        sensing: what the law measures: ``{encoder_counts = N}`` quantises the joint angles it reads
            to ``2π/N`` rad; ``velocity = "difference" | "levant" | "fixed_time"`` feeds it a velocity
            estimated from them, the estimator's parameters beside it (:mod:`ftsmc.sensing`); none by default.
        actuator: the motors, unknown to the law: ``{bandwidth = Hz, slew_rate = N·m/s}`` (one value
            or one per joint; :mod:`ftsmc.sensing`); none by default.
        armature: the plant's rotor inertia per joint [kg·m²] in place of its description's (model
            error: the law's nominal model keeps the description's); none by default.
        armature_scale, damping_scale, friction_scale: factors >= 0 (one, or one per joint) on the
            plant's rotor inertia, joint damping and Coulomb friction, unknown to the law.
        engine: the plant's engine, ``"pinocchio"`` (default), ``"mujoco"`` (:mod:`ftsmc.plants.mujoco`) or
            ``"flexible"`` (joints with elastic transmissions, :mod:`ftsmc.plants.flexible`).
        mujoco: the MuJoCo engine's options: ``{integrator = "rk4" | "implicitfast" | …, mjcf = "arm.xml",
            frictionloss = false, contacts = false}``.
        flexible: the flexible-joint plant's options (needed with ``engine = "flexible"``): ``{joint_stiffness =
            N·m/rad, damping = N·m·s/rad, rotor_inertia = kg·m², motor_damping = N·m·s/rad, measure = "link" |
            "motor"}``, each number one value or one per joint (:data:`ftsmc.plants.flexible.KEYS`).
        export: an export folder (``ftsmc export --out DIR``): the run's law is that library
            (:class:`~ftsmc.export.ExportedLaw`) with its own gains (``params`` then empty, ``controller`` its
            law's kind), on the nominal model it was exported for (checked against the scenario's robot).
            **Trusted code**: its shared library is loaded (native code runs) when the scenario is built.
    """

    robot: str = TWO_LINK
    controller: str = "anfnfsmc"
    # None: fitted to the robot when the scenario is built (after which they always hold values)
    q0: tuple[float, ...] = None  # type: ignore[assignment]
    reference: dict[str, Any] = None  # type: ignore[assignment]
    params: dict[str, Any] = field(default_factory=dict)
    disturbance: dict[str, Any] = field(default_factory=lambda: {"kind": "none"})
    mass_scale: float | tuple[float, ...] = 1.0
    payload: float = 0.0
    dq0: tuple[float, ...] | None = None
    T: float = 6.0
    dt: float = 1e-4
    control_period: float | None = None
    torque_limit: float | tuple[float, ...] | None = None
    noise_std: tuple[float, float] | None = None
    seed: int = 0
    log_every: int = 1
    name: str = ""
    package_dirs: tuple[str, ...] = ()
    lock_joints: tuple[str, ...] | dict[str, float] | None = None
    ee_frame: str | None = None
    plugins: tuple[str, ...] = ()
    friction: dict[str, Any] | None = None
    sensing: dict[str, Any] | None = None
    actuator: dict[str, Any] | None = None
    delay: int = 0
    armature: tuple[float, ...] | None = None
    armature_scale: float | tuple[float, ...] = 1.0
    damping_scale: float | tuple[float, ...] = 1.0
    friction_scale: float | tuple[float, ...] = 1.0
    engine: str = DEFAULT_ENGINE
    mujoco: dict[str, Any] | None = None
    flexible: dict[str, Any] | None = None
    export: str | None = None

    def __post_init__(self) -> None:
        _check_scenario(self)

    # -- building -------------------------------------------------------------
    def robots(self) -> tuple[Robot, Robot]:
        """``(plant, nominal)``: the nominal model is what the controller believes (the sidecar's
        nominal masses where the description has them, e.g. the paper's arm); the plant is the
        description as its files give it, with ``mass_scale`` and ``payload`` applied."""
        opts = self._robot_options()
        nominal = load_robot(self.robot, nominal=True, **opts)
        base = load_robot(self.robot, **opts) if nominal.source["nominal"] else nominal
        joint = {
            k: getattr(self, k)
            for k in ("armature_scale", "damping_scale", "friction_scale")
            if getattr(self, k) != 1.0
        }
        if self.armature is not None:
            joint["armature"] = self.armature
        if self.mass_scale == 1.0 and self.payload == 0.0 and not joint:
            plant = base
        else:
            label = f"mass x{self.mass_scale}, payload {self.payload} kg" + "".join(
                f", {k} {list(v) if isinstance(v, tuple) else v}" for k, v in joint.items()
            )
            try:
                plant = base.perturbed(
                    mass_scale=self.mass_scale, payload=self.payload, name=f"{base.name} ({label})", **joint
                )
            except (ParameterError, ShapeError) as exc:
                raise ScenarioError(exc.name, str(exc)) from None
        return plant, nominal

    def _robot_options(self) -> dict[str, Any]:
        """How :meth:`robots` loads the robot (besides its name, ``mass_scale`` and ``payload``)."""
        return dict(package_dirs=self.package_dirs, lock_joints=self.lock_joints, end_effector=self.ee_frame)

    def robots_key(self) -> str:
        """What :meth:`robots` builds from (the robot, its loading options, ``mass_scale`` and
        ``payload``): scenarios with one key have the same robots (a sweep's workers build them once)."""
        return json.dumps(
            [
                self.robot,
                self._robot_options(),
                self.mass_scale,
                self.payload,
                self.armature,
                self.armature_scale,
                self.damping_scale,
                self.friction_scale,
            ],
            sort_keys=True,
            default=str,
        )

    def inputs(self) -> tuple[Any, dict[str, Any]]:
        """``(reference, simulate_kwargs)``: what a run needs besides the robots and the controller
        (the run's :class:`~ftsmc.options.RunOptions`, the disturbance, the seed)."""
        kw = dict(options=self._options, disturbance=as_disturbance(dict(self.disturbance)), seed=self.seed)  # type: ignore[attr-defined]
        return reference_from_dict(self.reference), kw

    def build(self):
        """``(plant, controller, reference, simulate_kwargs)``."""
        plant, nominal = self.robots()
        if self.export is not None:
            ctrl = ExportedLaw(self.export)
            made_for = ctrl.manifest["arm"]
            if hashlib.sha256(nominal.model.saveToString().encode()).hexdigest() != made_for["model_sha256"]:
                raise ScenarioError(
                    "export",
                    f"{self.export} was exported for {made_for['source']!r} (nominal model sha256 "
                    f"{made_for['model_sha256'][:16]}…), not for this scenario's robot {self.robot!r}: export the "
                    "law for this arm",
                )
        else:
            ctrl = CONTROLLERS[self.controller](nominal, self._params)
        ref, kw = self.inputs()
        return plant, ctrl, ref, kw

    def run(self, progress: Any = False):
        """Simulate; the result's ``meta["scenario"]`` holds :meth:`to_dict`."""
        from .simulate import simulate

        plant, ctrl, ref, kw = self.build()
        res = simulate(
            plant, ctrl, ref, list(self.q0), None if self.dq0 is None else list(self.dq0), progress=progress, **kw
        )
        res.meta["scenario"] = self.to_dict()
        return res

    @classmethod
    def from_result(cls, result: Any) -> "Scenario":
        """The Scenario that produced ``result`` (a :class:`~ftsmc.results.Result` made through a
        Scenario: the CLI, the paper, sweeps); ``Scenario.from_result(r).run()`` re-runs it bit for bit."""
        meta = getattr(result, "meta", None)
        spec = meta.get("scenario") if isinstance(meta, dict) else None
        if not isinstance(spec, dict):
            raise FtsmcError(
                "this run was made by simulate() directly, not from a Scenario; its inputs are "
                "in result.meta (plant, controller, reference, disturbance, q0, T, dt, ...)"
            )
        return cls.from_dict(spec)

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with ``changes``; ``q0`` and ``reference`` that this scenario took by default are
        fitted again (to a new ``robot`` or ``T``) unless given."""
        fitted: dict[str, Any] = {k: None for k in self._defaulted if k not in changes}  # type: ignore[attr-defined]
        return dataclasses.replace(self, **{**fitted, **changes})

    def vary(self, d: dict[str, Any], path: str = "") -> "Scenario":
        """``Scenario.from_dict(d, path)`` for a ``d`` that differs from this scenario's
        :meth:`to_dict` in :data:`PER_RUN_FIELDS` only (a grid point over per-run fields): the
        shared fields are this scenario's, already checked; only the per-run ones are checked."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        for k in PER_RUN_FIELDS:
            v = d[k] if k in d else _FIELD_DEFAULTS[k]()
            object.__setattr__(new, k, tuple(v) if isinstance(v, list) else v)
        try:
            _check_per_run(new)
        except ScenarioError as exc:
            if path:
                raise ScenarioError(_join(path, exc.path), str(exc).split(": ", 1)[-1]) from None
            raise
        return new

    # -- (de)serialisation ----------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is None or (f.name in ("package_dirs", "plugins") and not v):
                continue
            if isinstance(v, tuple):
                v = list(v)
            if isinstance(v, dict):
                v = _plain(v)
            d[f.name] = v
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], path: str = "") -> "Scenario":
        if not isinstance(d, dict):
            raise ScenarioError(path, f"expected a table, got {type(d).__name__}")
        names = _field_names(cls)  # type: ignore[arg-type]
        unknown = sorted(set(d) - names)
        if unknown:
            raise ScenarioError(_join(path, unknown[0]), f"unknown key; valid keys: {', '.join(sorted(names))}")
        kw = {}
        for k, v in d.items():
            if isinstance(v, list):
                v = tuple(v)
            kw[k] = v
        try:
            return cls(**kw)
        except ScenarioError as exc:
            if path:
                raise ScenarioError(_join(path, exc.path), str(exc).split(": ", 1)[-1]) from None
            raise

    def to_toml(self) -> str:
        return tomli_w.dumps(self.to_dict())

    @classmethod
    def from_toml(cls, text: str, path: str = "") -> "Scenario":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioError(path, f"malformed TOML: {exc}") from None
        return cls.from_dict(data)

    @classmethod
    def load(cls, file: str | os.PathLike) -> "Scenario":
        """Read a scenario TOML. Relative paths in it (``robot`` when it names a file, ``plugins``
        files, ``package_dirs``) are the file's folder's, as in any configuration file. Plug-ins it
        names are trusted code: they are imported (run) when the scenario is built."""
        p = Path(file)
        if not p.is_file():
            raise ScenarioError(str(p), "scenario file not found")
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise ScenarioError(str(p), "not a UTF-8 text file") from None
        try:
            try:
                data = tomllib.loads(text)
            except tomllib.TOMLDecodeError as exc:
                raise ScenarioError("", f"malformed TOML: {exc}") from None
            if "tuned_for" in data:  # a tune's best.toml: its record of the sensing it was tuned under
                check_tuned_for(data["tuned_for"], p)  # checked, then not a scenario's
                data = {k: v for k, v in data.items() if k != "tuned_for"}
            return cls.from_dict(resolve_paths(data, p.parent.resolve()))
        except ScenarioError as exc:
            raise ScenarioError(
                f"{p}: {exc.path}" if exc.path else str(p), str(exc).split(": ", 1)[-1] if exc.path else str(exc)
            ) from None

    def save(self, file: str | os.PathLike) -> Path:
        from ._io import atomic_write_text

        return atomic_write_text(file, self.to_toml())


def _is_file_path(v: str) -> bool:
    """A robot or plug-in given as a file rather than a name (``robot = "arm.urdf"``, ``"arm.toml"``,
    ``"../x.py"``)."""
    return v.endswith((".urdf", ".toml", ".xml", ".py")) or "/" in v or os.sep in v


def resolve_paths(data: dict[str, Any], folder: Path) -> dict[str, Any]:
    """``data`` (a scenario's table read from a file in ``folder``) with its relative file paths made
    the folder's: ``robot`` when it names a file, ``plugins`` that are files, ``package_dirs``."""
    if not isinstance(data, dict):
        return data
    out = dict(data)

    def fix(v: Any) -> Any:
        return str(folder / v) if isinstance(v, str) and v and not os.path.isabs(v) else v

    if isinstance(out.get("robot"), str) and _is_file_path(out["robot"]):
        out["robot"] = fix(out["robot"])
    if isinstance(out.get("plugins"), list):
        out["plugins"] = [fix(v) if isinstance(v, str) and _is_file_path(v) else v for v in out["plugins"]]
    if isinstance(out.get("package_dirs"), list):
        out["package_dirs"] = [fix(v) for v in out["package_dirs"]]
    if isinstance(out.get("export"), str):
        out["export"] = fix(out["export"])
    if isinstance(out.get("mujoco"), dict) and isinstance(out["mujoco"].get("mjcf"), str):
        out["mujoco"] = {**out["mujoco"], "mjcf": fix(out["mujoco"]["mjcf"])}
    return out


#: each field's default (a grid point's per-run fields that its dict leaves out, as ``to_dict`` drops None)
_FIELD_DEFAULTS = {
    f.name: (f.default_factory if f.default_factory is not dataclasses.MISSING else (lambda v=f.default: v))
    for f in dataclasses.fields(Scenario)
}


@functools.lru_cache(maxsize=None)
def _field_names(cls) -> frozenset[str]:
    return frozenset(f.name for f in dataclasses.fields(cls))


def _join(a: str, b: str) -> str:
    return f"{a}.{b}" if a and b else (a or b)


def _plain(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def _wrap(key: str, fn, *args):
    try:
        return fn(*args)
    except (ParameterError, ParameterTypeError) as exc:
        raise ScenarioError(key, str(exc)) from None
    except (ValueError, TypeError) as exc:
        raise ScenarioError(key, str(exc)) from None


def _num_list(key: str, v: Any, n: int | None = None) -> tuple[float, ...]:
    if isinstance(v, (str, bytes, dict)) or not isinstance(v, (list, tuple)):
        raise ScenarioError(key, f"expected a list of numbers, got {type(v).__name__} {v!r}")
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ScenarioError(f"{key}[{i}]", f"expected a number, got {type(x).__name__} {x!r}")
        if not math.isfinite(float(x)):
            raise ScenarioError(f"{key}[{i}]", f"expected a finite number, got {x!r}")
    if n is not None and len(v) != n:
        raise ScenarioError(key, f"expected {n} values, got {len(v)}")
    return tuple(float(x) for x in v)


def _positive_or_list(key: str, v: Any, what: str) -> float | tuple[float, ...]:
    """A number > 0, or a list of them (one per joint or body)."""
    if isinstance(v, (list, tuple)):
        values = _num_list(key, v)
        if any(x <= 0 for x in values):
            raise ScenarioError(key, f"expected {what}, got {list(values)}")
        return values
    return _wrap(key, _v.positive, key, v)


def _nonnegative_or_list(key: str, v: Any, what: str) -> float | tuple[float, ...]:
    """A number >= 0 (below 1e6), or a list of them (one per joint)."""
    if isinstance(v, (list, tuple)):
        values = _num_list(key, v)
        if any(not 0 <= x < 1e6 for x in values):
            raise ScenarioError(key, f"expected {what}, each below 1e6, got {list(values)}")
        return values
    x = _wrap(key, _v.nonnegative, key, v)
    if x >= 1e6:
        raise ScenarioError(key, f"expected {what} below 1e6, got {v!r}")
    return x


def _str_list(key: str, v: Any) -> tuple[str, ...]:
    if isinstance(v, (str, bytes)) or not isinstance(v, (list, tuple)):
        raise ScenarioError(key, f"expected a list of strings, got {type(v).__name__} {v!r}")
    for i, x in enumerate(v):
        if not isinstance(x, str) or not x:
            raise ScenarioError(f"{key}[{i}]", f"expected a non-empty string, got {type(x).__name__} {x!r}")
    return tuple(v)


#: the fields a run of a grid may have of its own (checked per point); all others are shared
PER_RUN_FIELDS = ("q0", "dq0", "seed", "params", "name")


#: the run options a Scenario holds (its fields named as RunOptions'), validated by RunOptions
_RUN_KEYS = tuple(
    f.name for f in dataclasses.fields(RunOptions) if f.name in {g.name for g in dataclasses.fields(Scenario)}
)


def _check_scenario(s: Scenario) -> None:
    _check_shared(s)
    _check_per_run(s)


def _check_shared(s: Scenario) -> None:
    """The checks of every field but :data:`PER_RUN_FIELDS`; sets the normalised values, the run's
    options (``_options``) and the reference's number of joints (``_ref_nv``)."""
    set_ = lambda k, v: object.__setattr__(s, k, v)  # noqa: E731
    set_("plugins", tuple(plugin_path(p) for p in _str_list("plugins", s.plugins)))
    for i, p in enumerate(s.plugins):
        try:
            load_plugin(p)
        except PluginError as exc:
            raise ScenarioError(f"plugins[{i}]", str(exc)) from None
    set_("package_dirs", _str_list("package_dirs", s.package_dirs))
    for i, d in enumerate(s.package_dirs):
        if not Path(d).is_dir():
            raise ScenarioError(f"package_dirs[{i}]", f"expected an existing folder, got {d!r}")
    if s.lock_joints is not None:
        if isinstance(s.lock_joints, dict):
            locks = {}
            for k, v in s.lock_joints.items():
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                    raise ScenarioError(f"lock_joints.{k}", f"expected a finite angle [rad], got {v!r}")
                locks[str(k)] = float(v)
            set_("lock_joints", locks)
        else:
            set_("lock_joints", _str_list("lock_joints", s.lock_joints))
    if s.ee_frame is not None and (not isinstance(s.ee_frame, str) or not s.ee_frame):
        raise ScenarioError("ee_frame", f"expected a frame name, got {s.ee_frame!r}")
    if not isinstance(s.robot, str) or not s.robot:
        raise ScenarioError("robot", f"expected a robot name, a URDF path or an arm file, got {s.robot!r}")
    from .robots import robot_names

    if s.robot not in robot_names() and not (s.robot.lower().endswith((".urdf", ".toml")) and Path(s.robot).is_file()):
        raise ScenarioError(
            "robot",
            f"expected one of {', '.join(robot_names())}, the path of an existing .urdf file or of an arm file "
            f"(ARM.toml), got {s.robot!r}",
        )
    if not isinstance(s.controller, str) or s.controller not in CONTROLLERS:
        raise ScenarioError("controller", f"expected one of {', '.join(sorted(CONTROLLERS))}, got {s.controller!r}")
    for key in ("reference", "disturbance"):
        if getattr(s, key) is not None and not isinstance(getattr(s, key), dict):
            raise ScenarioError(key, f"expected a table, got {type(getattr(s, key)).__name__}")
    if s.disturbance is None:
        raise ScenarioError("disturbance", 'expected a table, got None (no disturbance is {kind = "none"})')
    set_("disturbance", dict(s.disturbance))
    try:  # the run's options: one set of checks, shared with simulate()
        opts = RunOptions(**{key: getattr(s, key) for key in _RUN_KEYS})
    except (ParameterError, ParameterTypeError, ShapeError) as exc:
        raise ScenarioError(exc.name, str(exc)) from None
    for key in _RUN_KEYS:
        set_(key, getattr(opts, key))
    set_("_options", opts)
    set_("mass_scale", _positive_or_list("mass_scale", s.mass_scale, "factors > 0"))
    set_("payload", _wrap("payload", _v.nonnegative, "payload", s.payload))
    for key in ("armature_scale", "damping_scale", "friction_scale"):
        set_(key, _nonnegative_or_list(key, getattr(s, key), "factors >= 0"))
    if s.armature is not None:
        if not isinstance(s.armature, (list, tuple)):
            raise ScenarioError("armature", f"expected a list of rotor inertias [kg·m²], got {s.armature!r}")
        set_("armature", _nonnegative_or_list("armature", s.armature, "rotor inertias >= 0 [kg·m²]"))
    set_("_defaulted", frozenset(k for k in ("q0", "reference") if getattr(s, k) is None))
    set_("_fit", None)
    if s.reference is None:
        set_("reference", _fitted(s)[1])
    set_("reference", dict(s.reference))
    try:  # deep checks that need no robot: reference, disturbance
        ref = reference_from_dict(s.reference)
    except UnknownNameError as exc:
        raise ScenarioError("reference.kind", str(exc)) from None
    except (ParameterError, ParameterTypeError, ShapeError) as exc:
        raise ScenarioError(f"reference.{getattr(exc, 'name', '')}", str(exc)) from None
    except TypeError as exc:
        raise ScenarioError("reference", str(exc)) from None
    set_("_ref_nv", getattr(ref, "nv", None))
    try:
        as_disturbance(s.disturbance)
    except (UnknownNameError, ParameterError, ParameterTypeError, TypeError) as exc:
        raise ScenarioError("disturbance", str(exc)) from None


def _check_per_run(s: Scenario) -> None:
    """The checks of :data:`PER_RUN_FIELDS`, and of how they fit the shared fields (already checked)."""
    set_ = lambda k, v: object.__setattr__(s, k, v)  # noqa: E731
    if s.q0 is None:
        set_("q0", _fitted(s)[0])
    set_("q0", _num_list("q0", s.q0))
    if len(s.q0) == 0:
        raise ScenarioError("q0", "expected at least one joint position, got []")
    if s.dq0 is not None:
        set_("dq0", _num_list("dq0", s.dq0, len(s.q0)))
    if isinstance(s.seed, bool) or not isinstance(s.seed, (int, np.integer)) or s.seed < 0:
        raise ScenarioError("seed", f"expected an integer >= 0, got {type(s.seed).__name__} {s.seed!r}")
    if not isinstance(s.name, str):
        raise ScenarioError("name", f"expected a string, got {type(s.name).__name__}")
    if not isinstance(s.params, dict):
        raise ScenarioError("params", f"expected a table, got {type(s.params).__name__}")
    set_("params", dict(s.params))
    nv = len(s.q0)
    try:  # sized before it starts (the controller's states taken at their largest, 2 nv + 2)
        _v.check_log_size(s._options.n_steps, s.log_every, 1, nv, 2 * nv + 2)  # type: ignore[attr-defined]
    except FtsmcError as exc:
        raise ScenarioError("log_every", str(exc)) from None
    if s.export is not None:
        _check_export(s)
    cls = CONTROLLERS[s.controller]
    fields = set(cls.Params.names())
    for k in s.params:
        if k not in fields:
            raise ScenarioError(
                f"params.{k}", f"unknown parameter of {s.controller}; valid: {', '.join(sorted(fields))}"
            )
    set_("_params", _params_of(cls.Params, s.params))  # validated once: a worker builds the law from it as is
    if s._ref_nv is not None and s._ref_nv != nv:  # type: ignore[attr-defined]
        raise ScenarioError("q0", f"has {nv} values but the reference has {s._ref_nv} joints")  # type: ignore[attr-defined]


def _check_export(s: Scenario) -> None:
    """An export folder: its manifest read (untrusted JSON: checked here), its law the scenario's controller,
    no ``params`` (the gains are the library's)."""
    if not isinstance(s.export, str) or not s.export:
        raise ScenarioError("export", f"expected an export folder (ftsmc export --out DIR), got {s.export!r}")
    manifest = Path(s.export) / "manifest.json"
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
        kind = data["law"]["kind"]
        if data.get("format") != "ftsmc-export" or not isinstance(kind, str):
            raise ValueError("not an ftsmc export manifest")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ScenarioError("export", f"{s.export} is not an export folder of ftsmc ({manifest}: {exc})") from None
    if kind != s.controller:
        raise ScenarioError(
            "controller",
            f"is {s.controller!r} but the export {s.export} holds a {kind!r} law; set controller = {kind!r}",
        )
    if s.params:
        raise ScenarioError(
            "params", f"an exported law's gains are its library's ({s.export}); give none (or export again)"
        )


#: the paper's experiment 5.4 on its arm: what a two-link scenario starts from when it gives no q0
_PAPER_Q0 = (2.0, 0.5)
#: ... and no reference (the paper's D1)
_PAPER_REFERENCE = {"kind": "paper_exponential", "k": 1.25}


def default_motion(robot: Robot, T: float, reference: dict[str, Any] | None = None):
    """``(q0, reference)`` a scenario on ``robot`` of horizon ``T`` [s] takes when it gives neither
    (or only ``reference``): a quintic from the robot's home pose (:meth:`Robot.home`) to 0.3 rad
    further on every joint, over ``T / 2``, and ``q0`` the reference's start moved 0.1 rad on every
    joint, both kept 0.05 rad inside the joint limits (a reference planned from the run's start — waypoints, a
    Cartesian path — starts at the home pose). The move is shorter where a short ``T`` would make
    it more than the arm's limits take (:func:`_move_within_limits`)."""
    if reference is None:
        if not T / 2 >= 1e-3:  # the default move's quintic lasts T / 2, and a quintic at least 1 ms
            raise ScenarioError(
                "T",
                f"is {T:g} s: the default motion (a quintic over T / 2) needs T >= 0.002 s; give a longer T or a "
                "reference of your own",
            )
        home = robot.home()
        reference = {
            "kind": "quintic",
            "start": home.tolist(),
            "goal": _move_within_limits(robot, home, 0.3, T / 2).tolist(),
            "duration": T / 2,
        }
        start = home
    else:
        ref = reference_from_dict(reference)
        if is_plan(ref):  # waypoints, a Cartesian path: planned from wherever the run starts, the home pose
            return tuple(float(x) for x in robot.home()), reference
        start = np.asarray(ref(0.0)[0], dtype=float)
        if start.shape != (robot.nv,):
            return None, reference  # q0 then says that the reference does not fit the robot
    return tuple(float(x) for x in robot.within_limits(start + 0.1)), reference


#: the default move keeps its speed within this share of each joint's velocity limit ...
MOVE_VELOCITY_SHARE = 0.5
#: ... and the torque it takes beyond gravity's (``M q̈ + C q̇``) within this share of its effort limit
MOVE_EFFORT_SHARE = 0.25


def _move_within_limits(robot: Robot, home: np.ndarray, step: float, duration: float) -> np.ndarray:
    """The goal of the default move: ``home + step`` on every joint (within the joint limits), the step
    shortened (by 0.8 at a time, to at most 1e-3 of it) until the quintic over ``duration`` [s] keeps every
    joint's speed within :data:`MOVE_VELOCITY_SHARE` of its velocity limit and the torque the motion takes
    beyond gravity's within :data:`MOVE_EFFORT_SHARE` of its effort limit (joints without a limit are not
    judged). Issue 36, 6: ``simulate --robot ARM --T 0.1`` squeezed 0.3 rad into 0.05 s, 1259 N·m on a
    39 N·m joint; a long run's move is the 0.3 rad it always was."""
    lim = robot.limits()
    vel = np.array([np.inf if v is None else v for v in lim["velocity"]], dtype=float)
    effort = np.array([np.inf if v is None else v for v in lim["effort"]], dtype=float)
    t = np.linspace(0.0, duration, 41)
    for _ in range(32):  # the step shortened by 0.8 at most 31 times (0.8**31 ≈ 1e-3)
        goal = robot.within_limits(home + step)
        path = Quintic(start=tuple(home), goal=tuple(goal), duration=duration).sample(t)  # (samples, 3, nv)
        fits = bool(np.all(np.abs(path[:, 1]).max(axis=0) <= MOVE_VELOCITY_SHARE * vel))
        for q, dq, ddq in path if fits else ():
            extra = robot.inverse_dynamics(q, dq, ddq) - robot.gravity(q)
            if np.any(np.abs(extra) > MOVE_EFFORT_SHARE * effort):
                fits = False
                break
        if fits:
            break
        step *= 0.8
    return goal


def _fitted(s: Scenario) -> tuple[tuple[float, ...], dict[str, Any]]:
    """``(q0, reference)`` that ``s`` takes by default (computed once per scenario, shared by the
    points of a grid): experiment 5.4's on the paper's arm, else :func:`default_motion`."""
    fit = s._fit  # type: ignore[attr-defined]
    if fit is None:
        if s.robot == TWO_LINK:
            fit = (_PAPER_Q0, dict(s.reference if s.reference is not None else _PAPER_REFERENCE))
        else:
            try:
                robot = load_robot(
                    s.robot, package_dirs=s.package_dirs, lock_joints=s.lock_joints, end_effector=s.ee_frame
                )
            except FtsmcError as exc:
                raise ScenarioError("robot", str(exc)) from None
            fit = default_motion(robot, s.T, None if "reference" in s._defaulted else s.reference)  # type: ignore[attr-defined]
            if fit[0] is None:
                raise ScenarioError(
                    "q0", f"no default fits: the reference does not have the robot's {robot.nv} joints; give q0"
                )
        object.__setattr__(s, "_fit", fit)
    return fit


def _params_of(cls, values: dict[str, Any]):
    """``cls(**values)``, validated; the same values give the same (immutable) object again, so a grid
    repeating a parameter set across its other axes validates it once."""
    try:
        key = (cls, tuple(sorted((k, type(v).__name__, v) for k, v in values.items())))  # True is not 1
        hash(key)
    except TypeError:  # a value that is not hashable (a list): validated, not kept
        key = None
    if key is not None and key in _PARAMS_SEEN:
        return _PARAMS_SEEN[key]
    try:
        params = cls(**values)
    except (ParameterError, ParameterTypeError, ShapeError) as exc:
        raise ScenarioError(f"params.{getattr(exc, 'name', '')}", str(exc)) from None
    if key is not None:
        if len(_PARAMS_SEEN) >= 4096:
            _PARAMS_SEEN.pop(next(iter(_PARAMS_SEEN)))
        _PARAMS_SEEN[key] = params
    return params


_PARAMS_SEEN: dict[tuple, Any] = {}


__all__ = [
    "PER_RUN_FIELDS",
    "Scenario",
    "ScenarioError",
    "default_motion",
    "load_params_file",
    "read_toml",
    "resolve_paths",
]
