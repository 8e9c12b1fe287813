r"""The joint dynamics an MJCF file holds for an arm described by a URDF: each joint's ``armature``
[kg·m²], ``damping`` [N·m·s/rad] and ``frictionloss`` [N·m] (its ``<default>`` classes resolved by
MuJoCo's own compiler), read when a sidecar or arm file names the MJCF (``mjcf = "arm.xml"``).

Joints are paired by name only: exactly, or where exactly one MJCF joint's name ends with the robot's
joint's name or the other way round (``joint1`` ↔ ``panda_joint1``); a robot joint with no such partner,
or whose partner is a hinge where the robot has a prismatic joint (or a slide where it has a revolute
one), is an error naming both. An MJCF joint the robot does not have (a gripper's) is not read.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import FtsmcError, RobotLoadError


def _pair(names: list[str], mj_names: list[str], path: Path, locked: dict[str, float]) -> dict[str, int]:
    """Each moving robot joint's MJCF joint index, by name (exact, else one unique suffix match)."""
    out: dict[str, int] = {}
    for n in names:
        if n in locked:
            continue
        exact = [k for k, m in enumerate(mj_names) if m == n]
        suffix = [k for k, m in enumerate(mj_names) if m and (n.endswith(m) or m.endswith(n))]
        pick = exact or suffix
        if len(pick) != 1:
            what = "no joint" if not pick else f"{len(pick)} joints ({', '.join(mj_names[k] for k in pick)})"
            raise RobotLoadError(
                f"{path}: the robot's joint {n!r} matches {what} of the MJCF by name; its joints: "
                f"{', '.join(mj_names) or 'none'} (name them as the URDF's, or one name ending with the other)"
            )
        out[n] = pick[0]
    return out


def mjcf_joint_dynamics(
    path: Path, names: list[str], kinds: list[str], locked: dict[str, float]
) -> dict[str, dict[str, float]]:
    """``{"armature": {joint: value}, "damping": {…}, "friction": {…}}`` of the MJCF at ``path`` for the
    robot's joints ``names`` (``kinds``: ``"hinge"`` or ``"slide"`` each), locked joints left out; the
    MJCF's ``frictionloss`` is the robot's Coulomb ``friction``."""
    try:
        import mujoco
    except ImportError as exc:
        raise FtsmcError(
            f"reading the joint dynamics of {path} needs the mujoco package ({exc}); install it with "
            "pip install 'ftsmc[mujoco]'"
        ) from None
    if not path.is_file():
        raise RobotLoadError(f"the MJCF {path} is not found")
    try:
        m = mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:  # MuJoCo's own parse or compile error, its first line
        raise RobotLoadError(f"MuJoCo cannot read {path}: {str(exc).strip().splitlines()[0]}") from None
    mj_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or "" for j in range(m.njnt)]
    pairs = _pair(names, mj_names, path, locked)
    out: dict[str, dict[str, float]] = {"armature": {}, "damping": {}, "friction": {}}
    for n, j in pairs.items():
        jtype = int(m.jnt_type[j])
        kind = {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide"}.get(jtype)
        want = kinds[names.index(n)]
        if kind != want:
            robot_kind = "revolute" if want == "hinge" else "prismatic"
            raise RobotLoadError(
                f"{path}: joint {mj_names[j]!r} is a {kind or 'ball or free'} joint where the robot's {n!r} is "
                f"{robot_kind}; give an MJCF of the same arm"
            )
        dof = int(m.jnt_dofadr[j])
        for field, arr in (("armature", m.dof_armature), ("damping", m.dof_damping), ("friction", m.dof_frictionloss)):
            value = float(arr[dof])
            if not (0.0 <= value < 1e6):
                raise RobotLoadError(f"{path}: joint {mj_names[j]!r} has {field} {value:g}; it must lie in [0, 1e6)")
            out[field][n] = value
    return out


__all__ = ["mjcf_joint_dynamics"]
