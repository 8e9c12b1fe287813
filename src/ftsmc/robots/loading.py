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
from .model import Robot, _locked_dict, _reference_config
from .packages import _ERD_ROBOTS, TWO_LINK, _erd_share, _two_link_dir, robot_names

SIDECAR_KEYS = {
    "armature": "rotor inertias per joint [kg·m²] (Pinocchio's armature)",
    "gravity": "gravity magnitude along −z [m/s²]",
    "end_effector": "the payload frame",
    "lock_joints": "joints to lock: a list of names or a table {joint = angle [rad]}",
    "nominal_masses": "per-body masses [kg] a controller believes (load_robot(..., nominal=True))",
    "closed_form": "a table for the user's own use (not read by the loader)",
}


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
            "armature": lambda v: (
                isinstance(v, list)
                and all(isinstance(x, (int, float)) and not isinstance(x, bool) and 0 <= x < math.inf for x in v)
            ),
            "gravity": lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v),
            "end_effector": lambda v: isinstance(v, str) and bool(v),
            "lock_joints": lambda v: isinstance(v, (list, dict)),
            "nominal_masses": lambda v: isinstance(v, list) and all(isinstance(x, (int, float)) and x > 0 for x in v),
            "closed_form": lambda v: isinstance(v, dict),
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
    if urdf not in (*_ERD_ROBOTS, TWO_LINK):
        target = Path(urdf)
        if not target.is_absolute():
            target = file.resolve().parent / target
        if target.suffix.lower() != ".urdf":
            raise RobotLoadError(f"{file}: urdf must name a robot or a .urdf file; got {urdf!r}")
        if not target.is_file():
            raise RobotLoadError(f"{file}: its URDF {target} is not found")
        urdf = str(target.resolve())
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
) -> Robot:
    extras = {**read_sidecar(urdf), **(overrides or {})}
    locked = _locked_dict(extras.get("lock_joints") if lock_joints is None else lock_joints)
    check_urdf(urdf, list(locked))
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RobotLoadError(f"Pinocchio could not build a model from {urdf}: {first}") from None
    if locked:
        for j in locked:
            if not model.existJointName(j):
                raise UnknownNameError("joint", j, [model.names[i] for i in range(1, model.njoints)])
        ids = [model.getJointId(j) for j in locked]
        model = pin.buildReducedModel(model, ids, _reference_config(model, locked))

    def where(key: str) -> Path:  # the file a key came from
        return arm_file if arm_file is not None and key in (overrides or {}) else Path(urdf).with_suffix(".toml")

    if "armature" in extras:
        if len(extras["armature"]) != model.nv:
            raise RobotLoadError(
                f"{where('armature')}: armature has {len(extras['armature'])} values for {model.nv} joints"
            )
        model.armature[:] = np.asarray(extras["armature"], dtype=float)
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
    label = f"{name} (nominal)" if masses is not None else name
    return Robot(model, label, source, end_effector or extras.get("end_effector"))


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
    if key in (TWO_LINK, *_ERD_ROBOTS):
        urdf, more, locked, ee = _named(key)
        return _build_from_urdf(
            urdf, dirs + more, locked if lock_joints is None else lock_joints, key, end_effector or ee, nominal
        )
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


def _named(name: str) -> tuple[Path, list[Path], Any, str | None]:
    """A named robot's URDF, the folders its meshes are found in, its joints locked by default and
    its tool frame."""
    if name == TWO_LINK:
        folder = _two_link_dir()
        return folder / "two_link.urdf", [folder], None, None
    rel, locked, ee = _ERD_ROBOTS[name]
    share = _erd_share()
    return share / "example-robot-data" / "robots" / rel, [share], locked, ee


def _build_from_arm_file(
    file: Path, dirs: list[Path], lock_joints: Any, end_effector: str | None, nominal: bool
) -> Robot:
    """The robot an arm file describes (:func:`read_arm_file`), named after the file: a named
    robot's defaults (locked joints, tool frame) where the file and the caller give none."""
    urdf, extras = read_arm_file(file)
    if urdf in (TWO_LINK, *_ERD_ROBOTS):
        path, more, locked, ee = _named(urdf)
        dirs = dirs + more
        if lock_joints is None and "lock_joints" not in extras:
            lock_joints = locked
        end_effector = end_effector or extras.get("end_effector") or ee
    else:
        path, dirs = Path(urdf), [d.resolve() for d in dirs]
    return _build_from_urdf(path, dirs, lock_joints, file.stem, end_effector, nominal, file, extras)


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
        if name in (*_ERD_ROBOTS, TWO_LINK) and not Path(source["urdf"]).is_file():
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
        )
    raise RobotLoadError(f"cannot rebuild a robot of kind {kind!r} (only URDF-based robots can be replayed)")


__all__ = ["SIDECAR_KEYS", "load_robot", "read_arm_file", "read_sidecar", "robot_from_source"]
