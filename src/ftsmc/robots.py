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
import re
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
    "panda": ("panda_description/urdf/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2"), "panda_hand"),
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
    raise RobotLoadError("the paper's two-link arm (robots/two_link/two_link.urdf) is missing from this installation")


def _package_name(folder: Path) -> str | None:
    """The ``<name>`` of ``folder/package.xml``, or None."""
    xml = folder / "package.xml"
    if not xml.is_file():
        return None
    try:
        el = ET.parse(xml).getroot().find("name")
    except (ET.ParseError, OSError):
        return None
    return el.text.strip() if el is not None and el.text else None


#: the most folders one ``ROS_PACKAGE_PATH`` entry's crawl visits (a crawl of ``/`` stops there)
MAX_CRAWL = 5_000
#: pseudo file systems a crawl never enters
_NO_CRAWL = ("/proc", "/sys", "/dev", "/run")


def _crawl(root: Path, name: str, depth: int = 6) -> Path | None:
    """ROS 1 style: descend ``root`` until a ``package.xml`` naming ``name`` (not inside packages);
    each folder once (a symlink cycle is not followed round), never into /proc, /sys, /dev or /run,
    at most :data:`MAX_CRAWL` folders."""
    import collections

    todo = collections.deque([(root, 0)])
    seen: set[tuple[int, int]] = set()
    while todo and len(seen) < MAX_CRAWL:
        d, k = todo.popleft()
        try:
            st = d.stat()
        except OSError:
            continue
        if (st.st_dev, st.st_ino) in seen or str(d).startswith(_NO_CRAWL) and str(d) != str(root):
            continue
        seen.add((st.st_dev, st.st_ino))
        pname = _package_name(d)
        if pname is not None:
            if pname == name:
                return d
            continue  # do not descend into another package
        if k >= depth:
            continue
        try:
            kids = sorted(p for p in d.iterdir() if p.is_dir() and not p.name.startswith("."))
        except OSError:
            continue
        todo.extend((p, k + 1) for p in kids)
    return None


def find_package(
    name: str, urdf: str | os.PathLike | None = None, package_dirs: Sequence[str | os.PathLike] = ()
) -> tuple[Path | None, list[str]]:
    """Where ``package://NAME/`` points, found the way ROS tools find it.

    In order: each of ``package_dirs`` (a folder holding the package folder ``NAME``, or the
    package itself); ``ROS_PACKAGE_PATH`` (crawled for a ``package.xml`` whose ``<name>`` is NAME);
    ``AMENT_PREFIX_PATH`` (``PREFIX/share/NAME``); the URDF's ancestor folders, nearest first
    (one that is the package — its ``package.xml`` names NAME, or it is called NAME — or holds
    it as a child); example-robot-data's ``share`` folder.

    Returns:
        ``(folder or None, the places searched)``.
    """
    searched: list[str] = []

    def named(folder: Path) -> bool:
        pname = _package_name(folder)
        return folder.is_dir() and (pname == name or (pname is None and folder.name == name))

    for d in (Path(p) for p in package_dirs):
        searched.append(str(d))
        if (d / name).is_dir():
            return d / name, searched
        if _package_name(d) == name:
            return d, searched
    for var in ("ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH"):
        for entry in filter(None, os.environ.get(var, "").split(os.pathsep)):
            d = Path(entry)
            searched.append(f"{var}:{d}")
            found = (
                _crawl(d, name)
                if var == "ROS_PACKAGE_PATH"
                else (d / "share" / name if (d / "share" / name).is_dir() else None)
            )
            if found is not None:
                return found, searched
    if urdf is not None:
        for anc in Path(urdf).resolve().parents:
            searched.append(str(anc))
            if named(anc):
                return anc, searched
            if (anc / name).is_dir() and named(anc / name):
                return anc / name, searched
            try:
                kids = [p for p in anc.iterdir() if p.is_dir() and _package_name(p) == name]
            except OSError:
                kids = []
            if kids:
                return sorted(kids)[0], searched
    try:
        share = _erd_share()
    except RobotLoadError:  # pragma: no cover - a dependency
        share = None
    if share is not None:
        searched.append(str(share))
        if (share / name).is_dir():
            return share / name, searched
    return None, searched


def resolve_mesh(
    filename: str, urdf: str | os.PathLike, package_dirs: Sequence[str | os.PathLike] = ()
) -> tuple[Path | None, str]:
    """The file a URDF mesh ``filename`` (``package://``, ``file://`` or a path relative to the
    URDF) refers to, and a note saying where it looked when it is not found."""
    base = Path(urdf).resolve().parent
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        name, _, rel = rest.partition("/")
        folder, searched = find_package(name, urdf, package_dirs)
        if folder is None:
            return None, f"package {name!r} not found (searched: {', '.join(searched)})"
        p = folder / rel
        return (p, "") if p.is_file() else (None, f"{p} does not exist (package {name!r} is {folder})")
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    p = Path(filename)
    if not p.is_absolute():
        p = base / p
    return (p, "") if p.is_file() else (None, f"{p} does not exist")


def _urdf_root(path: Path) -> ET.Element:
    if not path.is_file():
        raise RobotLoadError(f"URDF file not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotLoadError(f"malformed URDF {path}: {exc}") from None
    if root.tag != "robot":
        raise RobotLoadError(f"malformed URDF {path}: the root element is <{root.tag}>, expected <robot>")
    return root


def _number(path: Path, where: str, what: str, text: str | None) -> float:
    """A URDF attribute as a finite float (urdfdom turns what it cannot parse into 0, silently)."""
    try:
        v = float(text) if text is not None else math.nan
    except ValueError:
        v = None
    if v is None or not math.isfinite(v):
        raise RobotLoadError(f"URDF {path}: {where} has {what} = {text!r}; expected a finite number")
    return v


#: the heaviest link and the largest inertia a manipulator's description may give (beyond them the
#: file has a unit or digit wrong: 1e300 kg is not a link) [kg], [kg·m²]
MAX_LINK_MASS = 1e5
MAX_LINK_INERTIA = 1e5


def check_inertia(where: str, mass: float, inertia: np.ndarray, source: str = "") -> None:
    """A rigid body's mass [kg] and rotational inertia [kg·m²] about its centre of mass are
    physical: mass finite and > 0 where the body carries inertia (a massless body has zero
    inertia), the inertia symmetric positive semi-definite and its principal moments obeying the
    triangle inequality ``I1 ≤ I2 + I3``.

    Raises:
        RobotLoadError: naming ``where`` (the link) and the values.
    """
    pre = f"{source}: " if source else ""
    I = np.asarray(inertia, dtype=float)
    if not (math.isfinite(mass) and np.all(np.isfinite(I))):
        raise RobotLoadError(f"{pre}{where} has a non-finite mass or inertia (mass {mass!r})")
    if mass < 0 or (mass == 0 and np.any(I != 0)):
        raise RobotLoadError(f"{pre}{where} has mass {mass!r} kg; a body that carries inertia needs a mass > 0")
    if mass > MAX_LINK_MASS or np.max(np.abs(I)) > MAX_LINK_INERTIA:
        raise RobotLoadError(
            f"{pre}{where} has mass {mass:g} kg and inertia up to {np.max(np.abs(I)):g} kg·m²; a "
            f"manipulator's link has at most {MAX_LINK_MASS:g} kg and {MAX_LINK_INERTIA:g} kg·m² "
            "(check the file's units and digits)"
        )
    if np.max(np.abs(I - I.T)) > 1e-12 * max(np.max(np.abs(I)), 1e-300):
        raise RobotLoadError(f"{pre}{where} has a non-symmetric inertia {I.tolist()}")
    ev = np.linalg.eigvalsh(I)
    tol = max(1e-9 * np.max(np.abs(ev)), 1e-15)  # rounding in the file's digits
    if ev[0] < -tol:
        raise RobotLoadError(
            f"{pre}{where} has an inertia that is not positive semi-definite: principal moments "
            f"{np.round(ev, 12).tolist()} kg·m²"
        )
    if ev[2] > ev[0] + ev[1] + tol:
        raise RobotLoadError(
            f"{pre}{where} has principal moments {np.round(ev, 12).tolist()} kg·m² that violate "
            "the triangle inequality (the largest exceeds the sum of the other two): no rigid "
            "body has them"
        )


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _origin(path: Path, where: str, el: Any) -> tuple[np.ndarray, np.ndarray]:
    """(R, xyz) of an ``<origin>``: three finite numbers each, or the file is refused (urdfdom
    drops the whole element it belongs to when it cannot parse one: a link would load massless)."""
    if el is None:
        return np.eye(3), np.zeros(3)
    out = []
    for key in ("xyz", "rpy"):
        text = el.get(key)
        parts = (text or "0 0 0").split()
        if len(parts) != 3:
            raise RobotLoadError(f"URDF {path}: {where} has origin {key} = {text!r}; expected three finite numbers")
        out.append([_number(path, where, f"origin {key}", x) for x in parts])
    return _rpy(*out[1]), np.array(out[0])


def _bodies(
    path: Path, root: Any, children: dict[str, list[tuple[str, str, Any]]], child_links: set[str]
) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """The moving rigid bodies: the child link of each moving joint, with every link fixed to it,
    each link's placement (R, xyz) in the body's frame."""
    out: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}

    def walk(link: str, body: str | None, R: np.ndarray, x: np.ndarray) -> None:
        if body is not None:
            out.setdefault(body, {})[link] = (R, x)
        for c, jtype, j in children.get(link, []):
            if jtype == "fixed" and body is not None:
                Rj, xj = _origin(path, f"joint {j.get('name', '?')!r}", j.find("origin"))
                walk(c, body, R @ Rj, x + R @ xj)
            elif jtype == "fixed":  # still welded to the root
                walk(c, None, np.eye(3), np.zeros(3))
            else:
                walk(c, c, np.eye(3), np.zeros(3))

    for r in (n.get("name") for n in root.iter("link") if n.get("name") not in child_links):
        walk(r, None, np.eye(3), np.zeros(3))
    return out


def _placed(inertia: tuple[float, np.ndarray, np.ndarray], R: np.ndarray, x: np.ndarray):
    """A link's (mass, com, I about com) expressed in its body's frame."""
    m, com, I = inertia
    return m, x + R @ com, R @ I @ R.T


def check_urdf(path: str | os.PathLike, lock_joints: Sequence[str] = ()) -> None:
    """Check that ``path`` is well-formed URDF XML that ftsmc can simulate, reading the file
    itself (urdfdom silently turns an unparsable mass into 0 kg).

    Meshes are not needed for that (they are only for viewing, see :meth:`Robot.visual_model`).

    Raises:
        RobotLoadError: naming the file, the link or joint and what is wrong: an XML syntax error
            with its line, no ``<robot>`` root; a mass or inertia that is not a finite number, a
            body with inertia and no positive mass, an inertia that is not positive semi-definite
            or breaks the triangle inequality (:func:`check_inertia`); a zero joint axis; a
            floating or planar joint (ftsmc simulates fixed-base arms); a mimic joint that is not
            locked (not supported: the simulator would treat it as an independent joint).
    """
    path = Path(path)
    root = _urdf_root(path)
    # links welded to the root by fixed joints never move: they do not enter the dynamics, so
    # their inertia is only checked for being numbers. Links fixed to a moving link are one rigid
    # body with it (as Pinocchio merges them): the body is checked, not each placeholder link
    children: dict[str, list[tuple[str, str, Any]]] = {}
    parent_of: dict[str, str] = {}
    for j in root.iter("joint"):
        p, c = j.find("parent"), j.find("child")
        if p is not None and c is not None:
            child = c.get("link")
            if child in parent_of:
                raise RobotLoadError(
                    f"URDF {path}: link {child!r} is the child of two joints ({parent_of[child]!r} "
                    f"and {j.get('name', '?')!r}); a URDF is a tree, each link with one parent joint"
                )
            parent_of[child] = j.get("name", "?")  # type: ignore[index]
            children.setdefault(p.get("link"), []).append((child, j.get("type"), j))  # type: ignore[arg-type]
    child_links = {c for kids in children.values() for c, _, _ in kids}
    # each link's inertia (mass, com, I about com) in its own frame, every number checked
    inertial: dict[str, tuple[float, np.ndarray, np.ndarray]] = {}
    for link in root.iter("link"):
        inert = link.find("inertial")
        if inert is None:
            continue
        where = f"link {link.get('name', '?')!r}"
        m_el = inert.find("mass")
        mass = _number(path, where, "mass value", None if m_el is None else m_el.get("value"))
        I_el = inert.find("inertia")
        val = {
            k: (0.0 if I_el is None else _number(path, where, k, I_el.get(k, "0")))
            for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        }
        I = np.array(
            [
                [val["ixx"], val["ixy"], val["ixz"]],
                [val["ixy"], val["iyy"], val["iyz"]],
                [val["ixz"], val["iyz"], val["izz"]],
            ]
        )
        R, xyz = _origin(path, f"{where} <inertial>", inert.find("origin"))
        inertial[link.get("name")] = (mass, xyz, R @ I @ R.T)  # type: ignore[index]
    problems: list[str] = []
    for body, members in _bodies(path, root, children, child_links).items():
        got = [(n, *_placed(inertial[n], R, x)) for n, (R, x) in members.items() if n in inertial]
        if not got:
            continue
        names = [n for n, *_ in got]
        if len(got) == 1:
            where = f"link {names[0]!r}"
            mass, com, I = got[0][1], got[0][2], got[0][3]
        else:
            where = f"the body of link {body!r} (links {', '.join(repr(n) for n in names)} merged by fixed joints)"
            mass = sum(m for _, m, _, _ in got)
            com = sum(m * c for _, m, c, _ in got) / mass if mass > 0 else np.zeros(3)
            I = np.zeros((3, 3))
            for _, m, c, Ic in got:  # parallel axes, about the body's centre of mass
                d = c - com
                I = I + Ic + m * (float(d @ d) * np.eye(3) - np.outer(d, d))
        try:
            check_inertia(where, mass, I)
        except RobotLoadError as exc:
            problems.append(str(exc))
    if problems:
        raise RobotLoadError(
            f"URDF {path}: "
            + (
                "; ".join(problems)
                if len(problems) == 1
                else f"{len(problems)} bodies no rigid body can be: " + "; ".join(problems)
            )
        )
    for j in root.iter("joint"):
        name, jtype = j.get("name", "?"), j.get("type", "")
        axis = j.find("axis")
        if jtype in ("revolute", "continuous", "prismatic") and axis is not None:
            xyz = (axis.get("xyz") or "1 0 0").split()  # type: ignore[assignment]
            vec = [_number(path, f"joint {name!r}", "axis xyz", x) for x in xyz]
            if len(vec) != 3 or math.sqrt(sum(v * v for v in vec)) == 0.0:
                raise RobotLoadError(
                    f"URDF {path}: joint {name!r} has axis xyz = {axis.get('xyz')!r}; a joint "
                    "needs a non-zero axis of three numbers"
                )
        if jtype in ("floating", "planar"):
            raise RobotLoadError(
                f"URDF {path}: joint {name!r} is of type {jtype!r}; ftsmc simulates fixed-base "
                "arms with revolute, continuous and prismatic joints only"
            )
        mimic = j.find("mimic")
        if mimic is not None and jtype != "fixed" and name not in lock_joints:
            raise RobotLoadError(
                f"URDF {path}: joint {name!r} mimics joint {mimic.get('joint')!r}; mimic joints "
                f"are not supported: lock it (lock_joints = [{name!r}]) or remove the <mimic>"
            )


def missing_meshes(path: str | os.PathLike, package_dirs: Sequence[str | os.PathLike] = ()) -> list[str]:
    """The visual meshes of URDF ``path`` that cannot be found, each with where it was looked for."""
    root = _urdf_root(Path(path))
    out = []
    for vis in root.iter("visual"):
        for mesh in vis.iter("mesh"):
            fn = mesh.get("filename")
            if fn:
                found, why = resolve_mesh(fn, path, package_dirs)
                if found is None:
                    out.append(f"{fn}: {why}")
    return sorted(set(out))


def _drop_mesh(xml: str, filename: str) -> str:
    """The URDF text without the visuals whose mesh is ``filename``."""
    root = ET.fromstring(xml)
    for link in root.iter("link"):
        for vis in list(link.findall("visual")):
            if any(m.get("filename") == filename for m in vis.iter("mesh")):
                link.remove(vis)
    return ET.tostring(root, encoding="unicode")


def _visual_urdf(path: Path, package_dirs: Sequence[str | os.PathLike]) -> tuple[str, list[str]]:
    """The URDF text with every visual mesh as an absolute path, visuals whose mesh is missing
    removed; and the list of those missing meshes."""
    root = _urdf_root(path)
    missing = []
    for link in root.iter("link"):
        for vis in list(link.findall("visual")):
            for mesh in vis.iter("mesh"):
                fn = mesh.get("filename")
                if not fn:
                    continue
                found, why = resolve_mesh(fn, path, package_dirs)
                if found is None:
                    missing.append(f"{fn}: {why}")
                    link.remove(vis)
                else:
                    mesh.set("filename", str(found))
        for col in list(link.findall("collision")):
            link.remove(col)
    return ET.tostring(root, encoding="unicode"), sorted(set(missing))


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
        return (
            (m1 + m2) * l1**2 + m2 * l2**2 + self.J1,
            m2 * l1 * l2,
            n3,
            n3 + self.J2,
            (m1 + m2) * self.g * l1,
            m2 * self.g * l2,
        )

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
    """One Pinocchio model of a fixed-base arm and the dynamics calls ftsmc needs.

    Joint coordinates: every joint has one degree of freedom (revolute, continuous or
    prismatic), and ftsmc's state, initial conditions, references and errors are the ``nv``
    joint angles [rad] (or positions [m]). Pinocchio represents a continuous joint by
    ``(cos θ, sin θ)`` (``nq > nv``); :meth:`configuration` maps angles to its configuration,
    the same as ``pinocchio.integrate(model, neutral, θ)`` for these joints, and every
    dynamics call here takes angles. Angles of continuous joints are not wrapped: a joint
    that turned twice reads 4π.

    Args:
        model: the ``pinocchio.Model``.
        name: a label.
        source: how the model was built (kept so it can be rebuilt, e.g. with meshes).
        end_effector: the frame at which a payload is attached (default: the child link of
            the last joint).

    Attributes:
        model: the ``pinocchio.Model``.
        data: its ``pinocchio.Data`` (not shared between threads).

    Raises:
        RobotLoadError: a joint with more than one degree of freedom (a floating base, a
            spherical or planar joint), naming it.
    """

    def __init__(
        self,
        model: pin.Model,
        name: str = "robot",
        source: dict[str, Any] | None = None,
        end_effector: str | None = None,
    ) -> None:
        if not isinstance(model, pin.Model):
            raise _v.ParameterTypeError("model", "a pinocchio.Model", model)
        if model.nv < 1:
            raise RobotLoadError(f"robot {name!r} has no actuated joint")
        vidx, qidx, cont = [], [], []
        for i in range(1, model.njoints):
            j = model.joints[i]
            if j.nv != 1 or j.nq not in (1, 2):
                raise RobotLoadError(
                    f"robot {name!r}: joint {model.names[i]!r} is a {j.shortname()} (nq = {j.nq}, "
                    f"nv = {j.nv}); ftsmc simulates fixed-base arms with one-degree-of-freedom "
                    "joints (revolute, continuous, prismatic) only"
                )
            vidx.append(j.idx_v)
            qidx.append(j.idx_q)
            cont.append(j.nq == 2)
            body = model.inertias[i]
            check_inertia(
                f"the body moved by joint {model.names[i]!r}", float(body.mass), body.inertia, f"robot {name!r}"
            )
        _check_mass_matrix(model, name)
        self.model = model
        self.data = model.createData()
        self.name = name
        self.source = dict(source or {})
        self._vidx = np.array(vidx, dtype=np.int64)
        self._qidx = np.array(qidx, dtype=np.int64)
        self._cont = np.array(cont, dtype=np.bool_)
        if end_effector is None:
            end_effector = default_end_effector(model)
        if not isinstance(end_effector, str) or not model.existFrame(end_effector):
            raise UnknownNameError("frame", end_effector, [f.name for f in model.frames])
        self.end_effector = end_effector
        self.end_effector_id = frame_id(model, end_effector)

    @property
    def nq(self) -> int:
        """Size of Pinocchio's configuration (``nv`` plus one per continuous joint)."""
        return self.model.nq

    @property
    def continuous_joints(self) -> list[str]:
        """Names of the continuous (unbounded revolute) joints."""
        return [self.model.names[int(i) + 1] for i in np.flatnonzero(self._cont)]

    def configuration(self, q: Any) -> np.ndarray:
        """Pinocchio's configuration (``nq``) at joint angles ``q`` [rad] (``nv``)."""
        q = self.check_q(q)
        if self.model.nq == self.model.nv:
            return q
        out = np.empty(self.model.nq)
        for k in range(self._vidx.shape[0]):
            th = q[self._vidx[k]]
            if self._cont[k]:
                out[self._qidx[k]] = math.cos(th)
                out[self._qidx[k] + 1] = math.sin(th)
            else:
                out[self._qidx[k]] = th
        return out

    def limits(self) -> dict[str, list[float | None]]:
        """The URDF's limits per joint: ``effort`` [N·m], ``velocity`` [rad/s], ``lower`` / ``upper``
        [rad]; ``None`` where the description gives none (continuous joints have no position limits;
        a zero effort or velocity limit means none)."""
        m = self.model

        def pos(k: int, arr) -> float | None:
            if self._cont[k]:
                return None
            lo, hi = float(m.lowerPositionLimit[self._qidx[k]]), float(m.upperPositionLimit[self._qidx[k]])
            if not (np.isfinite(lo) and np.isfinite(hi)) or lo >= hi or max(abs(lo), abs(hi)) > 1e10:
                return None
            return float(arr[self._qidx[k]])

        def pos_or_none(v: float) -> float | None:
            return float(v) if np.isfinite(v) and 0 < v < 1e10 else None

        ks = range(self.nv)
        return {
            "effort": [pos_or_none(m.effortLimit[self._vidx[k]]) for k in ks],
            "velocity": [pos_or_none(m.velocityLimit[self._vidx[k]]) for k in ks],
            "lower": [pos(k, m.lowerPositionLimit) for k in ks],
            "upper": [pos(k, m.upperPositionLimit) for k in ks],
        }

    def angles(self, config: Any) -> np.ndarray:
        """Joint angles [rad] (``nv``) of a Pinocchio configuration (``nq``), in (−π, π] for continuous joints."""
        c = _v.vector("config", config, self.model.nq, "configuration entries")
        return pin.difference(self.model, pin.neutral(self.model), c)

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
        M = pin.crba(self.model, self.data, self.configuration(q))
        return np.triu(M) + np.triu(M, 1).T

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``C(q, q̇) q̇ + G(q)`` [N·m] (``pinocchio.nonLinearEffects``)."""
        return pin.nonLinearEffects(self.model, self.data, self.configuration(q), self.check_q(v, "v")).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``G(q)`` [N·m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, self.configuration(q)).copy()

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``q̈ = M⁻¹ (τ − C q̇ − G)`` [rad/s²] (``pinocchio.aba``)."""
        return pin.aba(
            self.model,
            self.data,
            self.configuration(q),
            self.check_q(v, "v"),
            self.check_q(tau, "tau"),
            pin.Convention.WORLD,
        ).copy()

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``τ = M q̈ + C q̇ + G`` [N·m] (``pinocchio.rnea``)."""
        return pin.rnea(self.model, self.data, self.configuration(q), self.check_q(v, "v"), self.check_q(a, "a")).copy()

    def neutral(self) -> np.ndarray:
        """The neutral joint angles [rad] (zeros)."""
        return pin.neutral(self.model) if self.model.nq == self.model.nv else np.zeros(self.model.nv)

    # -- uncertainty -------------------------------------------------------
    def total_mass(self) -> float:
        return float(sum(self.model.inertias[i].mass for i in range(1, self.model.njoints)))

    def perturbed(
        self, mass_scale: float | Sequence[float] = 1.0, payload: float = 0.0, name: str | None = None
    ) -> "Robot":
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
            frame = model.frames[self.end_effector_id]
            lever = frame.placement.translation.copy()
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + pin.Inertia(
                payload, lever, np.zeros((3, 3))
            )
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
        """The visual ``pinocchio.GeometryModel`` (meshes resolved); see :meth:`visuals`."""
        return self.visuals()[0]

    def visuals(self) -> tuple[pin.GeometryModel, list[str]]:
        """``(visual GeometryModel, missing meshes)``: the meshes found (``package://`` resolved as
        :func:`find_package` does), and each mesh that is not, with where it was looked for.
        Visuals whose mesh is missing are left out; simulation never needs meshes."""
        src = self.source
        urdf = src.get("urdf")
        if not urdf:
            raise RobotLoadError(f"robot {self.name!r} was not built from a URDF; it has no visuals")
        xml, missing = _visual_urdf(Path(urdf), [str(d) for d in src.get("package_dirs", [])])
        full = pin.buildModelFromUrdf(urdf)
        while True:  # a mesh assimp cannot read is left out like a missing one, named with its reason
            try:
                geom = pin.buildGeomFromUrdfString(full, xml, pin.GeometryType.VISUAL)
                break
            except ValueError as exc:
                bad = re.search(r"Could not load resource (\S+)", str(exc))
                if bad is None or bad.group(1) not in xml:
                    raise RobotLoadError(
                        f"{urdf}: its visual meshes cannot be loaded: {str(exc).strip().splitlines()[-1]}"
                    ) from None
                why = [ln for ln in str(exc).splitlines() if ln.strip() and "Hint" not in ln][-1].strip()
                missing.append(f"{bad.group(1)}: unreadable ({why})")
                xml = _drop_mesh(xml, bad.group(1))
        locked = _locked_dict(src.get("locked_joints", {}))
        if locked:
            _, geom = pin.buildReducedModel(
                full, geom, [full.getJointId(j) for j in locked], _reference_config(full, locked)
            )
        return geom, missing


def _check_mass_matrix(model: pin.Model, name: str) -> None:
    """Refuse a model whose joint-space inertia is singular at the neutral configuration (a joint
    that moves no mass: massless or inertia-less links beyond it, or an axis through a point mass)."""
    data = model.createData()
    M = pin.crba(model, data, pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T
    ev = np.linalg.eigvalsh(M)
    if not np.all(np.isfinite(ev)) or ev[0] <= 1e-12 * max(ev[-1], 1e-300):
        cond = ev[-1] / ev[0] if ev[0] > 0 else math.inf
        d = np.diag(M)
        idle = [
            model.names[i]
            for i in range(1, model.njoints)
            if d[model.joints[i].idx_v] <= 1e-12 * max(float(np.max(d)), 1e-300)
        ]
        which = (
            f"joint(s) {', '.join(map(repr, idle))} move no mass (every link beyond is massless or "
            "inertia-less, or the axis passes through a point mass)"
            if idle
            else "some joint moves no independent mass"
        )
        raise RobotLoadError(
            f"robot {name!r}: the mass matrix is singular at the neutral configuration "
            f"(condition number {cond:.3g}): {which}; the dynamics are undefined"
        )


#: keys of a robot's sidecar file ``NAME.toml`` beside ``NAME.urdf``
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
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise RobotLoadError(f"malformed robot extras {path}: {exc}") from None
    for key, value in data.items():
        if key not in SIDECAR_KEYS:
            raise RobotLoadError(f"{path}: unknown key {key!r}; valid keys: {', '.join(sorted(SIDECAR_KEYS))}")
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


#: which of several frames of one name a frame name means: a link first (ROS files often give a
#: fixed joint and its child link one name), then a fixed joint, an operational frame, a joint
_FRAME_PREFERENCE = ("BODY", "FIXED_JOINT", "OP_FRAME", "JOINT", "SENSOR")


def frame_id(model: pin.Model, name: str) -> int:
    """The id of the frame called ``name``, resolved by frame type where several frames share the
    name (:data:`_FRAME_PREFERENCE`); Pinocchio's ``getFrameId`` refuses such a name."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if not ids:
        raise UnknownNameError("frame", name, [f.name for f in model.frames])
    rank = {k: r for r, k in enumerate(_FRAME_PREFERENCE)}
    return min(ids, key=lambda i: (rank.get(str(model.frames[i].type).rsplit(".", 1)[-1], len(rank)), i))


def default_end_effector(model: pin.Model) -> str:
    """The frame of the last joint's child link (the body frame that joint carries first),
    where a payload sits by default; sensor frames (cameras, tool flanges added below it) are
    never chosen."""
    last = model.njoints - 1
    for f in model.frames:
        if f.parentJoint == last and f.type == pin.FrameType.BODY:
            return f.name
    return model.names[last]


def _locked_dict(lock_joints: Any) -> dict[str, float]:
    """``lock_joints`` as {joint: locked angle [rad]}: a list of names (locked at 0) or a mapping."""
    if lock_joints is None:
        return {}
    if isinstance(lock_joints, dict):
        out = {}
        for k, v in lock_joints.items():
            if not isinstance(k, str):
                raise _v.ParameterTypeError("lock_joints", "joint names", k)
            out[k] = _v.real(f"lock_joints[{k!r}]", v)
        return out
    if isinstance(lock_joints, (str, bytes)) or not isinstance(lock_joints, (list, tuple)):
        raise _v.ParameterTypeError("lock_joints", "a list of joint names or a table {joint = angle}", lock_joints)
    for k in lock_joints:
        if not isinstance(k, str):
            raise _v.ParameterTypeError("lock_joints", "joint names", k)
    return {k: 0.0 for k in lock_joints}


def _reference_config(model: pin.Model, locked: dict[str, float]) -> np.ndarray:
    """The neutral configuration with each locked joint at its angle (continuous: cos, sin)."""
    q = pin.neutral(model)
    for name, angle in locked.items():
        j = model.joints[model.getJointId(name)]
        if j.nq == 2 and j.nv == 1:
            q[j.idx_q : j.idx_q + 2] = [math.cos(angle), math.sin(angle)]
        elif j.nq == 1:
            q[j.idx_q] = angle
        else:
            raise RobotLoadError(
                f"joint {name!r} has {j.nq} configuration entries; only one-degree-of-freedom "
                "joints can be locked at an angle"
            )
    return q


def _build_from_urdf(
    urdf: Path,
    package_dirs: Sequence[Path],
    lock_joints: Any,
    name: str,
    end_effector: str | None,
    nominal: bool = False,
) -> Robot:
    extras = read_sidecar(urdf)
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
    sidecar = Path(urdf).with_suffix(".toml")
    if "armature" in extras:
        if len(extras["armature"]) != model.nv:
            raise RobotLoadError(f"{sidecar}: armature has {len(extras['armature'])} values for {model.nv} joints")
        model.armature[:] = np.asarray(extras["armature"], dtype=float)
    if "gravity" in extras:
        model.gravity.linear[:] = [0.0, 0.0, -float(extras["gravity"])]
    masses = extras.get("nominal_masses") if nominal else None
    if masses is not None:
        if len(masses) != model.njoints - 1:
            raise RobotLoadError(f"{sidecar}: nominal_masses has {len(masses)} values for {model.njoints - 1} bodies")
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
    """Load an arm by name (example-robot-data's, or ``"two_link"``, the paper's) or URDF path.

    A description may carry a sidecar ``NAME.toml`` beside ``NAME.urdf`` with what URDF cannot
    hold (:data:`SIDECAR_KEYS`: armature, gravity, payload frame, joints to lock, and the masses a
    controller believes); the paper's arm is such a folder, ``robots/two_link/``.

    Args:
        name_or_urdf_path: one of :func:`robot_names` or a path to a ``.urdf`` file.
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
        RobotLoadError: a missing or malformed URDF or sidecar, a floating/planar/mimic joint, an
            impossible inertia.
    """
    if not isinstance(name_or_urdf_path, (str, os.PathLike)):
        raise _v.ParameterTypeError("name_or_urdf_path", "a robot name or a path to a .urdf file", name_or_urdf_path)
    key = os.fspath(name_or_urdf_path)
    dirs = [Path(d) for d in package_dirs]
    if key == TWO_LINK:
        folder = _two_link_dir()
        return _build_from_urdf(folder / "two_link.urdf", dirs + [folder], lock_joints, TWO_LINK, end_effector, nominal)
    if key in _ERD_ROBOTS:
        rel, locked, ee = _ERD_ROBOTS[key]
        share = _erd_share()
        urdf = share / "example-robot-data" / "robots" / rel
        return _build_from_urdf(
            urdf, dirs + [share], locked if lock_joints is None else lock_joints, key, end_effector or ee, nominal
        )
    path = Path(key)
    if path.suffix.lower() != ".urdf" and not path.exists():
        raise UnknownNameError("robot", key, robot_names() + ["<path to a .urdf file>"])
    if not path.is_file():
        raise RobotLoadError(f"URDF file not found: {path}")
    path = path.resolve()
    return _build_from_urdf(path, [d.resolve() for d in dirs], lock_joints, path.stem, end_effector, nominal)


def paper_two_link(nominal: bool = False) -> Robot:
    """The paper's two-link arm (62)–(63): ``load_robot("two_link", nominal=nominal)``.

    Args:
        nominal: ``False`` for the true masses ``m1 = 0.5, m2 = 1.5 kg`` (the plant),
            ``True`` for the nominal ``m10 = 0.4, m20 = 1.2 kg`` the controller believes.

    Returns:
        a :class:`Robot` with armature ``J1 = J2 = 5 kg·m²`` and ``g = 9.8 m/s²``.
    """
    return load_robot(TWO_LINK, nominal=nominal)


def robot_from_source(source: dict[str, Any]) -> Robot:
    """Rebuild a robot's kinematics from :attr:`Robot.source` (as stored in a result file)."""
    if not isinstance(source, dict):
        raise RobotLoadError(f"cannot rebuild a robot from {source!r}")
    kind = source.get("kind")
    nominal = bool(source.get("nominal", False))
    if kind == "two_link":  # files written before the two-link arm became a robot folder
        return paper_two_link(nominal=nominal)
    if kind == "urdf" and source.get("urdf"):
        name = source.get("name", "")
        locked = source.get("locked_joints")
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


def two_link_parameters(nominal: bool = False) -> TwoLinkParameters:
    """The closed-form parameters of :func:`paper_two_link` (true or nominal masses)."""
    extras = read_sidecar(_two_link_dir() / "two_link.urdf")
    closed = extras["closed_form"]
    m1, m2 = extras["nominal_masses"] if nominal else closed["true_masses"]
    (l1, l2), (J1, J2) = closed["lengths"], extras["armature"]
    return TwoLinkParameters(m1, m2, l1, l2, J1, J2, extras["gravity"])


__all__ = [
    "Robot",
    "SIDECAR_KEYS",
    "TwoLinkParameters",
    "check_inertia",
    "check_urdf",
    "read_sidecar",
    "default_end_effector",
    "find_package",
    "frame_id",
    "load_robot",
    "missing_meshes",
    "paper_two_link",
    "resolve_mesh",
    "robot_from_source",
    "robot_names",
    "two_link_parameters",
]
