r"""MuJoCo as the plant: the same runs as ftsmc's compiled loop, stepped by ``mujoco.mj_step``.

The MuJoCo model is built one of two ways:

- **from ftsmc's own robot** (the default): each Pinocchio joint becomes a MuJoCo body at the joint's
  placement carrying the joint's body inertia (a URDF's fixed links already merged into it), a hinge or
  slide about the joint's axis, its rotor inertia as ``armature`` and its viscous damping (the
  description's plus the run's ``friction.viscous``) as ``damping``; gravity as the model's. Both
  engines therefore hold the same plant by construction — after locked joints, a sidecar or arm file,
  and the scenario's model error (``mass_scale``, ``payload``, ``armature_scale`` …) — which a second
  parse of the URDF would not. Meshes are never needed.
- **from a user's MJCF** (``mujoco = {mjcf = "…/panda.xml"}``, e.g. a MuJoCo Menagerie model): its own
  bodies, armature, damping and frictionloss are the plant; its joints are matched to the robot's by
  name (exactly, or one name ending with the other: ``joint1`` ↔ ``panda_joint1``), else by order; an
  MJCF joint the robot does not have is locked at its reference pose (its joint removed); its actuators
  (position servos) are replaced by one torque motor per joint, each keeping its servo's force range.

The law enters MuJoCo's loop as it enters ftsmc's, because it is ftsmc's loop: the compiled loop
(:mod:`ftsmc._compiled`) runs everything but the plant's step — the law (a compiled kernel at its native
address, a Python law through its callback), sensing, delay, noise, the motors, torque limits, logging,
divergence — and calls ``mj_step`` (MuJoCo's C API, at the address the mujoco package's libmujoco gives
it) in place of its own RK4 over Pinocchio's ABA. Continuous (``control_period`` unset): the law in each
of the stages MuJoCo's RK4 calls ``mjcb_control`` at (the stage's time and state), its states ``x_c``
integrated by MuJoCo beside the joints as the activations of "integrator" actuators (``ȧct = ctrl``, no
force); sampled: the torque (or the motors' response to it) held over the control period and ``x_c``
advanced by forward Euler at its end, as on ftsmc's plant. The disturbance (at the steps' starts and
midpoints, as ftsmc's loop samples it) and the smoothed Coulomb friction enter each stage as generalised
forces (``qfrc_applied``), or the description's friction as MuJoCo's own ``frictionloss`` (``frictionloss
= true``: a soft constraint, not the same model; compared separately); the viscous damping is MuJoCo's
joint ``damping``. Contacts are off unless ``contacts = true``. MuJoCo's control callback is
process-global: ftsmc sets it for the duration of a run and restores it, and one thread's step never
calls another's law (the loop's threads each step their own ``mjData``). A step MuJoCo finds unstable (a
non-finite or huge acceleration or control, which MuJoCo would reset or zero) ends the run as diverged.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pinocchio as pin

from .. import _compiled
from ..errors import FtsmcError, ParameterError, RobotLoadError
from ..options import register_engine
from ..robots.mjcf import joint_kinds, pair_joints
from .engine import Batch, Friction, Logged, engine_table

#: MuJoCo's integrators by the names a run gives them
INTEGRATORS = ("rk4", "implicitfast", "implicit", "euler")
#: the keys of ``RunOptions.mujoco``
KEYS = {
    "integrator": f"one of {', '.join(INTEGRATORS)} (default rk4)",
    "mjcf": "an MJCF file to use as the plant in place of the robot's own model",
    "frictionloss": "true: the description's Coulomb friction as MuJoCo's frictionloss (default false)",
    "contacts": "true: MuJoCo's contacts on (default false)",
}


def check_options(table: Any) -> dict[str, Any]:
    """``RunOptions.mujoco`` checked: a table of :data:`KEYS`."""
    out: dict[str, Any] = {}
    for key, value in engine_table(MujocoEngine.name, table, KEYS):
        if key == "integrator":
            if value not in INTEGRATORS:
                raise ParameterError("mujoco.integrator", f"be one of {', '.join(INTEGRATORS)}", value)
        elif key == "mjcf":
            if not isinstance(value, str) or not value.lower().endswith(".xml") or not Path(value).is_file():
                raise ParameterError("mujoco.mjcf", "be the path of an existing MJCF file (.xml)", value)
            value = str(Path(value).resolve())
        elif not isinstance(value, bool):
            raise ParameterError(f"mujoco.{key}", "be true or false", value)
        out[key] = value
    return out


#: the rotational inertia [kg·m²] per axis MuJoCo's body gets where ftsmc's has (nearly) none, e.g. the paper's
#: point masses: MuJoCo refuses inertias without positive eigenvalues
POINT_INERTIA = 1e-12


def mujoco_module() -> Any:
    """The ``mujoco`` package, or a clear error naming the extra that installs it."""
    try:
        import mujoco
    except ImportError as exc:
        raise FtsmcError(
            f"the MuJoCo engine needs the mujoco package ({exc}); install it with pip install 'ftsmc[mujoco]'"
        ) from None
    major = int(str(mujoco.__version__).split(".")[0])
    if major < 4:
        raise FtsmcError(f"the MuJoCo engine needs MuJoCo 4.x; mujoco {mujoco.__version__} is installed")
    return mujoco


# -- the model -------------------------------------------------------------------------------------
def _axis(model: pin.Model, i: int) -> tuple[str, np.ndarray]:
    """``("hinge" | "slide", axis)`` of joint ``i`` in its own frame, from its motion subspace."""
    j = model.joints[i]
    jd = j.createData()
    j.calc(jd, pin.neutral(model)[j.idx_q : j.idx_q + j.nq])
    S = np.asarray(jd.S).reshape(6)
    lin, ang = S[:3], S[3:]
    if np.linalg.norm(ang) > 1e-12 and np.linalg.norm(lin) < 1e-12:
        return "hinge", ang / np.linalg.norm(ang)
    if np.linalg.norm(lin) > 1e-12 and np.linalg.norm(ang) < 1e-12:
        return "slide", lin / np.linalg.norm(lin)
    raise RobotLoadError(f"joint {model.names[i]!r} ({j.shortname()}) is neither a pure rotation nor a translation")


def _quat(R: np.ndarray) -> list[float]:
    q = pin.Quaternion(np.asarray(R))
    return [float(q.w), float(q.x), float(q.y), float(q.z)]


def spec_from_robot(plant: Any, viscous: np.ndarray, frictionloss: np.ndarray | None) -> Any:
    """An ``MjSpec`` holding ``plant`` (an ftsmc Robot): bodies, joints, armature, ``viscous`` damping per
    joint [N·m·s/rad] and ``frictionloss`` per joint [N·m] (or none)."""
    mujoco = mujoco_module()
    model = plant.model
    spec = mujoco.MjSpec()
    spec.modelname = "ftsmc"
    bodies = {0: spec.worldbody}
    arm = np.asarray(model.armature, dtype=float)
    for i in range(1, model.njoints):
        M = model.jointPlacements[i]
        inertia = model.inertias[i]
        body = bodies[model.parents[i]].add_body(
            name=f"body_{model.names[i]}", pos=M.translation.tolist(), quat=_quat(M.rotation)
        )
        I = np.asarray(inertia.inertia, dtype=float)
        if np.linalg.eigvalsh(I)[0] < POINT_INERTIA:  # MuJoCo refuses a singular inertia (a point mass)
            I = I + POINT_INERTIA * np.eye(3)
        body.mass = float(inertia.mass)
        body.ipos = np.asarray(inertia.lever).tolist()
        body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        body.explicitinertial = True
        kind, axis = _axis(model, i)
        k = model.joints[i].idx_v
        joint = body.add_joint(
            name=model.names[i],
            type=mujoco.mjtJoint.mjJNT_HINGE if kind == "hinge" else mujoco.mjtJoint.mjJNT_SLIDE,
            axis=axis.tolist(),
            armature=float(arm[k]),
            damping=float(viscous[k]),
        )
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        if frictionloss is not None:
            joint.frictionloss = float(frictionloss[k])
        bodies[i] = body
    spec.option.gravity = np.asarray(model.gravity.linear, dtype=float).tolist()
    return spec


@dataclass
class MjcfPlant:
    """A user's MJCF read as the plant of a robot (:func:`read_mjcf`).

    Attributes:
        spec: the ``MjSpec``: the arm's joints only (the rest locked: removed), no actuator, no constraint.
        matched: the MJCF joint of each of the robot's joints; pairing: ``"name"`` or ``"order"`` (said).
        locked: the MJCF's joints the robot does not have (a gripper's), held at their reference pose.
        torque_limit: per robot joint, the largest torque its actuator applies at the joint [N·m] (gear × force
            range, or gear × gain × control range for a motor), or ``None``; the loop clips there, and logs it.
        joint_dynamics: the plant's own joint dynamics as :meth:`ftsmc.Robot.joint_dynamics` gives them
            (the MJCF's armature, damping and frictionloss), each with its source.
        notes: what was left out and why (a gripper's actuators, tendons and equalities).
    """

    spec: Any
    matched: list[str]
    locked: list[str]
    pairing: str
    torque_limit: list[float | None]
    joint_dynamics: dict[str, Any]
    notes: list[str]


def _kind(mujoco: Any, jtype: int) -> str:
    return {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide"}.get(
        int(jtype), "ball or free"
    )


def mass_diagonal(mjcf: MjcfPlant, q: np.ndarray) -> np.ndarray:
    """The MJCF plant's joint inertias at ``q`` [rad] (the diagonal of MuJoCo's mass matrix, armature included),
    one per robot joint."""
    mujoco = mujoco_module()
    m = mjcf.spec.copy().compile()
    d = mujoco.MjData(m)
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in mjcf.matched]
    for k, j in enumerate(jid):
        d.qpos[m.jnt_qposadr[j]] = q[k]
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return np.array([M[m.jnt_dofadr[j], m.jnt_dofadr[j]] for j in jid])


def _drop_missing_visual_meshes(spec: Any, path: Path, notes: list[str]) -> None:
    """Mesh geoms whose file is missing (Menagerie's ``assets/*.obj`` not fetched): removed, with a note, where they
    are only for viewing (their body has an explicit ``<inertial>`` and the geom collides with nothing, or the run
    has no contacts: ftsmc's default); else an error naming the file as it was looked for."""
    mujoco = mujoco_module()
    base = Path(spec.modelfiledir or path.parent)
    meshdir = Path(spec.meshdir) if spec.meshdir else Path()
    missing = {}
    for mesh in spec.meshes:
        if not mesh.file:
            continue
        f = Path(mesh.file) if Path(mesh.file).is_absolute() else base / meshdir / mesh.file
        if not f.is_file():
            missing[mesh.name or Path(mesh.file).stem] = f
    if not missing:
        return
    for geom in list(spec.geoms):
        if geom.type != mujoco.mjtGeom.mjGEOM_MESH or geom.meshname not in missing:
            continue
        body = geom.parent
        if not getattr(body, "explicitinertial", False):
            raise RobotLoadError(
                f"{path}: mesh {missing[geom.meshname]} is not found, and body {body.name!r} takes its inertia from it "
                "(no <inertial>): fetch the mesh, or give the body an <inertial>"
            )
        spec.delete(geom)
    for mesh in list(spec.meshes):
        if (mesh.name or Path(mesh.file).stem) in missing:
            spec.delete(mesh)
    notes.append(
        f"{len(missing)} missing mesh file(s) (e.g. {next(iter(missing.values()))}) left out: only for viewing, their "
        "bodies' inertia is explicit"
    )


def _name(m: Any, obj: Any, i: int) -> str:
    """An MJCF element's name, or ``#i`` where it has none."""
    return mujoco_module().mj_id2name(m, obj, i) or f"#{i}"


def _check_physical(m0: Any, arm: set[int], mj_names: list[str], path: Path) -> None:
    """The arm's joints' own numbers (armature, damping, frictionloss: finite and >= 0), every body's mass and
    principal inertias (finite and >= 0), and some mass below each joint of the arm."""
    mujoco = mujoco_module()
    for k in arm:
        dof = int(m0.jnt_dofadr[k])
        for field, arr in (
            ("armature", m0.dof_armature),
            ("damping", m0.dof_damping),
            ("frictionloss", m0.dof_frictionloss),
        ):
            v = float(arr[dof])
            if not (math.isfinite(v) and v >= 0):
                raise RobotLoadError(f"{path}: joint {mj_names[k]!r} has {field} {v:g}; it must be finite and >= 0")
    for b in range(1, m0.nbody):
        mass, inertia = float(m0.body_mass[b]), np.asarray(m0.body_inertia[b], dtype=float)
        if not (math.isfinite(mass) and mass >= 0 and np.all(np.isfinite(inertia)) and np.all(inertia >= 0)):
            raise RobotLoadError(
                f"{path}: body {_name(m0, mujoco.mjtObj.mjOBJ_BODY, b)!r} has mass {mass:g} and inertia "
                f"{inertia.tolist()}; "
                "a body's mass and principal inertias must be finite and >= 0"
            )
    for k in arm:
        b = int(m0.jnt_bodyid[k])
        if not float(m0.body_subtreemass[b]) > 0:
            raise RobotLoadError(
                f"{path}: joint {mj_names[k]!r} moves body {_name(m0, mujoco.mjtObj.mjOBJ_BODY, b)!r}, which carries "
                "no mass (it and every body below it weigh 0 kg): not a physical arm"
            )


def _tendon_joints(m0: Any, t: int) -> set[int]:
    """The joints tendon ``t`` wraps."""
    mujoco = mujoco_module()
    adr, num = int(m0.tendon_adr[t]), int(m0.tendon_num[t])
    return {
        int(m0.wrap_objid[i]) for i in range(adr, adr + num) if int(m0.wrap_type[i]) == int(mujoco.mjtWrap.mjWRAP_JOINT)
    }


def _actuator_limits(
    m0: Any, arm: set[int], mj_names: list[str], matched: list[str], path: Path, notes: list[str]
) -> dict[str, float | None]:
    """Per matched joint, the largest torque its actuator applies at the joint [N·m] (gear × force range, or gear ×
    gain × control range for a motor), or ``None``; a locked joint's actuators left out (said in ``notes``)."""
    mujoco = mujoco_module()
    limits: dict[str, float | None] = {n: None for n in matched}
    driven: dict[str, str] = {}
    for a in range(m0.nu):
        aname = _name(m0, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
        trn, tid = int(m0.actuator_trntype[a]), int(m0.actuator_trnid[a, 0])
        if trn in (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT)):
            if tid not in arm:
                notes.append(f"actuator {aname!r} of locked joint {mj_names[tid]!r} left out")
                continue
        elif trn == int(mujoco.mjtTrn.mjTRN_TENDON) and not (_tendon_joints(m0, tid) & arm):
            notes.append(
                f"actuator {aname!r} on tendon {_name(m0, mujoco.mjtObj.mjOBJ_TENDON, tid)!r} of locked joints left out"
            )
            continue
        else:
            kind = str(mujoco.mjtTrn(trn)).rsplit("_", 1)[-1].lower()
            raise RobotLoadError(
                f"{path}: actuator {aname!r} drives the arm through a {kind} transmission; ftsmc replaces the MJCF's "
                "actuators by one torque motor per joint and cannot tell what this one applies: give joint actuators"
            )
        joint = mj_names[tid]
        if joint in driven:
            raise RobotLoadError(
                f"{path}: actuators {driven[joint]!r} and {aname!r} both drive joint {joint!r}; keep one"
            )
        driven[joint] = aname
        gear = float(m0.actuator_gear[a, 0])
        if gear == 0 or not math.isfinite(gear):
            raise RobotLoadError(f"{path}: actuator {aname!r} has gear {gear:g}; it must be finite and not 0")
        bounds: list[float] = []
        if bool(m0.actuator_forcelimited[a]):
            lo, hi = (float(x) for x in m0.actuator_forcerange[a])
            if not math.isclose(-lo, hi, rel_tol=1e-9, abs_tol=1e-12):
                raise RobotLoadError(
                    f"{path}: actuator {aname!r} has the asymmetric force range [{lo:g}, {hi:g}]; ftsmc's torque "
                    "limits are symmetric: give a symmetric one"
                )
            bounds.append(hi * abs(gear))
        motor = (
            int(m0.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
            and int(m0.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE)
            and int(m0.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
        )
        if motor and bool(m0.actuator_ctrllimited[a]):  # a motor's control is its force: its range bounds it too
            lo, hi = (float(x) * float(m0.actuator_gainprm[a, 0]) for x in m0.actuator_ctrlrange[a])
            bounds.append(min(abs(lo), abs(hi)) * abs(gear))
        limits[joint] = min(bounds) if bounds else None
    return limits


def _check_constraints(m0: Any, arm: set[int], path: Path, notes: list[str]) -> None:
    """Equalities and tendons: refused where they act on the arm's joints, else left out (said in ``notes``)."""
    mujoco = mujoco_module()
    for e in range(m0.neq):
        ename = _name(m0, mujoco.mjtObj.mjOBJ_EQUALITY, e)
        etype = int(m0.eq_type[e])
        o1, o2 = int(m0.eq_obj1id[e]), int(m0.eq_obj2id[e])
        if etype == int(mujoco.mjtEq.mjEQ_JOINT):
            involved = {o1} | ({o2} if o2 >= 0 else set())
        elif etype == int(mujoco.mjtEq.mjEQ_TENDON):
            involved = _tendon_joints(m0, o1) | (_tendon_joints(m0, o2) if o2 >= 0 else set())
        else:
            involved = arm  # a connect, weld, distance or flex constraint closes a chain: not an arm's
        if involved & arm:
            raise RobotLoadError(
                f"{path}: <equality> {ename!r} ({str(mujoco.mjtEq(etype)).rsplit('_', 1)[-1].lower()}) constrains the "
                "arm's joints; ftsmc's plants have none: remove it (or lock the joints it couples)"
            )
        notes.append(f"<equality> {ename!r} of locked joints left out")
    for t in range(m0.ntendon):
        if _tendon_joints(m0, t) & arm or int(m0.tendon_num[t]) and not _tendon_joints(m0, t):
            raise RobotLoadError(
                f"{path}: <tendon> {_name(m0, mujoco.mjtObj.mjOBJ_TENDON, t)!r} acts on the arm's joints; ftsmc's "
                "plants have none: remove it"
            )
        notes.append(f"<tendon> {_name(m0, mujoco.mjtObj.mjOBJ_TENDON, t)!r} of locked joints left out")


def read_mjcf(path: Path, robot: Any) -> MjcfPlant:
    """The user's MJCF as ``robot``'s plant (see the module docstring), every element it cannot hold refused by
    name: joints paired with the robot's by name (or, where none pairs by name, by order, and said:
    :func:`ftsmc.robots.mjcf.pair_joints`), a joint of another kind, an actuator on a tendon, site or body of the
    arm, an asymmetric force range, an equality or tendon that couples the arm's joints, a non-physical body
    (mass or inertia negative, not finite, or an arm's moving body of no mass) or joint (armature, damping,
    frictionloss negative or not finite)."""
    mujoco = mujoco_module()
    notes: list[str] = []
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo's own parse error, one line
        raise RobotLoadError(f"MuJoCo cannot read {path}: {str(exc).strip().splitlines()[0]}") from None
    _drop_missing_visual_meshes(spec, path, notes)
    try:
        m0 = spec.copy().compile()  # compiling fills a spec's defaults in: a copy is compiled, the spec kept
    except Exception as exc:  # MuJoCo's own compile error, one line
        raise RobotLoadError(f"MuJoCo cannot compile {path}: {str(exc).strip().splitlines()[0]}") from None
    mj_names = [_name(m0, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m0.njnt)]
    for j in range(m0.njnt):
        if _kind(mujoco, m0.jnt_type[j]) == "ball or free":
            raise RobotLoadError(
                f"{path}: joint {mj_names[j]!r} is a ball or free joint; ftsmc's arms have hinge and slide joints "
                "only (a fixed base)"
            )
    pairs, how = pair_joints(
        robot.joint_names, joint_kinds(robot.model), mj_names, [_kind(mujoco, t) for t in m0.jnt_type], path,
        by_order=True,
    )  # fmt: skip
    arm = {pairs[n] for n in robot.joint_names}
    matched = [mj_names[pairs[n]] for n in robot.joint_names]
    locked = [n for k, n in enumerate(mj_names) if k not in arm]
    _check_physical(m0, arm, mj_names, path)
    limits = _actuator_limits(m0, arm, mj_names, matched, path, notes)
    _check_constraints(m0, arm, path, notes)
    for act in list(spec.actuators):
        spec.delete(act)
    for eq in list(spec.equalities):
        spec.delete(eq)
    for tendon in list(spec.tendons):
        spec.delete(tendon)
    for j in list(spec.joints):
        if j.name in locked:
            spec.delete(j)
    dofs = [int(m0.jnt_dofadr[pairs[n]]) for n in robot.joint_names]
    src = {f: f"{path} <joint {f}>" for f in ("armature", "damping", "frictionloss")}
    dynamics = {
        "armature": [float(m0.dof_armature[d]) for d in dofs],
        "damping": [float(m0.dof_damping[d]) for d in dofs],
        "friction": [float(m0.dof_frictionloss[d]) for d in dofs],
        "friction_smoothing": [1.0] * len(dofs),  # MuJoCo's frictionloss is its soft constraint, not a tanh
        "sources": {"armature": src["armature"], "damping": src["damping"], "friction": src["frictionloss"]},
    }
    if how == "order":
        notes.insert(
            0,
            "joints paired by order (no joint pairs by name): "
            + ", ".join(f"{n} ↔ {m}" for n, m in zip(robot.joint_names, matched)),
        )
    return MjcfPlant(spec, matched, locked, how, [limits[n] for n in matched], dynamics, notes)


class JobModel:
    """The engine's per-job model: one compiled MuJoCo model for a job of ``robot`` (the plant-side robot; or the
    user's MJCF, ``mjcf``), the joints' addresses, the law's state actuators (the loop makes an ``mjData`` per
    thread)."""

    def __init__(
        self, robot: Any, options: Any, friction: Friction | None, n_states: int, mjcf: MjcfPlant | None = None
    ) -> None:
        mujoco = mujoco_module()
        self.mujoco = mujoco
        opts = dict(options.mujoco or {})
        nv = robot.nv
        viscous = np.zeros(nv) if friction is None else np.asarray(friction.viscous, dtype=float)
        self.coulomb = None if friction is None or not np.any(friction.coulomb) else np.asarray(friction.coulomb)
        self.smoothing = 1.0 if friction is None else float(friction.smoothing)
        self.coulomb2 = None if friction is None or friction.coulomb2 is None else np.asarray(friction.coulomb2)
        self.smoothing2 = None if friction is None or friction.smoothing2 is None else np.asarray(friction.smoothing2)
        self.source: dict[str, Any]
        force_ranges: list[list[float] | None] = [None] * nv
        if "mjcf" in opts:
            path = Path(opts["mjcf"])
            error = (robot.source.get("perturbation") or {}) if isinstance(robot.source, dict) else {}
            if error:  # the MJCF is the plant: a model error of ftsmc's robot would silently not act on it
                raise ParameterError(
                    "mujoco.mjcf",
                    "not be combined with model error of the plant (mass_scale, payload, armature, *_scale): the "
                    f"MJCF file is the plant; edit it instead ({path.name})",
                    error,
                )
            mjcf = read_mjcf(path, robot) if mjcf is None else mjcf  # read once where the run read it already
            if opts.get("contacts", False) and any("missing mesh" in n for n in mjcf.notes):
                raise RobotLoadError(
                    f"{path}: its mesh files are missing ({next(n for n in mjcf.notes if 'missing mesh' in n)}); a run "
                    "with contacts = true needs them to collide: fetch them"
                )
            spec, matched, locked = mjcf.spec, mjcf.matched, mjcf.locked
            force_ranges = [None if x is None else [-x, x] for x in mjcf.torque_limit]
            names = matched
            # the run's own friction option acts on the MJCF's plant too; the robot's description does not
            self.coulomb2 = self.smoothing2 = None
            extra_viscous = (
                np.zeros(nv) if friction is None else np.asarray(friction.viscous, dtype=float) - robot.damping
            )
            for n, v in zip(names, extra_viscous):
                if v:
                    damping = np.atleast_1d(np.asarray(spec.joint(n).damping, dtype=float)).copy()
                    damping[0] += float(v)  # MuJoCo 4's joint damping is a vector: its linear term first
                    spec.joint(n).damping = damping if damping.size > 1 else float(damping[0])
            self.source = {
                "kind": "mjcf",
                "mjcf": str(path),
                "joints": matched,
                "locked": locked,
                "force_ranges": force_ranges,
                "pairing": mjcf.pairing,
            }
        else:
            frictionloss = None
            if opts.get("frictionloss") and self.coulomb2 is not None:
                frictionloss, self.coulomb2, self.smoothing2 = self.coulomb2, None, None
            spec = spec_from_robot(robot, viscous, frictionloss)
            names = list(robot.joint_names)
            self.source = {"kind": "robot", "frictionloss": frictionloss is not None}

        def plain(act: Any, gain: float, dyntype: Any) -> None:  # no default class's servo left in it
            act.dyntype, act.gaintype, act.biastype = dyntype, mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_NONE
            act.gainprm = [gain] + [0.0] * (len(act.gainprm) - 1)
            act.biasprm = [0.0] * len(act.biasprm)
            act.dynprm = [1.0] + [0.0] * (len(act.dynprm) - 1)
            act.gear = [1.0 if gain else 0.0] + [0.0] * 5
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE

        for k, n in enumerate(names):  # one torque motor per joint (its servo's force range, if any)
            act = spec.add_actuator(name=f"motor_{k}", target=n, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            plain(act, 1.0, mujoco.mjtDyn.mjDYN_NONE)
            if force_ranges[k] is not None:
                act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.forcerange = force_ranges[k]
            else:
                act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        for i in range(n_states):  # the law's states: activations integrated by MuJoCo, no force
            act = spec.add_actuator(name=f"law_state_{i}", target=names[0], trntype=mujoco.mjtTrn.mjTRN_JOINT)
            plain(act, 0.0, mujoco.mjtDyn.mjDYN_INTEGRATOR)
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
            act.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE
        integrator = opts.get("integrator", "rk4")
        spec.option.integrator = {
            "rk4": mujoco.mjtIntegrator.mjINT_RK4,
            "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
            "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
            "euler": mujoco.mjtIntegrator.mjINT_EULER,
        }[integrator]
        spec.option.timestep = float(options.dt)
        if not opts.get("contacts", False):
            spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        # no warm start of the constraint solver (frictionloss, contacts): a run's result never depends
        # on the run stepped before it in the same mjData
        spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)
        if self.source["kind"] == "robot" and not self.source["frictionloss"] and not opts.get("contacts", False):
            # ftsmc's robot has no constraint (no joint limits, no frictionloss, no contact): none computed
            spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
        try:
            self.model = spec.compile()
        except Exception as exc:
            raise RobotLoadError(f"MuJoCo cannot compile the plant: {str(exc).strip().splitlines()[0]}") from None
        m = self.model
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        self.qadr = np.array([m.jnt_qposadr[j] for j in jid], dtype=np.int64)
        self.dadr = np.array([m.jnt_dofadr[j] for j in jid], dtype=np.int64)
        self.integrator = integrator
        self.source.update(
            {
                "integrator": integrator,
                "contacts": bool(opts.get("contacts", False)),
                "version": str(mujoco.__version__),
            }
        )


def _c_api() -> tuple[int, int, int]:
    """The addresses of ``mj_step`` and of the globals ``mjcb_control`` and ``mjcb_time`` in the libmujoco the mujoco
    package loaded (MuJoCo's documented C API), for ftsmc's compiled loop, which calls the one, sets the second to
    its own callback and the third (the profiler's timer) to none for a run."""
    import ctypes

    mujoco = mujoco_module()
    folder = Path(mujoco.__file__).resolve().parent
    libs = sorted(folder.glob("libmujoco.so*")) or sorted(folder.glob("libmujoco*.dylib"))
    if not libs:
        raise FtsmcError(f"the mujoco package at {folder} holds no libmujoco shared library")
    lib = ctypes.CDLL(str(libs[0]))  # the library the package already loaded: the same handle
    step = ctypes.cast(lib.mj_step, ctypes.c_void_p).value
    control = ctypes.addressof(ctypes.c_void_p.in_dll(lib, "mjcb_control"))
    timer = ctypes.addressof(ctypes.c_void_p.in_dll(lib, "mjcb_time"))
    return int(step or 0), int(control), int(timer)


def _check_build() -> None:
    """The compiled loop holds the MuJoCo plant, built against this MuJoCo's headers."""
    mujoco = mujoco_module()
    built = _compiled.module().MUJOCO_VERSION
    if built is None:
        raise FtsmcError(
            "ftsmc's compiled loop was built without MuJoCo's headers (the mujoco-core wheel); reinstall ftsmc "
            "(pip install -e '.[mujoco]') to build the MuJoCo plant"
        )
    if int(built) != int(mujoco.mj_version()):
        raise FtsmcError(
            f"ftsmc's compiled loop was built against MuJoCo's headers {built}, but MuJoCo {mujoco.__version__} "
            f"(mj_version {mujoco.mj_version()}) is installed; reinstall ftsmc (pip install -e .) to rebuild it"
        )


class MujocoEngine:
    """The engine ``"mujoco"``: ftsmc's compiled loop (:func:`ftsmc._compiled.integrate`, everything but the
    plant's step: the law, sensing, motors, logs, divergence) with ``mj_step`` of the job's MuJoCo model
    (:class:`JobModel`: built from the batch's robot, or the user's MJCF as :func:`read_mjcf` read it,
    ``Batch.mjcf``) in place of its RK4 over Pinocchio's ABA."""

    name = "mujoco"

    @staticmethod
    def check_options(table: Any) -> dict[str, Any]:
        return check_options(table)

    @staticmethod
    def describe(meta: dict[str, Any]) -> str:
        """``(rk4, arm.xml)``: the integrator, and the user's MJCF where it was the plant."""
        mj = meta.get("mujoco") or {}
        return f"({mj.get('integrator', 'rk4')}" + (f", {Path(mj['mjcf']).name}" if mj.get("mjcf") else "") + ")"

    def run(self, batch: Batch, progress: Any, threads: int, on_diverged: Callable[..., Any]) -> Logged:
        mujoco = mujoco_module()
        _check_build()
        B, nv = batch.Q0.shape
        model = JobModel(batch.robot, batch.options, batch.friction, batch.XC0.shape[1], batch.mjcf)
        if model.source["kind"] == "mjcf":
            for c in batch.controllers:
                if getattr(c, "nominal", None) is not None and c.nominal.nv != nv:
                    raise ParameterError("controller", "hold a nominal model of the MJCF's joints", c.nominal.name)
        datas = [mujoco.MjData(model.model) for _ in range(max(1, min(int(threads), B)))]
        step, control, timer = _c_api()
        # the friction the loop applies as generalised forces: the Coulomb parts (MuJoCo's joint damping holds
        # the viscous part; with frictionloss, MuJoCo's own holds the description's Coulomb friction)
        loop_friction = None
        if model.coulomb is not None or model.coulomb2 is not None:
            coulomb = np.zeros(nv) if model.coulomb is None else model.coulomb
            loop_friction = Friction(np.zeros(nv), coulomb, model.smoothing, model.coulomb2, model.smoothing2)

        addresses = [d._address for d in datas]

        def configure(job: Any) -> None:  # the Job's MuJoCo fields: the model's, data's and C API's addresses
            job.mj_model, job.mj_step, job.mj_control, job.mj_time = model.model._address, step, control, timer
            job.mj_data = addresses
            job.mj_qadr = [int(x) for x in model.qadr]
            job.mj_dadr = [int(x) for x in model.dadr]
            job.mj_rk4 = model.integrator == "rk4"

        plant = _compiled.CompiledPlant(_compiled.module().PLANT_MUJOCO, batch.robot, configure=configure)
        if _RUN_LOCK_OWNER[0] == threading.get_ident():
            raise FtsmcError(
                "a MuJoCo run inside another one (a Python law or disturbance that simulates on MuJoCo): MuJoCo's "
                'control callback is one per process; run the inner simulation on engine = "pinocchio"'
            )
        with _RUN_LOCK:  # MuJoCo's control callback is process-global: one MuJoCo run at a time in a process
            _RUN_LOCK_OWNER[0] = threading.get_ident()
            try:
                loop_batch = dataclasses.replace(batch, friction=loop_friction)
                return Logged(*_compiled.integrate(loop_batch, progress, threads, on_diverged, plant))
            finally:
                _RUN_LOCK_OWNER[0] = None
                del datas  # the loop is done with them (the model lives on ``model`` until here)


#: one MuJoCo run at a time in a process (its ``mjcb_control`` is a global): a second thread's run waits for the
#: first, and so gives what it gives alone; the owning thread's id, to refuse a run nested in another
_RUN_LOCK = threading.Lock()
_RUN_LOCK_OWNER: list[int | None] = [None]

ENGINE = register_engine(MujocoEngine.name, MujocoEngine())


__all__ = [
    "INTEGRATORS",
    "ENGINE",
    "JobModel",
    "MjcfPlant",
    "MujocoEngine",
    "mass_diagonal",
    "mujoco_module",
    "read_mjcf",
    "spec_from_robot",
]
