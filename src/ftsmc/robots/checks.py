r"""What a URDF must satisfy before Pinocchio loads it (inertias, the bodies urdfdom merges, frames,
joints), the meshes it names, and the mass matrix of a loaded model.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from ..errors import RobotLoadError
from .packages import resolve_mesh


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
#: the farthest a joint or a centre of mass may lie from its parent frame [m]
MAX_OFFSET = 1e3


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
    xyz = np.array(out[0])
    if np.max(np.abs(xyz)) > MAX_OFFSET:
        raise RobotLoadError(
            f"URDF {path}: {where} has origin xyz = {el.get('xyz')!r} m; a manipulator's joint or "
            f"centre of mass lies within {MAX_OFFSET:g} m of its parent frame (a unit error? URDF lengths are in m)"
        )
    return _rpy(*out[1]), xyz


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
        _origin(path, f"joint {name!r}", j.find("origin"))
        dyn = j.find("dynamics")
        for attr in ("damping", "friction"):
            if (
                dyn is not None and dyn.get(attr) is not None
            ):  # urdfdom refuses the whole file in its own words ("not a valid URDF")
                v = _number(path, f"joint {name!r} <dynamics>", attr, dyn.get(attr))
                if not 0 <= v < 1e6:
                    raise RobotLoadError(
                        f'URDF {path}: joint {name!r} has <dynamics {attr}="{dyn.get(attr)}"/>; it must lie in [0, 1e6)'
                    )
        axis = j.find("axis")
        if jtype in ("revolute", "continuous", "prismatic") and axis is not None:
            xyz = (axis.get("xyz") or "1 0 0").split()  # type: ignore[assignment]
            vec = [_number(path, f"joint {name!r}", "axis xyz", x) for x in xyz]
            if len(vec) != 3 or math.sqrt(sum(v * v for v in vec)) == 0.0:
                raise RobotLoadError(
                    f"URDF {path}: joint {name!r} has axis xyz = {axis.get('xyz')!r}; a joint "
                    "needs a non-zero axis of three numbers"
                )
        limit = j.find("limit")
        if jtype in ("revolute", "prismatic") and limit is not None and limit.get("lower") and limit.get("upper"):
            lo = _number(path, f"joint {name!r}", "limit lower", limit.get("lower"))
            hi = _number(path, f"joint {name!r}", "limit upper", limit.get("upper"))
            if lo > hi:  # taken as unlimited before (issue 38, 17)
                raise RobotLoadError(
                    f"URDF {path}: joint {name!r} has limit lower = {lo:g} > upper = {hi:g}; a joint's range "
                    "needs lower <= upper [rad or m]"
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


__all__ = ["MAX_LINK_INERTIA", "MAX_LINK_MASS", "MAX_OFFSET", "check_inertia", "check_urdf", "missing_meshes"]
