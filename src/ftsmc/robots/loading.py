r"""Loading a robot: the sidecar ``NAME.toml`` beside ``NAME.urdf``, :func:`load_robot` (a name or a
path) and :func:`robot_from_source` (the robot a result file names).
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from .. import _validate as _v
from ..errors import RobotLoadError, UnknownNameError
from .checks import check_urdf
from .mjcf import mjcf_joint_dynamics
from .model import Robot, _locked_dict, _reference_config, frame_id
from .packages import _ERD_ROBOTS, BARE, TWO_LINK, _erd_share, _motor_robots, _robots_dir, _two_link_dir, robot_names

#: the largest stiffness a transmission takes [N·m/rad] (a steel shaft is below 1e8)
MAX_STIFFNESS = 1e10

SIDECAR_KEYS = {
    "armature": (
        "rotor inertias [kg·m²] in [0, 1e6) (Pinocchio's armature): one per joint, or a table "
        "{joint = inertia}, added to an SRDF's rotor parameters"
    ),
    "damping": (
        "viscous joint damping [N·m·s/rad] in [0, 1e6): one per joint, or a table {joint = damping}, in place "
        "of the description's"
    ),
    "friction": (
        "Coulomb joint friction [N·m] in [0, 1e6): one per joint, or a table {joint = friction}, in place of "
        "the description's"
    ),
    "identified": (
        "a table of armature, damping and friction, each a table {joint = value}, measured by ftsmc identify: "
        "in place of every other source's values; and payload = {frame, mass [kg] in (0, 1e6), com [m], three "
        "numbers}, a point mass the arm carries"
    ),
    "mjcf": (
        "an MJCF file of the same arm (a path relative to this file) whose joints' armature, damping and "
        "frictionloss replace the URDF's and SRDF's (needs the mujoco package)"
    ),
    "srdf": "an SRDF file whose <rotor_params> give rotor inertias and gear ratios (a path relative to this file)",
    "gravity": "gravity magnitude along −z [m/s²]",
    "end_effector": "the payload frame",
    "lock_joints": "joints to lock: a list of names or a table {joint = angle [rad]}",
    "nominal_masses": "per-body masses [kg] in (0, 1e6] a controller believes (load_robot(..., nominal=True))",
    "closed_form": "a table for the user's own use (not read by the loader)",
    "joint_stiffness": (
        f"the joints' transmission stiffness [N·m/rad] in (0, {MAX_STIFFNESS:g}] (the flexible-joint plant's, engine "
        '= "flexible"): one number, one per joint, or a table {joint = stiffness}'
    ),
}


#: the joint dynamics a description's files may hold, each the model's field it fills and its unit
JOINT_FIELDS = {"armature": ("armature", "kg·m²"), "damping": ("damping", "N·m·s/rad"), "friction": ("friction", "N·m")}


def _joint_table_ok(v: Any) -> bool:
    """One value in [0, 1e6) per joint (a list) or a table {joint = value}."""
    return isinstance(v, (list, dict)) and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and 0 <= x < 1e6
        for x in (v.values() if isinstance(v, dict) else v)
    )


def read_sidecar(urdf: str | os.PathLike) -> dict[str, Any]:
    """The extras of a robot description: ``NAME.toml`` beside ``NAME.urdf`` (empty if there is none).

    Keys (all optional): see :data:`SIDECAR_KEYS`. An unknown key or a value of the wrong type is
    a :class:`RobotLoadError` naming the file and the key.
    """
    path = Path(urdf).with_suffix(".toml")
    if not path.is_file():
        return {}
    return _checked_extras(_read_toml(path), path)


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RobotLoadError(f"malformed robot extras {path}: {exc}") from None
    except OSError as exc:
        raise RobotLoadError(f"cannot read {path}: {exc.strerror or exc}") from None


def _checked_extras(data: dict[str, Any], path: Path, also: tuple[str, ...] = ()) -> dict[str, Any]:
    """``data`` (a sidecar's or an arm file's table, read from ``path``) with each key checked."""
    for key, value in data.items():
        if key in also:
            continue
        if key not in SIDECAR_KEYS:
            valid = ", ".join(sorted((*SIDECAR_KEYS, *also)))
            raise RobotLoadError(f"{path}: unknown key {key!r}; valid keys: {valid}")
        ok = {
            "armature": _joint_table_ok,
            "damping": _joint_table_ok,
            "friction": _joint_table_ok,
            "identified": lambda v: (
                isinstance(v, dict)
                and set(v) <= {*JOINT_FIELDS, "payload"}
                and all(isinstance(x, dict) and _joint_table_ok(x) for k, x in v.items() if k != "payload")
                and (
                    "payload" not in v
                    or (
                        isinstance(v["payload"], dict)
                        and set(v["payload"]) == {"frame", "mass", "com"}
                        and isinstance(v["payload"]["frame"], str)
                        and isinstance(v["payload"]["mass"], (int, float))
                        and not isinstance(v["payload"]["mass"], bool)
                        and 0 < v["payload"]["mass"] < 1e6
                        and isinstance(v["payload"]["com"], list)
                        and len(v["payload"]["com"]) == 3
                        and all(
                            isinstance(x, (int, float)) and math.isfinite(x) and abs(x) < 1e3
                            for x in v["payload"]["com"]
                        )
                    )
                )
            ),
            "mjcf": lambda v: isinstance(v, str) and v.lower().endswith(".xml"),
            "srdf": lambda v: isinstance(v, str) and v.lower().endswith(".srdf"),
            "gravity": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v),
            "end_effector": lambda v: isinstance(v, str) and bool(v),
            "lock_joints": lambda v: isinstance(v, (list, dict)),
            "nominal_masses": lambda v: (
                isinstance(v, list)
                and all(isinstance(x, (int, float)) and not isinstance(x, bool) and 0 < x <= 1e6 for x in v)
            ),
            "closed_form": lambda v: isinstance(v, dict),
            "joint_stiffness": lambda v: (
                all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and 0 < x <= MAX_STIFFNESS
                    for x in (v.values() if isinstance(v, dict) else v if isinstance(v, list) else [v])
                )
                and (not isinstance(v, (list, dict)) or len(v) > 0)
            ),
        }[key](value)
        if not ok:
            raise RobotLoadError(f"{path}: {key} must be {SIDECAR_KEYS[key]}; got {value!r}")
    return data


def read_arm_file(path: str | os.PathLike) -> tuple[str, dict[str, Any]]:
    """An arm file ``ARM.toml``: ``urdf`` (a robot name, or a URDF path relative to the file) and
    what URDF cannot hold (:data:`SIDECAR_KEYS`), which replace the URDF's own sidecar's keys one by
    one. Returns ``(urdf, extras)``, ``urdf`` a name or an absolute path. It lets a description that
    cannot be written to (a ROS package, example-robot-data) gain e.g. the rotor inertias its URDF
    leaves out, without a copy of it."""
    file = Path(path)
    data = _checked_extras(_read_toml(file), file, also=("urdf",))
    urdf = data.pop("urdf", None)
    if not isinstance(urdf, str) or not urdf:
        raise RobotLoadError(
            f"{file}: an arm file needs urdf = a robot name ({', '.join(robot_names())}) or a path to a .urdf file"
            + ("" if urdf is None else f"; got {urdf!r}")
        )
    if urdf not in robot_names():
        target = Path(urdf)
        if not target.is_absolute():
            target = file.resolve().parent / target
        if target.suffix.lower() != ".urdf":
            raise RobotLoadError(f"{file}: urdf must name a robot or a .urdf file; got {urdf!r}")
        if not target.is_file():
            raise RobotLoadError(f"{file}: its URDF {target} is not found")
        real = target.resolve()
        if real.suffix.lower() != ".urdf" or real == file.resolve():  # a link to the arm file itself, say
            raise RobotLoadError(f"{file}: its urdf {target} leads to {real}, not a .urdf file")
        urdf = str(real)
    return urdf, data


#: which of several frames of one name a frame name means: a link first (ROS files often give a
#: fixed joint and its child link one name), then a fixed joint, an operational frame, a joint


def _build_from_urdf(
    urdf: Path,
    package_dirs: Sequence[Path],
    lock_joints: Any,
    name: str,
    end_effector: str | None,
    nominal: bool = False,
    arm_file: Path | None = None,
    overrides: dict[str, Any] | None = None,
    bare: bool = False,
    motors: dict[str, Any] | None = None,
) -> Robot:
    """The robot of ``urdf``: its sidecar's keys, then a named robot's ``motors`` (ftsmc's file of its
    rotor inertias), then an arm file's ``overrides``, each replacing the keys before it; ``bare``: the
    description as ftsmc simulated it before it read joint dynamics (no URDF damping or friction, no SRDF
    rotor parameters, no motors file; a sidecar's or arm file's armature still counts)."""
    sidecar = read_sidecar(urdf)
    extras = {**sidecar, **(motors or {}), **(overrides or {})}
    locked = _locked_dict(extras.get("lock_joints") if lock_joints is None else lock_joints)
    check_urdf(urdf, list(locked))
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RobotLoadError(f"Pinocchio could not build a model from {urdf}: {first}") from None

    def where(key: str) -> Path:  # the file a key came from
        if arm_file is not None and key in (overrides or {}):
            return arm_file
        if motors is not None and key in motors:
            return Path(str(motors.get("_file", "ftsmc's motors file")))
        return Path(urdf).with_suffix(".toml")

    names = [model.names[i] for i in range(1, model.njoints)]
    vidx = [model.joints[i].idx_v for i in range(1, model.njoints)]
    # per joint (by name), where each of its numbers came from: the rule of JOINT_DYNAMICS_RULE
    by_joint: dict[str, dict[str, str]] = {f: {} for f in JOINT_FIELDS}
    sources: dict[str, str] = {}

    def put(field: str, values: dict[str, float], label: str, add: bool = False) -> None:
        arr = np.asarray(getattr(model, JOINT_FIELDS[field][0]), dtype=float).copy()
        for joint, value in values.items():
            k = vidx[names.index(joint)]
            arr[k] = arr[k] + value if add else value
            before = by_joint[field].get(joint)
            by_joint[field][joint] = f"{before} + {label}" if add and before else label
        setattr(model, JOINT_FIELDS[field][0], arr)

    model.armature[:] = 0.0
    if bare:  # as ftsmc simulated every arm before it read joint dynamics: the URDF's ignored
        model.damping = np.zeros(model.nv)
        model.friction = np.zeros(model.nv)
    else:
        _check_joint_dynamics(model, urdf)
        for field, tag in (("damping", "<dynamics damping>"), ("friction", "<dynamics friction>")):
            values = np.asarray(getattr(model, field), dtype=float)
            for n, k in zip(names, vidx):
                if values[k] != 0:
                    by_joint[field][n] = f"{urdf} {tag}"
        put("armature", _transmission_armature(urdf, names), f"{urdf} <transmission> drake:rotor_inertia")
        srdf = _srdf_of(urdf, extras.get("srdf"), where("srdf") if "srdf" in extras else None)
        rotor = _rotor_params(model, srdf) if srdf is not None else {}
        if rotor:  # armature = rotor inertia × gear ratio², every block's joints (Pinocchio's loader keeps the first)
            put("armature", rotor, f"{srdf} <rotor_params>")
    if "mjcf" in extras:  # named by a sidecar or arm file: read on a bare variant too, as its armature is
        file = where("mjcf")
        path = Path(extras["mjcf"])
        if not path.is_absolute():
            path = file.resolve().parent / path
        kinds = ["slide" if "Prismatic" in model.joints[i].shortname() else "hinge" for i in range(1, model.njoints)]
        for field, table in mjcf_joint_dynamics(path, names, kinds, locked).items():
            put(field, table, f"{path} <joint {'frictionloss' if field == 'friction' else field}>")
    for field in ("damping", "friction"):
        if field in extras:
            put(field, _joint_values(model, field, extras[field], where(field), locked), str(where(field)))
    if "armature" in extras:  # rotor inertias added to the description's (an SRDF's rotor parameters)
        put("armature", _joint_values(model, "armature", extras["armature"], where("armature"), locked),
            str(where("armature")), add=True)  # fmt: skip
    for field, table in (extras.get("identified") or {}).items():
        if field == "payload":
            frames = [f.name for f in model.frames]
            if table["frame"] not in frames:
                raise RobotLoadError(
                    f"{where('identified')}: [identified.payload] names frame {table['frame']!r}, which the URDF "
                    f"does not have; frames: {', '.join(frames)}"
                )
            f = model.frames[frame_id(model, table["frame"])]
            body = pin.Inertia(float(table["mass"]), np.asarray(table["com"], dtype=float), np.zeros((3, 3)))
            model.inertias[f.parentJoint] = model.inertias[f.parentJoint] + f.placement.act(body)
            sources["payload"] = f"{where('identified')} [identified.payload]"
            continue
        put(
            field,
            _joint_values(model, field, table, where("identified"), locked),
            f"{where('identified')} [identified]",
        )
    sources.update(
        {  # every file a field's numbers came from, in the order of the rule
            field: " + ".join(dict.fromkeys(a for label in by_joint[field].values() for a in label.split(" + ")))
            for field in JOINT_FIELDS
        }
    )
    sources = {field: text for field, text in sources.items() if text}
    model_before_lock = model
    if locked:
        for j in locked:
            if not model.existJointName(j):
                raise UnknownNameError("joint", j, [model.names[i] for i in range(1, model.njoints)])
        if len(locked) >= model.njoints - 1:
            raise RobotLoadError(
                f"{urdf}: locking {', '.join(map(repr, locked))} leaves no joint to move "
                "(lock_joints locks every joint)"
            )
        ids = [model.getJointId(j) for j in locked]
        model = pin.buildReducedModel(model, ids, _reference_config(model, locked))
    if "gravity" in extras:
        model.gravity.linear[:] = [0.0, 0.0, -float(extras["gravity"])]
    masses = extras.get("nominal_masses") if nominal else None
    if masses is not None:
        if len(masses) != model.njoints - 1:
            raise RobotLoadError(
                f"{where('nominal_masses')}: nominal_masses has {len(masses)} values for {model.njoints - 1} bodies"
            )
        for i, m in enumerate(masses, start=1):
            body = model.inertias[i]
            model.inertias[i] = pin.Inertia(float(m), body.lever.copy(), body.inertia * (float(m) / body.mass))
    source = {
        "kind": "urdf",
        "name": name,
        "urdf": str(urdf),
        "package_dirs": [str(d) for d in package_dirs],
        "locked_joints": locked,
        "nominal": masses is not None,
    }  # True only where the controller's model differs from the file
    if arm_file is not None:
        source["arm_file"] = str(arm_file)
    if bare:
        source["bare"] = True
    source["joint_dynamics"] = sources
    if "joint_stiffness" in extras:  # the flexible plant's stiffness per moving joint, and its file
        source["joint_stiffness"] = _stiffness_table(model_before_lock, extras["joint_stiffness"], where, locked)
        source["joint_stiffness_file"] = str(where("joint_stiffness"))
    source["joint_dynamics_by_joint"] = {
        field: {j: src for j, src in table.items() if j not in locked} for field, table in by_joint.items()
    }
    label = f"{name} (nominal)" if masses is not None else name
    return Robot(model, label, source, end_effector or extras.get("end_effector"))


def _stiffness_table(model: pin.Model, value: Any, where: Any, locked: dict[str, float]) -> dict[str, float]:
    """A sidecar's or arm file's ``joint_stiffness`` (one number, one per joint, or a table by joint; checked) as
    ``{joint: stiffness}`` over the joints left moving."""
    names = [model.names[i] for i in range(1, model.njoints)]
    if not isinstance(value, (list, dict)):
        table = {j: float(value) for j in names}
    else:
        table = _joint_values(model, "joint_stiffness", value, where("joint_stiffness"), locked)
    return {j: k for j, k in table.items() if j not in locked}


def _check_joint_dynamics(model: pin.Model, urdf: Path) -> None:
    """The URDF's ``<dynamics damping friction>``: finite, >= 0 and below 1e6, else an error naming the joint."""
    for field, unit in (("damping", "N·m·s/rad"), ("friction", "N·m")):
        values = np.asarray(getattr(model, field), dtype=float)
        for i in range(1, model.njoints):
            j = model.joints[i]
            for k in range(j.idx_v, j.idx_v + j.nv):
                v = values[k]
                if not (0.0 <= v < 1e6):
                    raise RobotLoadError(
                        f'{urdf}: joint {model.names[i]!r} has <dynamics {field}="{v:g}"/>; it must lie in '
                        f"[0, 1e6) [{unit}]"
                    )


def _srdf_of(urdf: Path, given: str | None, file: Path | None) -> Path | None:
    """The SRDF whose rotor parameters a description carries: the sidecar's or arm file's ``srdf``
    (relative to that file), else ``NAME.srdf`` beside ``NAME.urdf`` or in ``../srdf/`` (the ROS
    layout example-robot-data follows), else none."""
    if given is not None:
        path = Path(given)
        if not path.is_absolute() and file is not None:
            path = file.resolve().parent / path
        if not path.is_file():
            raise RobotLoadError(f"{file}: its srdf {path} is not found")
        return path
    for cand in (urdf.with_suffix(".srdf"), urdf.parent.parent / "srdf" / (urdf.stem + ".srdf")):
        if cand.is_file():
            return cand
    return None


def _rotor_params(model: pin.Model, srdf: Path) -> dict[str, float]:
    """``{joint: rotor inertia × gear ratio²}`` [kg·m²] of every ``<rotor_params>`` block of ``srdf`` (Pinocchio's
    rule; its ``loadRotorParameters`` reads the first block only); each checked (a joint of the model, a rotor
    inertia ``mass`` >= 0 and a ``gear_ratio`` > 0, finite), as Pinocchio's loader does not."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(srdf).getroot()
    except (ET.ParseError, OSError) as exc:
        raise RobotLoadError(f"malformed SRDF {srdf}: {exc}") from None
    blocks = root.findall("rotor_params")
    named: dict[str, float] = {}
    names = [model.names[i] for i in range(1, model.njoints)]
    for block in blocks:
        for el in block.findall("joint"):
            joint = el.get("name")
            if joint not in names:
                raise RobotLoadError(
                    f"{srdf}: <rotor_params> names joint {joint!r}, which the URDF does not have; "
                    f"joints: {', '.join(names)}"
                )
            for attr, ok, allowed in (
                ("mass", lambda x: 0 <= x < 1e6, "a rotor inertia in [0, 1e6) [kg·m²]"),
                ("gear_ratio", lambda x: 0 < x < 1e6, "a gear ratio in (0, 1e6)"),
            ):
                raw = el.get(attr)
                try:
                    value = float(raw) if raw is not None else math.nan
                except ValueError:
                    value = math.nan
                if not ok(value):
                    raise RobotLoadError(f"{srdf}: joint {joint!r}: {attr} must be {allowed}; got {raw!r}")
            if joint in named:
                raise RobotLoadError(f"{srdf}: <rotor_params> name joint {joint!r} twice; give each joint once")
            named[str(joint)] = float(el.get("mass")) * float(el.get("gear_ratio")) ** 2  # type: ignore[arg-type]
    return named


def _transmission_armature(urdf: Path, names: list[str]) -> dict[str, float]:
    """Drake's URDF dialect: each ``<transmission>`` whose ``<actuator>`` carries ``<drake:rotor_inertia
    value=…/>`` (and ``<drake:gear_ratio value=…/>``, 1 without it) gives its joint the reflected rotor
    inertia ``rotor_inertia × gear_ratio²`` [kg·m²], the rule of an SRDF's ``<rotor_params>``; each value
    checked (a joint of the URDF, a rotor inertia in [0, 1e6), a gear ratio in (0, 1e6))."""
    import xml.etree.ElementTree as ET

    root = ET.parse(urdf).getroot()  # check_urdf parsed it already: well formed
    out: dict[str, float] = {}

    def local(tag: Any) -> str:
        return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""

    for tr in root.iter("transmission"):
        joint_el, actuator = tr.find("joint"), tr.find("actuator")
        if actuator is None:
            continue
        found = {local(el.tag): el for el in actuator if local(el.tag) in ("rotor_inertia", "gear_ratio")}
        if "rotor_inertia" not in found:
            continue
        joint = joint_el.get("name") if joint_el is not None else None
        if joint not in names:
            raise RobotLoadError(
                f"{urdf}: <transmission name={tr.get('name')!r}> gives a rotor inertia to joint {joint!r}, which the "
                f"URDF does not have; joints: {', '.join(names)}"
            )
        values = {}
        for attr, ok, allowed, default in (
            ("rotor_inertia", lambda x: 0 <= x < 1e6, "a rotor inertia in [0, 1e6) [kg·m²]", None),
            ("gear_ratio", lambda x: 0 < x < 1e6, "a gear ratio in (0, 1e6)", "1"),
        ):
            raw = found[attr].get("value") if attr in found else default
            try:
                value = float(raw) if raw is not None else math.nan
            except ValueError:
                value = math.nan
            if not ok(value):
                raise RobotLoadError(
                    f"{urdf}: <transmission> of joint {joint!r}: drake:{attr} value must be {allowed}; got {raw!r}"
                )
            values[attr] = value
        out[str(joint)] = values["rotor_inertia"] * values["gear_ratio"] ** 2
    return out


def _joint_values(model: pin.Model, key: str, given: Any, file: Path, locked: dict[str, float]) -> dict[str, float]:
    """A sidecar's or arm file's ``key`` (armature, damping, friction) as ``{joint: value}`` over the full
    ``model``'s joints: a table by joint name, one value per joint of the URDF, or one per joint left moving
    once ``locked`` are locked."""
    names = [model.names[i] for i in range(1, model.njoints)]
    if isinstance(given, dict):
        for joint in given:
            if joint not in names:
                raise RobotLoadError(
                    f"{file}: {key} names joint {joint!r}, which the URDF does not have; joints: {', '.join(names)}"
                )
        return {j: float(v) for j, v in given.items()}
    moving = [n for n in names if n not in locked]
    if len(given) == len(names):
        targets = names
    elif len(given) == len(moving):
        targets = moving
    else:
        counts = f"{len(names)} (one per joint of the URDF)" + (
            f" or {len(moving)} (one per joint left moving)" if locked else ""
        )
        raise RobotLoadError(
            f"{file}: {key} has {len(given)} values for {len(moving)} joints; give {counts}, or a table "
            f"{{joint = {key}}}"
        )
    return {joint: float(value) for joint, value in zip(targets, given)}


def load_robot(
    name_or_urdf_path: str | os.PathLike,
    *,
    package_dirs: Sequence[str | os.PathLike] = (),
    lock_joints: Any = None,
    end_effector: str | None = None,
    nominal: bool = False,
) -> Robot:
    """Load an arm by name (example-robot-data's, or ``"two_link"``, the paper's), URDF path or arm file.

    A description may carry a sidecar ``NAME.toml`` beside ``NAME.urdf`` with what URDF cannot
    hold (:data:`SIDECAR_KEYS`: armature, gravity, payload frame, joints to lock, and the masses a
    controller believes); the paper's arm is such a folder, ``robots/two_link/``. An arm file
    ``ARM.toml`` (:func:`read_arm_file`) names a URDF (or a robot) and holds such keys itself, for a
    description one cannot write beside; the robot is named after the file.

    Args:
        name_or_urdf_path: one of :func:`robot_names`, a path to a ``.urdf`` file or to an arm
            file ``.toml``.
        package_dirs: folders searched first for ``package://`` meshes (then ``ROS_PACKAGE_PATH``,
            ``AMENT_PREFIX_PATH``, the URDF's ancestors, example-robot-data: :func:`find_package`).
            Meshes are only needed for viewing.
        lock_joints: joints to lock, as a list of names (locked at 0) or a mapping
            ``{name: angle [rad]}`` (default: the sidecar's, or the fingers of grippers for named
            robots, or none).
        end_effector: frame for payloads (default: the robot's tool frame for named robots, the
            sidecar's, or the child link of the last joint).
        nominal: the model a controller believes: the sidecar's ``nominal_masses`` in place of the
            file's (the same model when there are none).

    Returns:
        the :class:`Robot`: the description as its files give it (``nominal=False``), or as the
        controller believes it.

    Raises:
        UnknownNameError: an unknown name, listing the valid ones; an unknown joint or frame.
        RobotLoadError: a missing or malformed URDF, sidecar or arm file, a floating/planar/mimic
            joint, an impossible inertia.
    """
    if not isinstance(name_or_urdf_path, (str, os.PathLike)):
        raise _v.ParameterTypeError(
            "name_or_urdf_path", "a robot name, a path to a .urdf file or to an arm file ARM.toml", name_or_urdf_path
        )
    key = os.fspath(name_or_urdf_path)
    dirs = [Path(d) for d in package_dirs]
    if key in robot_names():
        urdf, more, locked, ee, motors, bare = _named(key)
        robot = _build_from_urdf(
            urdf,
            dirs + more,
            locked if lock_joints is None else lock_joints,
            key,
            end_effector or ee,
            nominal,
            bare=bare,
            motors=motors,
        )
        robot.source["named"] = key
        return robot
    path = Path(key)
    if path.suffix.lower() == ".toml":
        if not path.is_file():
            raise RobotLoadError(f"arm file not found: {path}")
        return _build_from_arm_file(path.resolve(), dirs, lock_joints, end_effector, nominal)
    if path.suffix.lower() != ".urdf" and not path.exists():
        raise UnknownNameError(
            "robot", key, robot_names() + ["<path to a .urdf file>", "<path to an arm file ARM.toml>"]
        )
    if not path.is_file():
        raise RobotLoadError(f"URDF file not found: {path}")
    path = path.resolve()
    return _build_from_urdf(path, [d.resolve() for d in dirs], lock_joints, path.stem, end_effector, nominal)


def _named(name: str) -> tuple[Path, list[Path], Any, str | None, dict[str, Any] | None, bool]:
    """A named robot's URDF, the folders its meshes are found in, its joints locked by default, its
    tool frame, ftsmc's motors file's keys (``None`` without one) and whether it is the bare variant
    (``NAME_bare``: the description without its joint dynamics)."""
    if name == TWO_LINK:
        folder = _two_link_dir()
        return folder / "two_link.urdf", [folder], None, None, None, False
    bare = name.endswith(BARE) and name[: -len(BARE)] in _ERD_ROBOTS
    base = name[: -len(BARE)] if bare else name
    rel, locked, ee = _ERD_ROBOTS[base]
    share = _erd_share()
    motors = None
    if not bare and base in _motor_robots():
        file = _robots_dir() / "motors" / f"{base}.toml"
        motors = {**_checked_extras(_read_toml(file), file), "_file": str(file)}
    return share / "example-robot-data" / "robots" / rel, [share], locked, ee, motors, bare


def _build_from_arm_file(
    file: Path, dirs: list[Path], lock_joints: Any, end_effector: str | None, nominal: bool
) -> Robot:
    """The robot an arm file describes (:func:`read_arm_file`), named after the file: a named
    robot's defaults (locked joints, tool frame) where the file and the caller give none."""
    urdf, extras = read_arm_file(file)
    motors, bare = None, False
    if urdf in robot_names():
        path, more, locked, ee, motors, bare = _named(urdf)
        dirs = dirs + more
        if lock_joints is None and "lock_joints" not in extras:
            lock_joints = locked
        end_effector = end_effector or extras.get("end_effector") or ee
    else:
        path, dirs = Path(urdf), [d.resolve() for d in dirs]
    return _build_from_urdf(path, dirs, lock_joints, file.stem, end_effector, nominal, file, extras, bare, motors)


def robot_from_source(source: dict[str, Any]) -> Robot:
    """Rebuild a robot's kinematics from :attr:`Robot.source` (as stored in a result file)."""
    if not isinstance(source, dict):
        raise RobotLoadError(f"cannot rebuild a robot from {source!r}")
    kind = source.get("kind")
    nominal = bool(source.get("nominal", False))
    if kind == "two_link":  # files written before the two-link arm became a robot folder
        return load_robot(TWO_LINK, nominal=nominal)
    if kind == "urdf" and source.get("urdf"):
        name = source.get("name", "")
        locked = source.get("locked_joints")
        arm_file = source.get("arm_file")
        if isinstance(arm_file, str) and Path(arm_file).is_file():
            return load_robot(arm_file, lock_joints=locked, nominal=nominal)
        named = source.get("named")
        if isinstance(named, str) and named in robot_names():  # rebuilt by its name (its motors file included)
            return load_robot(named, lock_joints=locked, nominal=nominal)
        if name in robot_names() and not Path(source["urdf"]).is_file():
            return load_robot(name, lock_joints=locked, nominal=nominal)
        if not Path(source["urdf"]).is_file():
            raise RobotLoadError(
                f"the run's robot description {source['urdf']} is gone (moved or renamed); "
                "point to it with --robot PATH (replay(..., robot=load_robot(PATH)))"
            )
        return _build_from_urdf(
            Path(source["urdf"]),
            [Path(d) for d in source.get("package_dirs", [])],
            locked,
            name or Path(source["urdf"]).stem,
            None,
            nominal,
            bare=bool(source.get("bare", False)),
        )
    raise RobotLoadError(f"cannot rebuild a robot of kind {kind!r} (only URDF-based robots can be replayed)")


__all__ = ["SIDECAR_KEYS", "load_robot", "read_arm_file", "read_sidecar", "robot_from_source"]
