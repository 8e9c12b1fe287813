r"""The :class:`Robot`: one Pinocchio model of a fixed-base arm (joint angles ↔ Pinocchio's
configuration), the dynamics calls ftsmc needs, uncertainty (:meth:`Robot.perturbed`), its frames.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from .. import _validate as _v
from ..errors import ParameterError, RobotLoadError, ShapeError, UnknownNameError
from .checks import _check_mass_matrix, _drop_mesh, _visual_urdf, check_inertia

#: the time constant [s] with which a description's Coulomb friction, smoothed, stops a joint near rest
#: (:meth:`Robot.friction_smoothing`; MuJoCo's default constraint time constant, ``solref`` 0.02 s)
FRICTION_TIME_CONSTANT = 0.02


class Robot:
    """One Pinocchio model of a fixed-base arm and the dynamics calls ftsmc needs.

    The plant is the description: besides its rigid bodies, the joints' rotor inertia
    (Pinocchio's ``armature``, from an SRDF's ``<rotor_params>``, a sidecar or an arm file), viscous
    damping and Coulomb friction (the URDF's ``<dynamics damping friction>``) act when the robot is
    simulated as a plant (:attr:`armature`, :attr:`damping`, :attr:`coulomb_friction`); the
    damping and friction are unknown to a law (its model terms are ``M``, ``C``, ``G``).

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

    # -- what the joints' motors and bearings add (the description's joint dynamics) ---------------
    @property
    def armature(self) -> np.ndarray:
        """Rotor inertia per joint [kg·m²] (Pinocchio's ``armature``: added to the diagonal of ``M``)."""
        return np.asarray(self.model.armature, dtype=float)[self._vidx].copy()

    @property
    def damping(self) -> np.ndarray:
        """Viscous joint damping per joint [N·m·s/rad] (the URDF's ``<dynamics damping>``)."""
        return np.asarray(self.model.damping, dtype=float)[self._vidx].copy()

    @property
    def coulomb_friction(self) -> np.ndarray:
        """Coulomb (dry) joint friction per joint [N·m] (the URDF's ``<dynamics friction>``)."""
        return np.asarray(self.model.friction, dtype=float)[self._vidx].copy()

    def friction_smoothing(self) -> np.ndarray:
        r"""Per joint, the velocity ``ε_i`` [rad/s] of the smoothed Coulomb friction the plant applies,
        ``τ_f,i = −F_i tanh(q̇_i / ε_i)``: ``ε_i = F_i T_f / M_ii`` with ``M_ii`` the joint's inertia
        (rotor included) at :meth:`home` and ``T_f`` = :data:`FRICTION_TIME_CONSTANT`, so that near
        rest the friction stops the joint with the time constant ``T_f`` (a step of 1 ms resolves it),
        as a soft constraint does in MuJoCo; 1 where a joint has no friction."""
        F = self.coulomb_friction
        out = np.ones(self.nv)
        if np.any(F > 0):
            Mii = np.diag(self.mass_matrix(self.home()))
            out = np.where(F > 0, F * FRICTION_TIME_CONSTANT / np.maximum(Mii, 1e-300), 1.0)
        return out

    @property
    def joint_stiffness(self) -> np.ndarray | None:
        """The joints' transmission stiffness [N·m/rad] an arm file or sidecar gives (``joint_stiffness``: the
        flexible-joint plant's default, :mod:`ftsmc.plants.flexible`), or ``None``."""
        table = self.source.get("joint_stiffness")
        if not table:
            return None
        names = self.joint_names
        if set(table) != set(names):
            return None
        return np.array([float(table[n]) for n in names])

    def joint_dynamics(self) -> dict[str, Any]:
        """What the joints add to the rigid bodies, as a plain table: ``armature`` [kg·m²], ``damping``
        [N·m·s/rad], ``friction`` [N·m] and ``friction_smoothing`` [rad/s] per joint, and where each
        came from (``sources``)."""
        return {
            "armature": self.armature.tolist(),
            "damping": self.damping.tolist(),
            "friction": self.coulomb_friction.tolist(),
            "friction_smoothing": self.friction_smoothing().tolist(),
            "sources": dict(self.source.get("joint_dynamics", {})),
        }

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

    def home(self) -> np.ndarray:
        """A pose to work around [rad]: the neutral pose, each joint moved to the middle of its range
        where the neutral angle is within 0.3 rad of a limit (or outside it)."""
        lim = self.limits()
        out = []
        for q, lo, hi in zip(self.neutral(), lim["lower"], lim["upper"]):
            lo = -math.inf if lo is None else lo
            hi = math.inf if hi is None else hi
            out.append(float(q) if lo + 0.3 <= q <= hi - 0.3 else float((lo + hi) / 2))
        return np.array(out)

    def within_limits(self, q: Sequence[float] | np.ndarray, margin: float = 0.05) -> np.ndarray:
        """``q`` [rad] clipped into each joint's range, ``margin`` [rad] (or a quarter of a narrow
        range) inside its limits; joints without limits are left as they are."""
        lim = self.limits()
        out = np.array(q, dtype=float)
        for k, (lo, hi) in enumerate(zip(lim["lower"], lim["upper"])):
            if lo is not None and hi is not None:
                m = min(margin, (hi - lo) / 4)
                out[k] = min(max(out[k], lo + m), hi - m)
        return out

    # -- uncertainty -------------------------------------------------------
    def total_mass(self) -> float:
        return float(sum(self.model.inertias[i].mass for i in range(1, self.model.njoints)))

    def perturbed(
        self,
        mass_scale: float | Sequence[float] = 1.0,
        payload: float = 0.0,
        name: str | None = None,
        *,
        armature_scale: float | Sequence[float] = 1.0,
        armature: Sequence[float] | None = None,
        damping_scale: float | Sequence[float] = 1.0,
        friction_scale: float | Sequence[float] = 1.0,
    ) -> "Robot":
        """A copy with scaled link inertias, a point payload at :attr:`end_effector` and scaled joint
        dynamics (model error a law does not know of).

        Args:
            mass_scale: factor on each link's mass and rotational inertia (the centre of
                mass stays); a scalar or one factor per body (``njoints - 1`` values), each > 0.
            payload: point mass at the end-effector frame [kg], ≥ 0.
            armature: rotor inertia per joint [kg·m²] ≥ 0 in place of the description's.
            armature_scale: factor ≥ 0 on the (given or described) rotor inertia, one or per joint.
            damping_scale: factor ≥ 0 on the joints' viscous damping, one or per joint.
            friction_scale: factor ≥ 0 on the joints' Coulomb friction, one or per joint.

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
        joint = {}
        if armature is not None:
            arm = _v.vector("armature", armature, self.nv, "rotor inertias [kg·m²]")
            if np.any(arm < 0):
                raise ParameterError("armature", "contain only rotor inertias >= 0 [kg·m²]", arm.tolist())
            model.armature[self._vidx] = arm
            joint["armature"] = arm.tolist()
        for key, field, value in (
            ("armature_scale", "armature", armature_scale),
            ("damping_scale", "damping", damping_scale),
            ("friction_scale", "friction", friction_scale),
        ):
            f = _joint_factors(key, value, self.nv)
            if np.any(f != 1.0):
                arr = np.asarray(getattr(model, field), dtype=float).copy()
                arr[self._vidx] = arr[self._vidx] * f
                setattr(model, field, arr)
                joint[key] = f.tolist()
        src = dict(self.source)
        src["perturbation"] = {"mass_scale": scales.tolist(), "payload": payload, **joint}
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
        extra = ""
        for label, values, unit in (
            ("armature", self.armature, "kg·m²"),
            ("damping", self.damping, "N·m·s/rad"),
            ("friction", self.coulomb_friction, "N·m"),
        ):
            if np.any(values != 0):
                lo, hi = float(values.min()), float(values.max())
                extra += f", {label} {lo:.3g} {unit}" if lo == hi else f", {label} {lo:.3g}–{hi:.3g} {unit}"
        return f"Robot({self.name!r}, nv={self.nv}, mass={self.total_mass():.4g} kg{extra})"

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


def _joint_factors(name: str, value: Any, nv: int) -> np.ndarray:
    """A factor >= 0 for every joint, or one per joint, as ``nv`` values."""
    if np.ndim(value) == 0:
        v = _v.real(name, value)
        if v < 0:
            raise ParameterError(name, "be a factor >= 0 (one, or one per joint)", value)
        return np.full(nv, v)
    arr = _v.vector(name, value, nv, "per-joint factors")
    if np.any(arr < 0):
        raise ParameterError(name, "contain only factors >= 0", arr.tolist())
    return arr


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


__all__ = ["FRICTION_TIME_CONSTANT", "Robot", "default_end_effector", "frame_id"]
