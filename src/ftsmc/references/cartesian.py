r"""End-effector paths in task space, turned into joint references by inverse kinematics before the run.

``Cartesian(points=…, speed=…)`` is a plan, as :class:`~ftsmc.references.waypoints.Waypoints` is: the run that
uses it plans it from its own start (:meth:`Cartesian.plan`, called by :func:`ftsmc.simulate`).

**The path.** Straight segments of a frame's position (world coordinates [m], or offsets from where the frame
starts with ``relative = true``), the first from where the frame is at the run's start, each traversed
rest to rest with a jerk-limited, time-optimal profile of the distance along it (ruckig, one degree of
freedom) within ``speed`` [m/s], ``acceleration`` [m/s²] and ten times that jerk [m/s³]; the frame's
orientation is held at its start's throughout. An ``arc = {center = [x, y, z], angle = A}`` form draws a
circular arc about ``center`` (its axis the normal of the plane through the start, the center and the
first point) in place of the points.

**Inverse kinematics** at ``rate`` [Hz] (default 1000): at each instant a damped Gauss–Newton solve of the
frame's full pose error (Pinocchio's ``log6`` of ``T_desired⁻¹ T(q)``, the frame Jacobian in the frame's
own axes) from the previous instant's solution — a minimum-norm step, so a redundant arm's posture moves
no more than it must — iterated to 1e-10 (m and rad) or refused, naming the instant and the target. The
velocities are ``q̇ = J⁺ ẋ_d`` (the desired twist), the accelerations their central differences, and
between instants the reference is the quintic Hermite interpolant of ``(q, q̇, q̈)``. This is ftsmc's own
damped least squares on Pinocchio, in place of pink's QP-based differential IK: a path of exact poses
needs Gauss–Newton corrections at every instant anyway, and the joint limits are checked, not
constrained — an instant beyond a position limit is an error naming the path point, the joint and the
limit.

**Within the joint limits.** Where the joints' speeds would pass ``velocity_fraction`` (default 0.5) of the
URDF's velocity limits, that segment's speed and acceleration are lowered (by the ratio, and its square)
and it is planned again; each slowed segment is said in :attr:`PlannedCartesian.notes` (and by
``ftsmc simulate``). **Singular poses** — where the frame Jacobian's smallest singular value falls below
``min_singular`` (default 1e-3) — are refused, naming the instant (the UR5 stretched out at its home pose
is one: start it elsewhere).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from .. import _validate as _v
from ..errors import FtsmcError, ParameterError, UnknownNameError
from ..robots import Robot
from ..robots.model import frame_id
from .closed_form import KINDS

#: the IK's tolerance on the pose error (m and rad) and its iteration cap per instant
IK_TOLERANCE = 1e-10
IK_MAX_ITERATIONS = 50


@dataclass(frozen=True)
class Cartesian:
    """A frame's path of straight segments (or an arc), time-parametrised within limits and solved by IK.

    Args:
        points: positions [m] to pass through in order (world coordinates, or offsets from the frame's start
            position with ``relative``); empty with ``arc``.
        frame: the frame that follows the path (default: the robot's end effector).
        speed: along the path [m/s] in (0, 10]; acceleration: [m/s²] in (0, 100].
        relative: the points are offsets from where the frame starts.
        arc: ``{"center": [x, y, z], "angle": A}``: a circular arc of angle A [rad] about ``center`` (relative too
            where ``relative``), in the plane of the start, the center and ``normal`` (a given axis, default z).
        rate: the IK's sample rate [Hz] in [10, 1e5].
        velocity_fraction: of the URDF's velocity limits the joints may use, in (0, 1].
        min_singular: the frame Jacobian's smallest singular value below which a pose is refused as singular.
    """

    points: tuple[tuple[float, float, float], ...] = ()
    frame: str | None = None
    speed: float = 0.1
    acceleration: float = 0.5
    relative: bool = False
    arc: dict[str, Any] | None = None
    rate: float = 1000.0
    velocity_fraction: float = 0.5
    min_singular: float = 1e-3
    kind: str = field(default="cartesian", init=False)

    def __post_init__(self) -> None:
        pts = np.array(self.points, dtype=float) if len(self.points) else np.zeros((0, 3))
        if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)) or np.any(np.abs(pts) > 1e3):
            raise ParameterError("points", "be rows of three finite coordinates [m] (|x| <= 1e3)", self.points)
        if (pts.shape[0] == 0) == (self.arc is None):
            raise ParameterError(
                "points", "be given (at least one point), or arc in their place, not both", self.points
            )
        object.__setattr__(self, "points", tuple(tuple(float(x) for x in r) for r in pts))
        object.__setattr__(self, "speed", _v.positive("speed", self.speed, upper=10.0))
        object.__setattr__(self, "acceleration", _v.positive("acceleration", self.acceleration, upper=100.0))
        object.__setattr__(self, "rate", _v.positive("rate", self.rate, upper=1e5, lower=10.0))
        vf = _v.open_interval("velocity_fraction", self.velocity_fraction, 0.0, 1.0 + 1e-12)
        object.__setattr__(self, "velocity_fraction", vf)
        object.__setattr__(self, "min_singular", _v.nonnegative("min_singular", self.min_singular, upper=1.0))
        if not isinstance(self.relative, bool):
            raise _v.ParameterTypeError("relative", "true or false", self.relative)
        if self.frame is not None and not isinstance(self.frame, str):
            raise _v.ParameterTypeError("frame", "a frame name", self.frame)
        if self.arc is not None:
            if not isinstance(self.arc, dict) or not {"center", "angle"} <= set(self.arc) <= {
                "center",
                "angle",
                "normal",
            }:
                raise ParameterError(
                    "arc", "be a table {center = [x, y, z], angle = A[, normal = [x, y, z]]}", self.arc
                )
            c = _v.vector("arc.center", self.arc["center"], 3, "coordinates [m]")
            a = _v.real("arc.angle", self.arc["angle"])
            if not 0 < abs(a) <= 4 * math.pi:
                raise ParameterError("arc.angle", "lie in (0, 4π] in magnitude [rad]", a)
            arc: dict[str, Any] = {"center": c.tolist(), "angle": a}
            if "normal" in self.arc:
                nrm = _v.vector("arc.normal", self.arc["normal"], 3, "components")
                if np.linalg.norm(nrm) < 1e-9:
                    raise ParameterError("arc.normal", "be a non-zero axis", nrm.tolist())
                arc["normal"] = (nrm / np.linalg.norm(nrm)).tolist()
            object.__setattr__(self, "arc", arc)

    @property
    def nv(self) -> int | None:  # the robot's: known once planned
        return None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind}
        if self.points:
            out["points"] = [list(p) for p in self.points]
        if self.arc is not None:
            out["arc"] = dict(self.arc)
        if self.frame is not None:
            out["frame"] = self.frame
        out.update(speed=self.speed, acceleration=self.acceleration, relative=self.relative, rate=self.rate)
        out.update(velocity_fraction=self.velocity_fraction, min_singular=self.min_singular)
        return out

    # -- the path ------------------------------------------------------------------------------------
    def _segments(self, start: np.ndarray) -> list[tuple[str, Any]]:
        """The path's pieces from ``start``: ``("line", (a, b))`` or ``("arc", (center, u, w, radius, angle))``."""
        base = start if self.relative else np.zeros(3)
        if self.arc is None:
            pts = [start] + [base + np.array(p) for p in self.points]
            return [
                ("line", (pts[i], pts[i + 1]))
                for i in range(len(pts) - 1)
                if np.linalg.norm(pts[i + 1] - pts[i]) > 1e-12
            ]
        center = base + np.array(self.arc["center"])
        r = start - center
        radius = float(np.linalg.norm(r))
        if radius < 1e-6:
            raise ParameterError(
                "arc.center", "lie away from the frame's start (the arc's radius is 0)", self.arc["center"]
            )
        normal = np.array(self.arc.get("normal", [0.0, 0.0, 1.0]))
        u = r / radius
        w = np.cross(normal, u)
        if np.linalg.norm(w) < 1e-9:
            raise ParameterError("arc.normal", "not be along the start's radius", self.arc.get("normal"))
        w = w / np.linalg.norm(w)
        return [("arc", (center, u, w, radius, float(self.arc["angle"])))]

    def plan(self, robot: Robot, q0: Any, dq0: Any = None, t0: float = 0.0) -> "PlannedCartesian":
        """The joint reference that moves the frame along the path from the run's start ``(q0, dq0)`` at ``t0``."""
        frame = self.frame or robot.end_effector
        if robot.nv < 6:
            raise FtsmcError(
                f"a Cartesian path holds the frame's orientation: it needs an arm of at least 6 joints; {robot.name} "
                f"has {robot.nv}"
            )
        if not robot.model.existFrame(frame):
            raise UnknownNameError("frame", frame, [f.name for f in robot.model.frames])
        fid = frame_id(robot.model, frame)
        q0 = robot.check_q(q0, "q0")
        if dq0 is not None and np.any(robot.check_q(dq0, "dq0") != 0):
            raise ParameterError("dq0", "be zero for a Cartesian path (it starts the frame at rest)", list(dq0))
        data = robot.model.createData()
        T0 = _pose(robot, data, fid, q0)
        _check_regular(robot, data, fid, q0, self.min_singular, "the run's start q0")
        lim = robot.limits()
        vmax = np.array([math.inf if v is None else self.velocity_fraction * v for v in lim["velocity"]])
        h = 1.0 / self.rate
        ts, qs, dqs, notes = [0.0], [q0.copy()], [np.zeros(robot.nv)], []
        q = q0.copy()
        t_off = 0.0
        segs = self._segments(T0.translation.copy())
        for k, (kind, geo) in enumerate(segs):
            length = float(np.linalg.norm(geo[1] - geo[0])) if kind == "line" else abs(geo[3] * geo[4])
            speed, acc = self.speed, self.acceleration
            for attempt in range(8):
                s, ds, _ = _profile(length, speed, acc, h)
                seg_q, seg_dq = [], []
                qk = q.copy()
                for i in range(1, s.shape[0]):
                    p, dp = _point(kind, geo, s[i], ds[i])
                    target = pin.SE3(T0.rotation, p)
                    qk, Jinv = _solve_ik(robot, data, fid, qk, target, t_off + i * h, k, self.min_singular, lim)
                    dq = Jinv @ np.concatenate([T0.rotation.T @ dp, np.zeros(3)])
                    seg_q.append(qk.copy())
                    seg_dq.append(dq)
                ratio = float(np.max(np.abs(np.array(seg_dq)) / vmax)) if seg_dq else 0.0
                if ratio <= 1.0 + 1e-9:
                    break
                speed, acc = speed / ratio * 0.98, acc / ratio**2 * 0.96
            else:
                raise FtsmcError(f"the path toward points[{k}] could not be slowed within the joints' velocity limits")
            if speed < self.speed:
                notes.append(
                    f"the path toward points[{k}] ({kind}) slowed to {speed:.4g} m/s (from {self.speed:g}): the "
                    f"joints' speeds would pass {self.velocity_fraction:g} of their velocity limits"
                )
            for i, (qq, dq) in enumerate(zip(seg_q, seg_dq), start=1):
                ts.append(t_off + i * h)
                qs.append(qq)
                dqs.append(dq)
            t_off += (s.shape[0] - 1) * h
            q = seg_q[-1] if seg_q else q
        Q, DQ = np.array(qs), np.array(dqs)
        DDQ = np.gradient(DQ, h, axis=0) if Q.shape[0] > 2 else np.zeros_like(DQ)
        DDQ[0] = DDQ[-1] = 0.0
        return PlannedCartesian(self, frame, float(t0) + np.array(ts), Q, DQ, DDQ, notes, T0)


def _pose(robot: Robot, data: Any, fid: int, q: np.ndarray) -> pin.SE3:
    pin.framesForwardKinematics(robot.model, data, robot.configuration(q))
    return data.oMf[fid].copy()


def _jacobian(robot: Robot, data: Any, fid: int, q: np.ndarray) -> np.ndarray:
    """The frame's Jacobian in its own axes (LOCAL), columns per joint angle."""
    cfg = robot.configuration(q)
    pin.computeJointJacobians(robot.model, data, cfg)
    pin.framesForwardKinematics(robot.model, data, cfg)
    return pin.getFrameJacobian(robot.model, data, fid, pin.ReferenceFrame.LOCAL)


def _check_regular(robot: Robot, data: Any, fid: int, q: np.ndarray, min_sv: float, where: str) -> None:
    J = _jacobian(robot, data, fid, q)
    sv = np.linalg.svd(J, compute_uv=False)
    needed = min(6, robot.nv)
    if sv[needed - 1] < min_sv:
        raise FtsmcError(
            f"{where} is a singular pose for moving frame {robot.model.frames[fid].name!r}: the frame Jacobian's "
            f"smallest singular value is {sv[needed - 1]:.3g} (< min_singular = {min_sv:g}); start the path from a "
            "pose that is not stretched out or folded (a q0 with the elbow bent)"
        )


def _solve_ik(
    robot: Robot, data: Any, fid: int, q: np.ndarray, target: pin.SE3, t: float, seg: int, min_sv: float, lim: dict
) -> tuple[np.ndarray, np.ndarray]:
    """Damped Gauss–Newton on the frame's pose error from ``q``: ``(q, the frame Jacobian's pseudo-inverse there)``;
    refused where it does not converge, at a singular pose or beyond a position limit."""
    model = robot.model
    simple = model.nq == model.nv
    q = q.copy()
    for _ in range(IK_MAX_ITERATIONS):
        cfg = q if simple else robot.configuration(q)
        pin.framesForwardKinematics(model, data, cfg)
        M = target.actInv(data.oMf[fid])
        err = pin.log6(M).vector
        if np.linalg.norm(err[:3]) < IK_TOLERANCE and np.linalg.norm(err[3:]) < IK_TOLERANCE:
            break
        J = pin.computeFrameJacobian(model, data, cfg, fid, pin.ReferenceFrame.LOCAL)
        Jl = pin.Jlog6(M) @ J
        q = q - Jl.T @ np.linalg.solve(Jl @ Jl.T + 1e-12 * np.eye(6), err)
    else:
        p = target.translation
        raise FtsmcError(
            f"the path toward points[{seg}]: the frame cannot reach ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m with its "
            f"start's orientation at t = {t:.4g} s (the IK did not converge: out of reach, or through a singular pose)"
        )
    J = pin.computeFrameJacobian(model, data, cfg, fid, pin.ReferenceFrame.LOCAL)
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    if sv[-1] < min_sv:
        raise FtsmcError(
            f"the path toward points[{seg}] passes a singular pose at t = {t:.4g} s (the frame Jacobian's smallest "
            f"singular value {sv[-1]:.3g} < min_singular = {min_sv:g}): change the path or the start"
        )
    for j, (lo, hi) in enumerate(zip(lim["lower"], lim["upper"])):
        if lo is not None and hi is not None and not (lo <= q[j] <= hi):
            raise FtsmcError(
                f"the path toward points[{seg}] takes joint {robot.joint_names[j]!r} to {q[j]:.4g} rad at "
                f"t = {t:.4g} s, beyond its position limits [{lo:g}, {hi:g}]: change the path or the start"
            )
    return q, (Vt.T / sv) @ U.T


def _profile(length: float, speed: float, acc: float, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The distance along a segment, its rate and acceleration at steps of ``h``: rest to rest, ruckig."""
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [length], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [speed], [acc], [10.0 * acc]
    traj = Trajectory(1)
    if Ruckig(1).calculate(inp, traj) not in (Result.Working, Result.Finished):
        raise FtsmcError(f"ruckig could not time a segment of {length:g} m at {speed:g} m/s")
    n = int(math.ceil(traj.duration / h))
    out = np.array([traj.at_time(min(i * h, traj.duration)) for i in range(n + 1)])[:, :, 0]
    out[-1] = [length, 0.0, 0.0]
    return out[:, 0], out[:, 1], out[:, 2]


def _point(kind: str, geo: Any, s: float, ds: float) -> tuple[np.ndarray, np.ndarray]:
    """The path's position at distance ``s`` and its velocity at rate ``ds`` (world)."""
    if kind == "line":
        a, b = geo
        d = (b - a) / np.linalg.norm(b - a)
        return a + s * d, ds * d
    center, u, w, radius, angle = geo
    th = math.copysign(s / radius, angle)
    dth = math.copysign(ds / radius, angle)
    p = center + radius * (math.cos(th) * u + math.sin(th) * w)
    return p, radius * dth * (-math.sin(th) * u + math.cos(th) * w)


class PlannedCartesian:
    """A planned :class:`Cartesian`: the joint reference at the IK's instants, interpolated between them."""

    def __init__(
        self,
        spec: Cartesian,
        frame: str,
        t: np.ndarray,
        q: np.ndarray,
        dq: np.ndarray,
        ddq: np.ndarray,
        notes: list[str],
        start: pin.SE3,
    ) -> None:
        self.spec, self.frame, self.kind = spec, frame, spec.kind
        self.t, self.q, self.dq, self.ddq = t, q, dq, ddq
        self.notes = notes
        self.start_pose = start

    @property
    def nv(self) -> int:
        return int(self.q.shape[1])

    @property
    def end(self) -> float:
        return float(self.t[-1])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = self.sample(np.array([float(t)]))[0]
        return out[0], out[1], out[2]

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Quintic Hermite interpolation of ``(q, q̇, q̈)`` between the IK's instants; the last held after."""
        t = np.asarray(t, dtype=float).ravel()
        out = np.zeros((t.size, 3, self.nv))
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
        h = self.t[k + 1] - self.t[k]
        s = np.clip((t - self.t[k]) / h, 0.0, 1.0)[:, None]
        hh = h[:, None]
        p0, p1 = self.q[k], self.q[k + 1]
        v0, v1 = self.dq[k] * hh, self.dq[k + 1] * hh
        a0, a1 = self.ddq[k] * hh**2, self.ddq[k + 1] * hh**2
        # quintic Hermite basis on [0, 1]
        s2, s3, s4, s5 = s**2, s**3, s**4, s**5
        h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
        h1 = s - 6 * s3 + 8 * s4 - 3 * s5
        h2 = 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5
        h3 = 0.5 * s3 - s4 + 0.5 * s5
        h4 = -4 * s3 + 7 * s4 - 3 * s5
        h5 = 10 * s3 - 15 * s4 + 6 * s5
        d0 = -30 * s2 + 60 * s3 - 30 * s4
        d1 = 1 - 18 * s2 + 32 * s3 - 15 * s4
        d2 = s - 4.5 * s2 + 6 * s3 - 2.5 * s4
        d3 = 1.5 * s2 - 4 * s3 + 2.5 * s4
        d4 = -12 * s2 + 28 * s3 - 15 * s4
        e0 = -60 * s + 180 * s2 - 120 * s3
        e1 = -36 * s + 96 * s2 - 60 * s3
        e2 = 1 - 9 * s + 18 * s2 - 10 * s3
        e3 = 3 * s - 12 * s2 + 10 * s3
        e4 = -24 * s + 84 * s2 - 60 * s3
        out[:, 0] = h0 * p0 + h1 * v0 + h2 * a0 + h3 * a1 + h4 * v1 + h5 * p1
        out[:, 1] = (d0 * p0 + d1 * v0 + d2 * a0 + d3 * a1 + d4 * v1 - d0 * p1) / hh
        out[:, 2] = (e0 * p0 + e1 * v0 + e2 * a0 + e3 * a1 + e4 * v1 - e0 * p1) / hh**2
        after = t >= self.t[-1]
        out[after, 0], out[after, 1], out[after, 2] = self.q[-1], 0.0, 0.0
        return out

    def to_dict(self) -> dict[str, Any]:
        return self.spec.to_dict()

    def plan_info(self) -> dict[str, Any]:
        return {"frame": self.frame, "duration": self.end, "samples": int(self.t.size), "notes": list(self.notes)}

    def __repr__(self) -> str:
        return f"PlannedCartesian({self.frame!r}, {self.t.size} samples, {self.end:.4g} s)"


def frame_errors(result: Any, robot: Robot, frame: str | None = None) -> dict[str, Any]:
    """The frame's path error of a run: per logged instant, the position error ``‖p(q) − p(q_d)‖`` [m] and the
    orientation error ``‖log₃(R(q_d)ᵀ R(q))‖`` [rad] between where the frame is and where the reference puts it, and
    their maxima and RMS (``position_max``, ``position_rms``, ``orientation_max``, ``orientation_rms``)."""
    frame = frame or robot.end_effector
    fid = frame_id(robot.model, frame)
    data = robot.model.createData()
    pos, ori = np.empty(result.t.size), np.empty(result.t.size)
    for k in range(result.t.size):
        A = _pose(robot, data, fid, result.q[k])
        B = _pose(robot, data, fid, result.qd[k])
        pos[k] = float(np.linalg.norm(A.translation - B.translation))
        ori[k] = float(np.linalg.norm(pin.log3(B.rotation.T @ A.rotation)))
    return {
        "frame": frame,
        "t": result.t,
        "position": pos,
        "orientation": ori,
        "position_max": float(pos.max()),
        "position_rms": float(np.sqrt(np.mean(pos**2))),
        "orientation_max": float(ori.max()),
        "orientation_rms": float(np.sqrt(np.mean(ori**2))),
    }


__all__ = ["Cartesian", "PlannedCartesian", "frame_errors"]

KINDS["cartesian"] = Cartesian
