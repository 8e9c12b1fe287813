r"""Where descriptions are: example-robot-data's robots by name, the paper's two-link arm, and ROS-style
``package://`` lookup (``package_dirs``, ``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH``, the URDF's folders).
"""

from __future__ import annotations

import importlib.metadata
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Sequence

from ..errors import RobotLoadError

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


#: a named robot with this suffix is its description as ftsmc simulated it before it read joint dynamics
BARE = "_bare"


def _motor_robots() -> list[str]:
    """The named robots for which ftsmc ships a motors file (``robots/motors/NAME.toml``)."""
    folder = _robots_dir() / "motors"
    return sorted(n for n in _ERD_ROBOTS if (folder / f"{n}.toml").is_file())


def robot_names() -> list[str]:
    """Names accepted by :func:`load_robot` (besides URDF paths): example-robot-data's, the paper's
    two-link arm, and ``NAME_bare`` for each robot that carries ftsmc's motors file."""
    return sorted([*_ERD_ROBOTS, TWO_LINK, *(n + BARE for n in _motor_robots())])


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


def _robots_dir() -> Path:
    """ftsmc's ``robots/`` folder: in a wheel (``ftsmc/_robots``) or in the source tree."""
    here = Path(__file__).resolve().parents[1]  # the ftsmc package
    for cand in (here / "_robots", here.parents[1] / "robots"):
        if (cand / "two_link" / "two_link.urdf").is_file():
            return cand
    raise RobotLoadError("the paper's two-link arm (robots/two_link/two_link.urdf) is missing from this installation")


def _two_link_dir() -> Path:
    """``robots/two_link`` in a wheel (``ftsmc/_robots``) or in the source tree."""
    return _robots_dir() / "two_link"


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


__all__ = ["BARE", "MAX_CRAWL", "TWO_LINK", "find_package", "resolve_mesh", "robot_names"]
