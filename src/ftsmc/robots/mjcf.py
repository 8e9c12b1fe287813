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


def pair_joints(
    names: list[str],
    kinds: list[str],
    mj_names: list[str],
    mj_kinds: list[str],
    path: Path,
    locked: dict[str, float] | None = None,
    by_order: bool = False,
) -> tuple[dict[str, int], str]:
    """Each moving robot joint's MJCF joint index, and how they were paired: ``"name"`` (exactly, or where exactly
    one MJCF joint's name ends with the robot's or the other way round) or, with ``by_order`` and where no joint
    pairs by name, ``"order"`` (where the two have as many joints). A robot joint paired with
    no MJCF joint, or with several, a pairing of some joints by name and not the rest, and a hinge where the
    robot has a prismatic joint (or a slide where it has a revolute one) are errors naming them."""
    locked = locked or {}
    moving = [n for n in names if n not in locked]
    out: dict[str, int] = {}
    unpaired, taken = [], set()
    for n in moving:
        exact = [k for k, m in enumerate(mj_names) if m == n]
        suffix = [k for k, m in enumerate(mj_names) if m and (n.endswith(m) or m.endswith(n))]
        pick = exact or suffix
        if len(pick) > 1:
            raise RobotLoadError(
                f"{path}: the robot's joint {n!r} matches {len(pick)} joints of the MJCF by name "
                f"({', '.join(mj_names[k] for k in pick)}); name them as the URDF's joints"
            )
        if not pick or pick[0] in taken:
            unpaired.append(n)
            continue
        out[n] = pick[0]
        taken.add(pick[0])
    how = "name"
    if unpaired and not out and by_order:
        if len(mj_names) != len(moving):
            raise RobotLoadError(
                f"{path}: its {len(mj_names)} joints ({', '.join(mj_names) or 'none'}) cannot stand for the robot's "
                f"{len(moving)} ({', '.join(moving)}): no joint pairs by name, and there are "
                + ("fewer" if len(mj_names) < len(moving) else "more")
                + " of them (joints pair by order only where the counts are equal)"
            )
        out, how = {n: k for k, n in enumerate(moving)}, "order"
    elif unpaired:
        raise RobotLoadError(
            f"{path}: the robot's joint {unpaired[0]!r} pairs with no joint of the MJCF by name "
            + (f"(and {len(unpaired) - 1} more) " if len(unpaired) > 1 else "")
            + f"while {len(out)} others do; its joints: {', '.join(mj_names) or 'none'} (name them as the URDF's, or "
            "one name ending with the other)"
        )
    for n, k in out.items():
        want = kinds[names.index(n)]
        if mj_kinds[k] != want:
            robot_kind = "revolute" if want == "hinge" else "prismatic"
            raise RobotLoadError(
                f"{path}: joint {mj_names[k]!r} is a {mj_kinds[k]} joint where the robot's {n!r} is {robot_kind}"
                + (" (paired by order)" if how == "order" else "")
                + "; give an MJCF of the same arm"
            )
    return out, how


def joint_kinds(model) -> list[str]:
    """``"slide"`` or ``"hinge"`` for each joint of a Pinocchio model (its prismatic and revolute joints)."""
    return ["slide" if "Prismatic" in model.joints[i].shortname() else "hinge" for i in range(1, model.njoints)]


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
    types = {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide"}
    mj_kinds = [types.get(int(m.jnt_type[j]), "ball or free") for j in range(m.njnt)]
    pairs, _ = pair_joints(names, kinds, mj_names, mj_kinds, path, locked)
    out: dict[str, dict[str, float]] = {"armature": {}, "damping": {}, "friction": {}}
    for n, j in pairs.items():
        dof = int(m.jnt_dofadr[j])
        for field, arr in (("armature", m.dof_armature), ("damping", m.dof_damping), ("friction", m.dof_frictionloss)):
            value = float(arr[dof])
            if not (0.0 <= value < 1e6):
                raise RobotLoadError(f"{path}: joint {mj_names[j]!r} has {field} {value:g}; it must lie in [0, 1e6)")
            out[field][n] = value
    return out


__all__ = ["joint_kinds", "mjcf_joint_dynamics", "pair_joints"]
