r"""Joint waypoints, time-parametrised within the arm's limits from where the run starts.

``Waypoints(points=…)`` is a plan, not yet a trajectory: the run that uses it plans it from its own start
``(q0, q̇0)`` (:meth:`Waypoints.plan`, called by :func:`ftsmc.simulate`), so the reference never steps. The
trajectory is a chain of state-to-state segments computed by `ruckig <https://ruckig.com>`_ (jerk-limited,
time-optimal, every joint synchronised): from ``(q0, q̇0, 0)`` to the first point, then from each point to
the next, each point reached at rest. (ruckig's own intermediate waypoints are not used: its community
package computes them on a remote server, and nothing in ftsmc reaches the network; at rest at each point
the trajectory passes through it exactly, at the price of a stop.) After the last point it holds there.

Limits per joint, each given (one value, or one per joint) or derived:

- velocity: ``velocity_fraction`` (default 0.5) of the URDF's velocity limit;
- acceleration: ``0.3 (τ_max − |G(q_h)|) / M_jj(q_h)`` at the home pose ``q_h`` (:meth:`ftsmc.Robot.home`), the
  effort left beside gravity (at least a tenth of the limit) over the joint's inertia (rotor included),
  three tenths of it left for the law's corrections, capped at 10 rad/s²; 3 rad/s² for a joint without an
  effort limit;
- jerk: ten times the acceleration limit per second.

Every point is checked within the URDF's position limits, and the planned motion (its extrema, the first
segment from a moving start included) too, before the run; each error names the point and the joint.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _validate as _v
from ..errors import FtsmcError, ParameterError
from ..robots import Robot
from .closed_form import KINDS, reference_from_dict, sample_reference

#: the acceleration limit [rad/s²] of a joint without an effort limit, and the cap of the derived ones
DEFAULT_ACCELERATION = 3.0
MAX_DERIVED_ACCELERATION = 10.0
#: the jerk limit per unit of the acceleration limit [1/s]
JERK_PER_ACCELERATION = 10.0


def _per_joint(name: str, value: Any, n: int, unit: str) -> np.ndarray | None:
    if value is None:
        return None
    arr = _v.vector(name, value, n, f"limits [{unit}]", broadcast=True)
    if np.any(~(arr > 0)) or np.any(arr > 1e6):
        raise ParameterError(name, f"hold limits in (0, 1e6] [{unit}], one or one per joint", arr.tolist())
    return arr


def motion_limits(
    robot: Robot, velocity_fraction: float, max_velocity: Any, max_acceleration: Any, max_jerk: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The velocity, acceleration and jerk limits [rad/s, rad/s², rad/s³] per joint a plan keeps on ``robot``:
    those given, else derived (see the module's docstring)."""
    n = robot.nv
    lim = robot.limits()
    if max_velocity is not None:
        vmax = np.array(max_velocity, dtype=float)
    else:
        missing = [robot.joint_names[j] for j, v in enumerate(lim["velocity"]) if v is None]
        if missing:
            raise ParameterError(
                "max_velocity", f"be given: joint {missing[0]!r} has no velocity limit in the URDF to take a "
                "fraction of", None,
            )  # fmt: skip
        vmax = velocity_fraction * np.array(lim["velocity"], dtype=float)
    if max_acceleration is not None:
        amax = np.array(max_acceleration, dtype=float)
    else:
        home = robot.home()
        Mjj = np.diag(robot.mass_matrix(home)) + 0.0
        G = np.abs(robot.gravity(home))
        amax = np.full(n, DEFAULT_ACCELERATION)
        for j, eff in enumerate(lim["effort"]):
            if eff is not None:
                spare = max(eff - G[j], 0.1 * eff)
                amax[j] = min(0.3 * spare / max(Mjj[j], 1e-9), MAX_DERIVED_ACCELERATION)
    jmax = np.array(max_jerk, dtype=float) if max_jerk is not None else JERK_PER_ACCELERATION * amax
    return vmax, amax, jmax


def checked_limits(
    n: int, velocity_fraction: Any, max_velocity: Any, max_acceleration: Any, max_jerk: Any
) -> tuple[float, Any, Any, Any]:
    """The limit arguments of a plan of ``n`` joints, checked: a fraction in (0, 1], limits in (0, 1e6] (one, or
    one per joint, as tuples) or ``None``."""
    vf = _v.open_interval("velocity_fraction", velocity_fraction, 0.0, 1.0 + 1e-12)
    out = []
    for key, value, unit in (("max_velocity", max_velocity, "rad/s"), ("max_acceleration", max_acceleration, "rad/s²"),
                             ("max_jerk", max_jerk, "rad/s³")):  # fmt: skip
        got = _per_joint(key, value, n, unit)
        out.append(None if got is None else tuple(float(x) for x in got))
    return vf, out[0], out[1], out[2]


@dataclass(frozen=True)
class Waypoints:
    """Joint waypoints [rad] to pass through, in order, planned from the run's start within limits.

    Args:
        points: one row of joint positions [rad] per waypoint (at least one).
        velocity_fraction: of the URDF's velocity limits, in (0, 1] (default 0.5).
        max_velocity, max_acceleration, max_jerk: limits [rad/s, rad/s², rad/s³], one or per joint, in place
            of the derived ones (see the module's docstring).
    """

    points: tuple[tuple[float, ...], ...]
    velocity_fraction: float = 0.5
    max_velocity: tuple[float, ...] | float | None = None
    max_acceleration: tuple[float, ...] | float | None = None
    max_jerk: tuple[float, ...] | float | None = None
    kind: str = field(default="waypoints", init=False)

    def __post_init__(self) -> None:
        try:
            arr = np.array(self.points, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(
                "points", "be rows of joint positions [rad], one row per waypoint", self.points
            ) from None
        if arr.ndim == 1 and arr.size:
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise ParameterError("points", "be at least one row of joint positions [rad]", self.points)
        if not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > 1e6):
            raise ParameterError("points", "hold finite joint positions with |q| <= 1e6 [rad]", self.points)
        object.__setattr__(self, "points", tuple(tuple(float(x) for x in row) for row in arr))
        checked = checked_limits(arr.shape[1], self.velocity_fraction, self.max_velocity, self.max_acceleration,
                                 self.max_jerk)  # fmt: skip
        for key, value in zip(("velocity_fraction", "max_velocity", "max_acceleration", "max_jerk"), checked):
            object.__setattr__(self, key, value)

    @property
    def nv(self) -> int:
        return len(self.points[0])

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "points": [list(p) for p in self.points]}
        out["velocity_fraction"] = self.velocity_fraction
        for key in ("max_velocity", "max_acceleration", "max_jerk"):
            if getattr(self, key) is not None:
                out[key] = list(getattr(self, key))
        return out

    def limits(self, robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The velocity, acceleration and jerk limits the plan keeps on ``robot`` (see the module's docstring)."""
        return motion_limits(robot, self.velocity_fraction, self.max_velocity, self.max_acceleration, self.max_jerk)

    def plan(self, robot: Robot, q0: Any, dq0: Any = None, t0: float = 0.0) -> "PlannedWaypoints":
        """The trajectory from ``(q0, dq0)`` [rad, rad/s] at ``t0`` [s] through every point, within the limits on
        ``robot``."""
        try:
            from ruckig import InputParameter, Result, Ruckig, Trajectory
        except ImportError as exc:  # a dependency of ftsmc: only a broken install lacks it
            raise FtsmcError(f"planning waypoints needs ruckig ({exc}): pip install ruckig") from None
        n = robot.nv
        if self.nv != n:
            raise ParameterError(
                "points", f"hold {n} joint positions per row (the robot's joints)", f"{self.nv} per row"
            )
        q0 = robot.check_q(q0, "q0")
        dq0 = np.zeros(n) if dq0 is None else robot.check_q(dq0, "dq0")
        lim = robot.limits()
        names = robot.joint_names
        for i, p in enumerate(self.points):
            for j, (lo, hi) in enumerate(zip(lim["lower"], lim["upper"])):
                if lo is not None and hi is not None and not (lo <= p[j] <= hi):
                    raise ParameterError(
                        f"points[{i}]", f"lie within joint {names[j]!r}'s position limits [{lo:g}, {hi:g}] rad",
                        p[j],
                    )  # fmt: skip
        vmax, amax, jmax = self.limits(robot)
        if np.any(np.abs(dq0) > vmax + 1e-12):
            j = int(np.argmax(np.abs(dq0) - vmax))
            raise ParameterError(
                "dq0", f"be within the plan's velocity limit of joint {names[j]!r} ({vmax[j]:g} rad/s) to start a "
                "waypoints reference from", float(dq0[j]),
            )  # fmt: skip
        otg = Ruckig(n)
        starts, trajs = [], []
        t = 0.0
        state = (q0, dq0)
        for i, target in enumerate(self.points):
            inp = InputParameter(n)
            inp.current_position = list(state[0])
            inp.current_velocity = list(state[1])
            inp.current_acceleration = [0.0] * n
            inp.target_position = list(target)
            inp.target_velocity = [0.0] * n
            inp.target_acceleration = [0.0] * n
            inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(vmax), list(amax), list(jmax)
            traj = Trajectory(n)
            res = otg.calculate(inp, traj)
            if res not in (Result.Working, Result.Finished):
                raise FtsmcError(f"ruckig could not plan the segment to points[{i}] ({res}): check the limits")
            for j, ext in enumerate(traj.position_extrema):
                lo, hi = lim["lower"][j], lim["upper"][j]
                if lo is not None and hi is not None and (ext.min < lo - 1e-9 or ext.max > hi + 1e-9):
                    raise ParameterError(
                        f"points[{i}]",
                        f"be reachable within joint {names[j]!r}'s position limits [{lo:g}, {hi:g}] rad (the plan "
                        f"from the run's start reaches [{ext.min:.6g}, {ext.max:.6g}])",
                        list(target),
                    )  # fmt: skip
            starts.append(t)
            trajs.append(traj)
            t += float(traj.duration)
            state = (np.array(target), np.zeros(n))
        return PlannedWaypoints(self, float(t0) + np.array(starts), trajs, np.array(self.points[-1]), vmax, amax, jmax)


class PlannedWaypoints:
    """A planned :class:`Waypoints`: ``(qd, q̇d, q̈d)(t)`` of its ruckig segments, then the last point held."""

    def __init__(
        self,
        spec: Waypoints,
        starts: np.ndarray,
        trajs: list[Any],
        last: np.ndarray,
        vmax: np.ndarray,
        amax: np.ndarray,
        jmax: np.ndarray,
    ) -> None:
        self.spec = spec
        self.kind = spec.kind
        self.starts = starts
        self.durations = np.array([float(tr.duration) for tr in trajs])
        self._trajs = trajs
        self._last = last
        self.limits = {"velocity": vmax, "acceleration": amax, "jerk": jmax}

    @property
    def nv(self) -> int:
        return self.spec.nv

    @property
    def end(self) -> float:
        """When the last point is reached [s]."""
        return float(self.starts[-1] + self.durations[-1])

    def passing_times(self) -> np.ndarray:
        """When each point is reached [s]."""
        return self.starts + self.durations

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = self.sample(np.array([float(t)]))[0]
        return out[0], out[1], out[2]

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).ravel()
        n = self.nv
        out = np.zeros((t.size, 3, n))
        seg = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self._trajs) - 1)
        for k in range(t.size):
            s = int(seg[k])
            local = t[k] - self.starts[s]
            if local >= self.durations[s] and s == len(self._trajs) - 1:
                out[k, 0] = self._last
                continue
            p, v, a = self._trajs[s].at_time(min(max(local, 0.0), self.durations[s]))
            out[k, 0], out[k, 1], out[k, 2] = p, v, a
        return out

    def to_dict(self) -> dict[str, Any]:
        return self.spec.to_dict()

    def plan_info(self) -> dict[str, Any]:
        """What the plan came to: each point's passing time [s] and the limits it kept."""
        return {
            "passing_times": self.passing_times().tolist(),
            "limits": {k: v.tolist() for k, v in self.limits.items()},
            "notes": [],
        }

    def __repr__(self) -> str:
        return f"PlannedWaypoints({len(self._trajs)} segments, {self.end:.4g} s)"


@dataclass(frozen=True)
class Reaching:
    """Another reference, reached first from wherever the run starts: a jerk-limited ruckig segment from the
    run's ``(q0, q̇0)`` at rest in acceleration to the reference's own state at the run's start ``(q_d, q̇_d,
    q̈_d)(t0)``, within the limits :class:`Waypoints` keeps, then the reference delayed by that segment's
    duration. ``reference = {kind = "reaching", reference = {kind = "sinusoid", …}}`` in a scenario: the opt-in
    that keeps a reference which starts elsewhere than ``q0`` (or moving) from stepping.

    Args:
        reference: the reference to reach (a closed form: a table with its ``kind``, or the object).
        velocity_fraction, max_velocity, max_acceleration, max_jerk: as :class:`Waypoints`'.
    """

    reference: Any
    velocity_fraction: float = 0.5
    max_velocity: tuple[float, ...] | float | None = None
    max_acceleration: tuple[float, ...] | float | None = None
    max_jerk: tuple[float, ...] | float | None = None
    kind: str = field(default="reaching", init=False)

    def __post_init__(self) -> None:
        inner = reference_from_dict(self.reference) if isinstance(self.reference, dict) else self.reference
        if not callable(inner) or not hasattr(inner, "to_dict"):
            raise ParameterError(
                "reference", "be a closed-form reference to reach (a table with its kind)", self.reference
            )
        object.__setattr__(self, "reference", inner)
        checked = checked_limits(inner.nv, self.velocity_fraction, self.max_velocity, self.max_acceleration,
                                 self.max_jerk)  # fmt: skip
        for key, value in zip(("velocity_fraction", "max_velocity", "max_acceleration", "max_jerk"), checked):
            object.__setattr__(self, key, value)

    @property
    def nv(self) -> int:
        return int(self.reference.nv)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "reference": self.reference.to_dict()}
        out["velocity_fraction"] = self.velocity_fraction
        for key in ("max_velocity", "max_acceleration", "max_jerk"):
            if getattr(self, key) is not None:
                out[key] = list(getattr(self, key))
        return out

    def plan(self, robot: Robot, q0: Any, dq0: Any = None, t0: float = 0.0) -> "PlannedReaching":
        from ruckig import InputParameter, Result, Ruckig, Trajectory

        n = robot.nv
        q0 = robot.check_q(q0, "q0")
        dq0 = np.zeros(n) if dq0 is None else robot.check_q(dq0, "dq0")
        vmax, amax, jmax = motion_limits(robot, self.velocity_fraction, self.max_velocity, self.max_acceleration,
                                         self.max_jerk)  # fmt: skip
        qd, dqd, ddqd = (np.asarray(x, dtype=float) for x in self.reference(float(t0)))
        inp = InputParameter(n)
        inp.current_position, inp.current_velocity, inp.current_acceleration = list(q0), list(dq0), [0.0] * n
        inp.target_position, inp.target_velocity, inp.target_acceleration = list(qd), list(dqd), list(ddqd)
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(vmax), list(amax), list(jmax)
        traj = Trajectory(n)
        res = Ruckig(n).calculate(inp, traj)
        if res not in (Result.Working, Result.Finished):
            raise FtsmcError(
                f"ruckig could not plan the reach of the {self.reference.kind} reference from the run's start ({res}): "
                "its start state is beyond the limits (velocity or acceleration), or give max_velocity/max_acceleration"
            )
        return PlannedReaching(self, float(t0), traj)


class PlannedReaching:
    """A planned :class:`Reaching`: its ruckig segment, then the reference delayed by the segment's duration."""

    def __init__(self, spec: Reaching, t0: float, traj: Any) -> None:
        self.spec, self.kind, self.t0 = spec, spec.kind, t0
        self._traj = traj
        self.duration = float(traj.duration)

    @property
    def nv(self) -> int:
        return self.spec.nv

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = self.sample(np.array([float(t)]))[0]
        return out[0], out[1], out[2]

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).ravel()
        out = np.empty((t.size, 3, self.nv))
        early = t < self.t0 + self.duration
        for k in np.flatnonzero(early):
            out[k] = np.array(self._traj.at_time(max(t[k] - self.t0, 0.0)))
        if np.any(~early):
            out[~early] = sample_reference(self.spec.reference, t[~early] - self.duration, self.nv)
        return out

    def to_dict(self) -> dict[str, Any]:
        return self.spec.to_dict()

    def plan_info(self) -> dict[str, Any]:
        return {
            "reach_duration": self.duration,
            "notes": [f"the reference reached from the run's start in {self.duration:.4g} s, then delayed by it"],
        }


def is_plan(reference: Any) -> bool:
    """Whether ``reference`` is a plan (it has ``plan`` and is not itself callable)."""
    return callable(getattr(reference, "plan", None)) and not callable(reference)


def reaching(reference: dict[str, Any]) -> dict[str, Any]:
    """The table of ``reference`` (a scenario's, with its ``kind``) reached first from wherever the run starts
    (:class:`Reaching`, its default limits); a plan, which starts from the run's state already, as it is."""
    return reference if is_plan(reference_from_dict(reference)) else {"kind": "reaching", "reference": dict(reference)}


def plan_reference(reference: Any, robot: Robot, q0: Any, dq0: Any = None, t0: float = 0.0) -> Any:
    """``reference`` planned from ``(q0, dq0)`` at ``t0`` on ``robot`` where it is a plan, else ``reference``."""
    return reference.plan(robot, q0, dq0, t0) if is_plan(reference) else reference


__all__ = ["PlannedReaching", "PlannedWaypoints", "Reaching", "Waypoints", "is_plan", "plan_reference", "reaching"]

KINDS["waypoints"] = Waypoints
KINDS["reaching"] = Reaching
