r"""Robot models: a Pinocchio model with the nominal terms a controller needs.

A :class:`Robot` wraps one ``pinocchio.Model``. A closed loop uses two of them: the
*plant* (the true robot, integrated with ``aba``) and the *nominal* model the
controller believes (``crba`` for ``M0``, ``nonLinearEffects`` for ``C0 q̇ + G0``,
``computeGeneralizedGravity`` for ``G0``). :meth:`Robot.perturbed` makes a plant from a
nominal model: per-link mass/inertia scale and an end-effector payload [kg].

Robots come from example-robot-data (6.x, which ships URDFs and meshes only; the files
are located through the installed distribution, no loader package needed), from any
URDF path, or from the paper's two-link arm in ``robots/two_link/``.
"""

from __future__ import annotations

import copy
import importlib.metadata
import math
import os
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from . import _validate as _v
from .errors import ParameterError, RobotLoadError, ShapeError, UnknownNameError

# name -> (URDF path under example-robot-data's robots/, joints to lock, end-effector frame)
_ERD_ROBOTS: dict[str, tuple[str, tuple[str, ...], str]] = {
    "double_pendulum": ("double_pendulum_description/urdf/double_pendulum_simple.urdf", (), "link2"),
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2"),
              "panda_hand"),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", (), "tool0"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", (), "tool0"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", (), "tool0"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", (), "link7"),
    "z1": ("z1_description/urdf/z1.urdf", ("jointGripper",), "link06"),
}
TWO_LINK = "two_link"


def robot_names() -> list[str]:
    """Names accepted by :func:`load_robot` (besides URDF paths)."""
    return sorted([*_ERD_ROBOTS, TWO_LINK])


def _erd_share() -> Path:
    """The ``share/`` folder of the installed example-robot-data (its ``package://`` root)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - a dependency
        raise RobotLoadError("example-robot-data is not installed; pip install example-robot-data") from None
    share = Path(str(dist.locate_file("cmeel.prefix/share")))
    if not (share / "example-robot-data" / "robots").is_dir():  # pragma: no cover
        raise RobotLoadError(f"example-robot-data's robots not found under {share}")
    return share


def _two_link_dir() -> Path:
    """``robots/two_link`` in a wheel (``ftsmc/_robots``) or in the source tree."""
    here = Path(__file__).resolve().parent
    for cand in (here / "_robots" / "two_link", here.parents[1] / "robots" / "two_link"):
        if (cand / "two_link.urdf").is_file():
            return cand
    raise RobotLoadError("the paper's two-link arm (robots/two_link/two_link.urdf) is missing "
                         "from this installation")


def _resolve_mesh(filename: str, base: Path, package_dirs: Sequence[Path]) -> Path | None:
    if filename.startswith("package://"):
        rel = filename[len("package://"):]
        for d in package_dirs:
            p = Path(d) / rel
            if p.exists():
                return p
        return None
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    p = Path(filename)
    if not p.is_absolute():
        p = base / p
    return p if p.exists() else None


def check_urdf(path: str | os.PathLike, package_dirs: Sequence[str | os.PathLike] = ()) -> None:
    """Check that ``path`` is well-formed URDF XML whose meshes all exist.

    Raises:
        RobotLoadError: naming the file and what is wrong (XML syntax error with its line,
            no ``<robot>`` root, or each mesh that cannot be found).
    """
    path = Path(path)
    if not path.is_file():
        raise RobotLoadError(f"URDF file not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotLoadError(f"malformed URDF {path}: {exc}") from None
    if root.tag != "robot":
        raise RobotLoadError(f"malformed URDF {path}: the root element is <{root.tag}>, expected <robot>")
    dirs = [Path(d) for d in package_dirs]
    missing = []
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename")
        if fn and _resolve_mesh(fn, path.parent, dirs) is None:
            missing.append(fn)
    if missing:
        shown = ", ".join(sorted(set(missing))[:5])
        raise RobotLoadError(f"URDF {path} refers to {len(set(missing))} mesh file(s) that cannot be "
                             f"found: {shown} (package dirs searched: {[str(d) for d in dirs]})")


@dataclass(frozen=True)
class TwoLinkParameters:
    r"""The closed form (62)–(63) of the paper's two-link arm.

    Attributes:
        m1, m2: tip masses [kg]; l1, l2: lengths [m]; J1, J2: rotor inertias [kg·m²];
        g: gravity [m/s²].
    """

    m1: float = 0.5
    m2: float = 1.5
    l1: float = 1.0
    l2: float = 0.8
    J1: float = 5.0
    J2: float = 5.0
    g: float = 9.8

    @property
    def N(self) -> tuple[float, float, float, float, float, float]:
        """``(N1, …, N6)`` of (63)."""
        m1, m2, l1, l2 = self.m1, self.m2, self.l1, self.l2
        n3 = m2 * l2**2
        return ((m1 + m2) * l1**2 + m2 * l2**2 + self.J1, m2 * l1 * l2, n3, n3 + self.J2,
                (m1 + m2) * self.g * l1, m2 * self.g * l2)

    def M(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix (62) [kg·m²]."""
        n1, n2, n3, n4, _, _ = self.N
        c2 = math.cos(q[1])
        return np.array([[n1 + 2 * n2 * c2, n3 + n2 * c2], [n3 + n2 * c2, n4]])

    def Cv(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis/centrifugal torques ``C(q, q̇) q̇`` [N·m]."""
        n2 = self.N[1]
        s2 = math.sin(q[1])
        return np.array([-n2 * s2 * (2 * v[0] * v[1] + v[1] ** 2), n2 * s2 * v[0] ** 2])

    def G(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques (62) [N·m]."""
        n5, n6 = self.N[4], self.N[5]
        return np.array([n5 * math.cos(q[0]) + n6 * math.cos(q[0] + q[1]), n6 * math.cos(q[0] + q[1])])


class Robot:
    """One Pinocchio model and the dynamics calls ftsmc needs.

    Args:
        model: the ``pinocchio.Model``; only models with ``nq == nv`` (revolute and
            prismatic joints) are supported.
        name: a label.
        source: how the model was built (kept so it can be rebuilt, e.g. with meshes).
        end_effector: the frame at which a payload is attached.

    Attributes:
        model: the ``pinocchio.Model``.
        data: its ``pinocchio.Data`` (not shared between threads).
    """

    def __init__(self, model: pin.Model, name: str = "robot", source: dict[str, Any] | None = None,
                 end_effector: str | None = None) -> None:
        if not isinstance(model, pin.Model):
            raise _v.ParameterTypeError("model", "a pinocchio.Model", model)
        if model.nq != model.nv:
            raise RobotLoadError(f"robot {name!r} has nq = {model.nq} != nv = {model.nv} (continuous or "
                                 "free-flyer joints); ftsmc supports fixed-base arms with revolute or "
                                 "prismatic joints only")
        if model.nv < 1:
            raise RobotLoadError(f"robot {name!r} has no actuated joint")
        self.model = model
        self.data = model.createData()
        self.name = name
        self.source = dict(source or {})
        if end_effector is None:
            end_effector = model.frames[len(model.frames) - 1].name
        if not model.existFrame(end_effector):
            raise UnknownNameError("frame", end_effector, [f.name for f in model.frames])
        self.end_effector = end_effector

    # -- sizes -------------------------------------------------------------
    @property
    def nv(self) -> int:
        """Number of joints (degrees of freedom)."""
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        return [self.model.names[i] for i in range(1, self.model.njoints)]

    def check_q(self, q: Any, name: str = "q") -> np.ndarray:
        """``q`` as a float array of length nv, or a :class:`ShapeError`."""
        if isinstance(q, np.ndarray) and q.dtype == np.float64 and q.shape == (self.nv,) and np.isfinite(q).all():
            return q
        try:
            ndim = np.ndim(q)
        except (TypeError, ValueError):
            raise _v.ParameterTypeError(name, f"an array of {self.nv} real numbers", q) from None
        if not isinstance(q, (str, bytes)) and ndim != 1:
            raise ShapeError(name, f"a 1-D array of {self.nv}", f"shape {np.shape(q)}", "joint values")
        return _v.vector(name, q, self.nv, "joint values")

    # -- dynamics ----------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``M(q)`` [kg·m²] from CRBA, symmetrised (CRBA fills the upper triangle)."""
        q = self.check_q(q)
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``C(q, q̇) q̇ + G(q)`` [N·m] (``pinocchio.nonLinearEffects``)."""
        return pin.nonLinearEffects(self.model, self.data, self.check_q(q), self.check_q(v, "v")).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``G(q)`` [N·m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.check_q(q)).copy()

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``q̈ = M⁻¹ (τ − C q̇ − G)`` [rad/s²] (``pinocchio.aba``)."""
        return pin.aba(self.model, self.data, self.check_q(q), self.check_q(v, "v"), self.check_q(tau, "tau"),
                       pin.Convention.WORLD).copy()

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``τ = M q̈ + C q̇ + G`` [N·m] (``pinocchio.rnea``)."""
        return pin.rnea(self.model, self.data, self.check_q(q), self.check_q(v, "v"), self.check_q(a, "a")).copy()

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    # -- uncertainty -------------------------------------------------------
    def total_mass(self) -> float:
        return float(sum(self.model.inertias[i].mass for i in range(1, self.model.njoints)))

    def perturbed(self, mass_scale: float | Sequence[float] = 1.0, payload: float = 0.0,
                  name: str | None = None) -> "Robot":
        """A copy with scaled link inertias and a point payload at :attr:`end_effector`.

        Args:
            mass_scale: factor on each link's mass and rotational inertia (the centre of
                mass stays); a scalar or one factor per body (``njoints - 1`` values), each > 0.
            payload: point mass at the end-effector frame [kg], ≥ 0.

        Returns:
            a new :class:`Robot` (e.g. the plant, when ``self`` is the nominal model).
        """
        nb = self.model.njoints - 1
        if np.ndim(mass_scale) == 0:
            scales = np.full(nb, _v.positive("mass_scale", mass_scale))
        else:
            scales = _v.vector("mass_scale", mass_scale, nb, "per-body factors")
            if np.any(scales <= 0):
                raise ParameterError("mass_scale", "contain only factors > 0", list(scales))
        payload = _v.nonnegative("payload", payload)
        model = self.model.copy()
        for i in range(1, model.njoints):
            I = model.inertias[i]
            model.inertias[i] = pin.Inertia(I.mass * scales[i - 1], I.lever.copy(), I.inertia * scales[i - 1])
        if payload > 0.0:
            fid = model.getFrameId(self.end_effector)
            frame = model.frames[fid]
            lever = frame.placement.translation.copy()
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + pin.Inertia(
                payload, lever, np.zeros((3, 3)))
        src = dict(self.source)
        src["perturbation"] = {"mass_scale": scales.tolist(), "payload": payload}
        return Robot(model, name or f"{self.name} (perturbed)", src, self.end_effector)

    # -- pickling (pinocchio.Data is rebuilt) -------------------------------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.pop("data", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.data = self.model.createData()

    def __deepcopy__(self, memo: dict) -> "Robot":
        return Robot(self.model.copy(), self.name, copy.deepcopy(self.source, memo), self.end_effector)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nv={self.nv}, mass={self.total_mass():.4g} kg)"

    # -- visuals -----------------------------------------------------------
    def visual_model(self) -> pin.GeometryModel:
        """Build the visual ``pinocchio.GeometryModel`` (meshes resolved) for this robot."""
        src = self.source
        urdf = src.get("urdf")
        if not urdf:
            raise RobotLoadError(f"robot {self.name!r} was not built from a URDF; it has no visuals")
        dirs = [str(d) for d in src.get("package_dirs", [])]
        full = pin.buildModelFromUrdf(urdf)
        geom = pin.buildGeomFromUrdf(full, urdf, pin.GeometryType.VISUAL, package_dirs=dirs)
        locked = src.get("locked_joints", [])
        if locked:
            ids = [full.getJointId(j) for j in locked]
            _, geom = pin.buildReducedModel(full, geom, ids, pin.neutral(full))
        return geom


def _build_from_urdf(urdf: Path, package_dirs: Sequence[Path], lock_joints: Sequence[str],
                     name: str, end_effector: str | None) -> Robot:
    check_urdf(urdf, package_dirs)
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RobotLoadError(f"Pinocchio could not build a model from {urdf}: {first}") from None
    locked = list(lock_joints)
    if locked:
        for j in locked:
            if not model.existJointName(j):
                raise UnknownNameError("joint", j, [model.names[i] for i in range(1, model.njoints)])
        ids = [model.getJointId(j) for j in locked]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    source = {"kind": "urdf", "name": name, "urdf": str(urdf),
              "package_dirs": [str(d) for d in package_dirs], "locked_joints": locked}
    return Robot(model, name, source, end_effector)


def load_robot(name_or_urdf_path: str | os.PathLike, *, package_dirs: Sequence[str | os.PathLike] = (),
               lock_joints: Sequence[str] | None = None, end_effector: str | None = None) -> Robot:
    """Load an arm by example-robot-data name, ``"two_link"``, or URDF path.

    Args:
        name_or_urdf_path: one of :func:`robot_names` or a path to a ``.urdf`` file.
        package_dirs: folders that ``package://`` mesh URIs are resolved against (for a
            path; the URDF's own folder and its parents are always searched).
        lock_joints: joints to lock at their neutral value (default: the fingers of
            grippers for named robots, none for paths).
        end_effector: frame for payloads (default: the robot's tool frame, or the last frame).

    Returns:
        the :class:`Robot` (nominal data as in the file).

    Raises:
        UnknownNameError: an unknown name, listing the valid ones.
        RobotLoadError: a missing or malformed URDF, or a missing mesh.
    """
    key = os.fspath(name_or_urdf_path)
    if key == TWO_LINK:
        return paper_two_link(nominal=False)
    if key in _ERD_ROBOTS:
        rel, locked, ee = _ERD_ROBOTS[key]
        share = _erd_share()
        urdf = share / "example-robot-data" / "robots" / rel
        return _build_from_urdf(urdf, [share], locked if lock_joints is None else lock_joints, key,
                                end_effector or ee)
    path = Path(key)
    if path.suffix.lower() != ".urdf" and not path.exists():
        raise UnknownNameError("robot", key, robot_names() + ["<path to a .urdf file>"])
    if not path.is_file():
        raise RobotLoadError(f"URDF file not found: {path}")
    path = path.resolve()
    dirs = [Path(d) for d in package_dirs] + list(path.parents)[:4]
    return _build_from_urdf(path, dirs, lock_joints or (), path.stem, end_effector)


def _two_link_extras() -> dict[str, Any]:
    with open(_two_link_dir() / "two_link.toml", "rb") as fh:
        return tomllib.load(fh)


def paper_two_link(nominal: bool = False) -> Robot:
    """The paper's two-link arm (62)–(63) as a Pinocchio model.

    Args:
        nominal: ``False`` for the true masses ``m1 = 0.5, m2 = 1.5 kg`` (the plant),
            ``True`` for the nominal ``m10 = 0.4, m20 = 1.2 kg`` the controller believes.

    Returns:
        a :class:`Robot` with armature ``J1 = J2 = 5 kg·m²`` and ``g = 9.8 m/s²``.
    """
    folder = _two_link_dir()
    extras = _two_link_extras()
    robot = _build_from_urdf(folder / "two_link.urdf", [folder], (), TWO_LINK, extras["end_effector"])
    model = robot.model
    model.armature[:] = np.asarray(extras["armature"], dtype=float)
    model.gravity.linear[:] = [0.0, 0.0, -float(extras["gravity"])]
    if nominal:
        for i, m in enumerate(extras["nominal_masses"], start=1):
            I = model.inertias[i]
            model.inertias[i] = pin.Inertia(float(m), I.lever.copy(), I.inertia.copy())
    source = dict(robot.source, kind="two_link", nominal=bool(nominal))
    return Robot(model, "two_link (nominal)" if nominal else "two_link", source, extras["end_effector"])


def robot_from_source(source: dict[str, Any]) -> Robot:
    """Rebuild a robot's kinematics from :attr:`Robot.source` (as stored in a result file)."""
    if not isinstance(source, dict):
        raise RobotLoadError(f"cannot rebuild a robot from {source!r}")
    kind = source.get("kind")
    if kind == "two_link":
        return paper_two_link(nominal=bool(source.get("nominal", False)))
    if kind == "urdf" and source.get("urdf"):
        name = source.get("name", "")
        if name in _ERD_ROBOTS and not Path(source["urdf"]).is_file():
            return load_robot(name, lock_joints=source.get("locked_joints"))
        return _build_from_urdf(Path(source["urdf"]), [Path(d) for d in source.get("package_dirs", [])],
                                source.get("locked_joints", []), name or Path(source["urdf"]).stem, None)
    raise RobotLoadError(f"cannot rebuild a robot of kind {kind!r} (only URDF-based robots can be replayed)")


def two_link_parameters(nominal: bool = False) -> TwoLinkParameters:
    """The closed-form parameters of :func:`paper_two_link` (true or nominal masses)."""
    extras = _two_link_extras()
    m1, m2 = extras["nominal_masses" if nominal else "true_masses"]
    (l1, l2), (J1, J2) = extras["lengths"], extras["armature"]
    return TwoLinkParameters(m1, m2, l1, l2, J1, J2, extras["gravity"])


__all__ = ["Robot", "TwoLinkParameters", "check_urdf", "load_robot", "paper_two_link", "robot_from_source",
           "robot_names",
           "two_link_parameters"]
