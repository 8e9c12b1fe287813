r"""Joint parameters from an arm's logs: inverse-dynamics least squares (Gautier & Khalil).

The model, per joint ``j`` (the plant's own, :class:`ftsmc.Robot`):

.. math:: τ_j = \mathrm{RNEA}_j(q, q̇, q̈) + I_{a,j} q̈_j + b_j q̇_j + F_j \tanh(q̇_j / ε_j) + c_j

with the nominal rigid body's inverse dynamics (Pinocchio's RNEA, the description's links, no rotor
inertia), the rotor inertia ``I_a`` (armature) [kg·m²], viscous damping ``b`` [N·m·s/rad], Coulomb friction
``F`` [N·m] smoothed as the plant smooths it (``ε_j = F_j T_f / M_jj``,
:meth:`ftsmc.Robot.friction_smoothing`) and a torque offset ``c`` [N·m] (a sensor's bias; reported, not
written to the arm file). The steps:

1. the log on a uniform time grid (its median step; linear interpolation where the stamps jitter by more
   than 5 % of it, said in the notes);
2. ``q``, ``τ`` (and ``v`` where logged) through one zero-phase low-pass, a 4th-order Butterworth run forward
   and backward (``scipy.signal.sosfiltfilt``), cutoff ``cutoff`` or chosen from the data
   (:func:`choose_cutoff`): the same filter on both sides keeps ``q`` and ``τ`` aligned;
3. ``q̇`` and ``q̈`` by central differences of the filtered signals (``numpy.gradient``), the filter's
   edges (two cutoff periods at each end) left out;
4. ``y_j = τ_j − RNEA_j`` and, per joint, least squares on ``[q̈_j, q̇_j, tanh(q̇_j/ε_j), 1]`` over the samples
   with ``|q̇_j|`` at least ``velocity_threshold`` and five times the friction's smoothing ``ε_j`` (or the median
   ``|q̇_j|``, where that is less): near rest a joint's dry friction (a real joint's stiction, MuJoCo's
   ``frictionloss`` constraint) is not a function of ``q̇``, and those samples would bias the fit; armature,
   damping and friction bounded to ≥ 0 (``scipy.optimize.lsq_linear``), ``ε_j`` updated from the estimate
   and the fit repeated until it settles;
5. 95 % intervals ``±1.96 σ`` from the heteroskedasticity- and autocorrelation-consistent (Newey–West)
   covariance of the estimate, the residuals' correlation over the filter's memory counted (a plain
   ``σ² (XᵀX)⁻¹`` would take 30,000 filtered samples as independent and be far too narrow);
   the condition number of each joint's regressor (columns scaled to unit norm) and the residual RMS.

Several logs are stacked (each filtered on its own). A parameter whose interval is wider than its value is
named in :attr:`Identification.warnings` with the motion that would excite it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from .. import _validate as _v
from ..robots import Robot
from ..robots.model import FRICTION_TIME_CONSTANT, frame_id
from . import payload as _payload
from .logs import Log, LogError, log_to_json
from .payload import Payload

#: the parameters identified per joint, their units, and the motion that excites each
PARAMETERS = {
    "armature": ("kg·m²", "larger accelerations"),
    "damping": ("N·m·s/rad", "a wider range of speeds"),
    "friction": ("N·m", "motion in both directions at speeds well above the velocity threshold"),
}
#: the Butterworth filter's order
FILTER_ORDER = 4
#: the default velocity threshold [rad/s]: samples slower than it are left out of a joint's fit
VELOCITY_THRESHOLD = 0.05
#: z of a two-sided 95 % interval
Z95 = 1.959963984540054


@dataclass
class Identification:
    """What identify measured: per joint, the estimate and its 95 % interval half-width of each of
    :data:`PARAMETERS`, the torque offset, the fit's quality, and what it was measured from.

    Attributes:
        robot: the arm (the nominal rigid body the fit subtracted).
        joint_names: the joints, in the order of every array here.
        estimate: ``{"armature" | "damping" | "friction" | "offset": (n,) values}``.
        interval: the 95 % half-widths, keyed as ``estimate``.
        condition: the condition number of each joint's regressor (columns scaled to unit norm).
        residual_rms: per joint, the RMS of measured − predicted torque over the samples fitted [N·m].
        torque_rms: per joint, the RMS of the measured torque over those samples [N·m].
        samples: per joint, the samples fitted.
        cutoff: the low-pass cutoff [Hz]; velocity_threshold: [rad/s].
        logs: each log's name, hash, samples, duration and notes.
        warnings: parameters the logs do not excite (each with the motion that would).
        notes: what reading the logs did besides (joints left out, stamps merged or resampled).
        payload: the payload fitted at a frame (``payload_frame``), or ``None``.
        fit_robot: the rigid body the fit subtracted (the robot, with the payload where one was fitted).
        fits: per log, ``(t, measured τ, predicted τ)`` over the fitted span, for plots.
    """

    robot: Robot
    joint_names: list[str]
    estimate: dict[str, np.ndarray]
    interval: dict[str, np.ndarray]
    condition: np.ndarray
    residual_rms: np.ndarray
    torque_rms: np.ndarray
    samples: np.ndarray
    cutoff: float
    velocity_threshold: float
    logs: list[dict[str, Any]]
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    payload: Payload | None = None
    fit_robot: Robot | None = field(default=None, repr=False)
    fits: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list, repr=False)

    @property
    def armature(self) -> np.ndarray:
        return self.estimate["armature"]

    @property
    def damping(self) -> np.ndarray:
        return self.estimate["damping"]

    @property
    def friction(self) -> np.ndarray:
        return self.estimate["friction"]

    def table(self) -> dict[str, Any]:
        """The identified values as the arm file's ``[identified]`` table: ``{parameter: {joint: value}}`` and
        the payload's table (:meth:`Payload.table`) where one was fitted."""
        out: dict[str, Any] = {p: {j: float(v) for j, v in zip(self.joint_names, self.estimate[p])} for p in PARAMETERS}
        if self.payload is not None:
            out["payload"] = self.payload.table()
        return out

    def identified_robot(self) -> Robot:
        """The arm with the identified values in place of its description's (the plant identify believes in)."""
        return _with_values(self.fit_robot or self.robot, self.estimate)

    def predict(self, log: Log) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(t, measured τ, predicted τ)`` over ``log`` filtered as the fit filtered its logs."""
        rb = self.fit_robot or self.robot
        prep = _prepare(rb, log, self.cutoff)
        tau_hat = prep.rnea + _joint_terms(rb, self.estimate, prep.v, prep.a) + self.estimate["offset"]
        return prep.t, prep.tau, tau_hat

    def validate(self, log: Log) -> dict[str, Any]:
        """The prediction error on a held-out ``log``: per joint the RMS of measured − predicted torque [N·m],
        the RMS of the measured torque and their ratio."""
        t, tau, tau_hat = self.predict(log)
        err = np.sqrt(np.mean((tau - tau_hat) ** 2, axis=0))
        ref = np.sqrt(np.mean(tau**2, axis=0))
        return {
            "log": log_to_json(log),
            "rms_error": err.tolist(),
            "torque_rms": ref.tolist(),
            "relative": (err / np.maximum(ref, 1e-300)).tolist(),
        }

    def to_json(self) -> dict[str, Any]:
        """Everything here but the robot's model and the plotted arrays, as plain data."""
        return {
            "robot": self.robot.name,
            "joint_names": self.joint_names,
            "estimate": {k: v.tolist() for k, v in self.estimate.items()},
            "interval95": {k: v.tolist() for k, v in self.interval.items()},
            "units": {**{k: u for k, (u, _) in PARAMETERS.items()}, "offset": "N·m"},
            "condition": self.condition.tolist(),
            "residual_rms": self.residual_rms.tolist(),
            "torque_rms": self.torque_rms.tolist(),
            "samples": self.samples.tolist(),
            "cutoff_hz": self.cutoff,
            "velocity_threshold": self.velocity_threshold,
            "friction_time_constant": FRICTION_TIME_CONSTANT,
            "logs": self.logs,
            "warnings": self.warnings,
            "notes": self.notes,
            "payload": None if self.payload is None else self.payload.to_json(),
        }


def _with_values(robot: Robot, values: dict[str, np.ndarray]) -> Robot:
    """``robot`` with armature, damping and friction set per joint to ``values``."""
    model = robot.model.copy()
    vidx = robot._vidx
    for key, fieldname in (("armature", "armature"), ("damping", "damping"), ("friction", "friction")):
        arr = np.asarray(getattr(model, fieldname), dtype=float).copy()
        arr[vidx] = values[key]
        setattr(model, fieldname, arr)
    return Robot(model, robot.name, dict(robot.source), robot.end_effector)


def rigid_body(robot: Robot) -> Robot:
    """The robot's links alone: no rotor inertia, damping or friction (what RNEA's part of the fit is)."""
    n = robot.nv
    return _with_values(robot, {"armature": np.zeros(n), "damping": np.zeros(n), "friction": np.zeros(n)})


@dataclass
class _Prepared:
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    rnea: np.ndarray


def match_joints(robot: Robot, log: Log) -> list[int]:
    """For each of the robot's joints, its column in ``log``; log joints the robot locks are left out (said in
    the log's notes); a joint the robot lacks, or a robot joint the log lacks, is a :class:`LogError`."""
    locked = list((robot.source.get("locked_joints") or {}).keys())
    unknown = [n for n in log.joint_names if n not in robot.joint_names and n not in locked]
    if unknown:
        raise LogError(
            f"{log.name}: joint {unknown[0]!r} is not a joint of {robot.name}; its joints: "
            + ", ".join(robot.joint_names)
        )
    missing = [n for n in robot.joint_names if n not in log.joint_names]
    if missing:
        raise LogError(
            f"{log.name}: it has no column for joint {missing[0]!r} of {robot.name} "
            f"(the log's joints: {', '.join(log.joint_names)})"
        )
    ignored = [n for n in log.joint_names if n in locked]
    if ignored:
        note = f"joints {', '.join(ignored)} left out: {robot.name} locks them"
        if note not in log.notes:
            log.notes.append(note)
    return [log.joint_names.index(n) for n in robot.joint_names]


def _uniform(log: Log, cols: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, float]:
    """The log's robot columns on a uniform grid of its median step."""
    t = log.t - log.t[0]
    dt = float(np.median(np.diff(t)))
    q, tau = log.q[:, cols], log.tau[:, cols]
    v = None if log.v is None else log.v[:, cols]
    if np.max(np.abs(np.diff(t) - dt)) <= 0.05 * dt:
        return t, q, tau, v, dt
    grid = np.arange(0.0, t[-1] + 0.5 * dt, dt)
    grid = grid[grid <= t[-1]]
    interp = lambda x: np.column_stack([np.interp(grid, t, x[:, k]) for k in range(x.shape[1])])  # noqa: E731
    note = f"time stamps jitter by more than 5 % of the median step {dt:.6g} s: resampled onto a uniform grid"
    if note not in log.notes:
        log.notes.append(note)
    return grid, interp(q), interp(tau), None if v is None else interp(v), dt


def choose_cutoff(log: Log, cols: list[int] | None = None) -> float:
    """A low-pass cutoff [Hz] from the data: forty times the frequency below which 99 % of the joints' velocity
    power lies (the motion's bandwidth), within [10 Hz, a tenth of the sample rate] (a tenth of it where that
    is below 10 Hz): far enough above the motion that filtering τ and RNEA(filtered q) stay alike although the
    rigid body's dynamics are nonlinear, well below the encoders' and torque sensors' noise. (Measured on a
    Panda in MuJoCo, 20-bit encoders, 0.05 N·m noise, motion up to 0.5 Hz: 5 Hz biased the shoulder's
    armature by 2.3 %; 10, 20 and 30 Hz kept every estimate within 1.04 %.)"""
    cols = list(range(log.q.shape[1])) if cols is None else cols
    t = log.t - log.t[0]
    dt = float(np.median(np.diff(t)))
    fs = 1.0 / dt
    dq = np.diff(log.q[:, cols], axis=0) / dt
    spec = np.abs(np.fft.rfft(dq - dq.mean(axis=0), axis=0)) ** 2
    freqs = np.fft.rfftfreq(dq.shape[0], dt)
    total = spec.sum(axis=1)
    cum = np.cumsum(total) / max(float(total.sum()), 1e-300)
    f99 = float(freqs[min(int(np.searchsorted(cum, 0.99)), freqs.size - 1)])
    return float(min(max(40.0 * f99, min(10.0, 0.1 * fs)), 0.1 * fs))


def _prepare(robot: Robot, log: Log, cutoff: float) -> _Prepared:
    from scipy.signal import butter, sosfiltfilt

    cols = match_joints(robot, log)
    t, q, tau, v, dt = _uniform(log, cols)
    fs = 1.0 / dt
    if not (0 < cutoff < 0.5 * fs):
        raise LogError(
            f"{log.name}: cutoff must lie in (0, {0.5 * fs:g}) Hz (half its sample rate {fs:g} Hz); got {cutoff:g}"
        )
    trim = int(math.ceil(2.0 * fs / cutoff))
    sos = butter(FILTER_ORDER, cutoff, fs=fs, output="sos")
    need = max(3 * (2 * sos.shape[0] + 1), 2 * trim + 20)
    if t.shape[0] < need:
        raise LogError(
            f"{log.name}: {t.shape[0]} samples ({t[-1]:.3g} s) are too short for the {cutoff:g} Hz low-pass filter: it "
            f"needs at least {need} ({need * dt:.3g} s; two cutoff periods are lost at each end)"
        )
    qf = sosfiltfilt(sos, q, axis=0)
    tf = sosfiltfilt(sos, tau, axis=0)
    vf = np.gradient(qf, dt, axis=0) if v is None else sosfiltfilt(sos, v, axis=0)
    af = np.gradient(vf, dt, axis=0)
    keep = slice(trim, t.shape[0] - trim)
    t, qf, vf, af, tf = t[keep], qf[keep], vf[keep], af[keep], tf[keep]
    rb = rigid_body(robot)
    model, data = rb.model, rb.model.createData()
    rnea = np.empty_like(qf)
    simple = model.nq == model.nv
    for k in range(qf.shape[0]):
        cfg = qf[k] if simple else rb.configuration(qf[k])
        rnea[k] = pin.rnea(model, data, cfg, vf[k], af[k])
    return _Prepared(t + log.t[0], qf, vf, af, tf, rnea)


def _smoothing(robot: Robot, armature: np.ndarray, friction: np.ndarray) -> np.ndarray:
    """The plant's friction smoothing ``ε = F T_f / M_jj`` at the estimated armature and friction (1e-6 rad/s,
    a sign, where the friction is 0: no smoothing to leave samples out for)."""
    values = {"armature": armature, "damping": np.zeros(robot.nv), "friction": friction}
    eps = _with_values(robot, values).friction_smoothing()
    return np.where(friction > 0, eps, 1e-6)


def _joint_terms(robot: Robot, est: dict[str, np.ndarray], v: np.ndarray, a: np.ndarray) -> np.ndarray:
    eps = _smoothing(robot, est["armature"], est["friction"])
    return est["armature"] * a + est["damping"] * v + est["friction"] * np.tanh(v / eps)


def _newey_west(X: np.ndarray, e: np.ndarray, lags: int) -> np.ndarray:
    """The HAC covariance of least squares' estimate (Bartlett weights over ``lags`` samples)."""
    g = X * e[:, None]
    S = g.T @ g
    for lag in range(1, lags + 1):
        w = 1.0 - lag / (lags + 1.0)
        G = g[lag:].T @ g[:-lag]
        S += w * (G + G.T)
    XtX_inv = np.linalg.pinv(X.T @ X)
    return XtX_inv @ S @ XtX_inv


KEYS = (*PARAMETERS, "offset")
#: a joint's samples slower than this many times its friction's smoothing velocity ε are left out (tanh(5) =
#: 0.99991: the friction has saturated beyond it, on ftsmc's plant and, near enough, on MuJoCo's soft constraint)
SATURATION = 5.0
#: a joint's regressor (columns scaled to unit norm) conditioned worse than this does not tell its parameters
#: apart: their intervals are infinite
MAX_CONDITION = 1e6
#: the blocks of the block jackknife, and Student's t at 95 % (two-sided) for its K − 1 degrees of freedom
JACKKNIFE_BLOCKS = 10
T95_JACKKNIFE = 2.2621571627409915
#: the cutoffs, as factors of the one chosen, whose estimates' spread counts in the intervals
CUTOFF_VARIANTS = (0.5, 2.0)


def _columns(a: np.ndarray, v: np.ndarray, eps: float) -> np.ndarray:
    return np.column_stack([a, v, np.tanh(v / eps), np.ones(a.shape[0])])


def _fit(
    robot: Robot, preps: list[_Prepared], vth: float, saturation: float, drop: np.ndarray | None = None
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Bounded least squares per joint on the samples faster than ``max(vth, saturation ε_j)``, ``ε`` (the
    friction's smoothing, which depends on the estimate) iterated to a fixed point: ``(estimate, ε, masks)``."""
    from scipy.optimize import lsq_linear

    n = robot.nv
    V = np.vstack([p.v for p in preps])
    A = np.vstack([p.a for p in preps])
    Y = np.vstack([p.tau - p.rnea for p in preps])
    est = {k: np.zeros(n) for k in KEYS}
    eps = np.full(n, 1e-3)
    median = np.median(np.abs(V), axis=0)  # the threshold never leaves out more than half a joint's samples

    def threshold(eps: np.ndarray) -> np.ndarray:
        return np.maximum(vth, np.minimum(saturation * eps, median))

    masks = np.abs(V) >= vth
    for _ in range(8):
        masks = np.abs(V) >= threshold(eps)
        if drop is not None:
            masks &= ~drop[:, None]
        for j in range(n):
            m = masks[:, j]
            if m.sum() < 50:
                continue
            X = _columns(A[m, j], V[m, j], eps[j])
            scale = np.linalg.norm(X, axis=0)
            sol = lsq_linear(X / scale, Y[m, j], bounds=([0, 0, 0, -np.inf], [np.inf] * 4), method="bvls")
            for k, key in enumerate(KEYS):
                est[key][j] = sol.x[k] / scale[k]
        new = _smoothing(robot, est["armature"], est["friction"])
        settled = np.allclose(new, eps, rtol=1e-4)
        eps = new
        if settled:
            break
    masks = np.abs(V) >= threshold(eps)
    if drop is not None:
        masks &= ~drop[:, None]
    return est, eps, masks


def _fit_payload(
    robot: Robot, preps: list[_Prepared], vth: float, frame: str
) -> tuple[Payload, Robot, dict[str, np.ndarray]]:
    """The payload at ``frame`` fitted jointly with the joints' parameters (:mod:`ftsmc.identification.payload`);
    the robot carrying it; the jackknife's 95 % half-widths of the joints' parameters in that joint fit."""
    fid = frame_id(robot.model, frame)
    joint = int(robot.model.frames[fid].parentJoint)
    placement = robot.model.frames[fid].placement
    rb = rigid_body(robot)
    est, eps, masks = _fit(robot, preps, vth, SATURATION)
    Ypay = np.concatenate([_payload.regressor(rb, joint, p.q, p.v, p.a) for p in preps])
    V = np.vstack([p.v for p in preps])
    A = np.vstack([p.a for p in preps])
    Y = np.vstack([p.tau - p.rnea for p in preps])
    n = robot.nv
    total = Y.shape[0]

    def pieces(keep: np.ndarray):
        rows = [masks[:, j] & keep for j in range(n)]
        return (
            [Ypay[m, j, :] for j, m in enumerate(rows)],
            [_columns(A[m, j], V[m, j], eps[j]) for j, m in enumerate(rows)],
            [Y[m, j] for j, m in enumerate(rows)],
        )

    everything = np.ones(total, dtype=bool)
    Yp, Xj, y = pieces(everything)
    w = np.ones(n)
    com = np.zeros(3)
    for _ in range(2):  # weights: each joint's residual RMS of the last fit
        mass, com, joint_x = _payload.solve(placement, Yp, Xj, y, w, com)
        u = _payload.unit_parameters(placement, com)
        w = np.array([1.0 / max(float(np.sqrt(np.mean((y[j] - mass * (Yp[j] @ u) - Xj[j] @ joint_x[j]) ** 2))), 1e-12)
                      for j in range(n)])  # fmt: skip
    if not mass > 0:
        raise LogError(
            f"the payload at {frame!r} comes out with mass {mass:.3g} kg: the logs do not show one there (a payload "
            "needs mass > 0; fit without --fit payload, or log motion that carries it)"
        )
    edges = np.linspace(0, total, JACKKNIFE_BLOCKS + 1).astype(int)
    jack, jack_joints = [], []
    for b in range(JACKKNIFE_BLOCKS):
        keep = everything.copy()
        keep[edges[b] : edges[b + 1]] = False
        Yb, Xb, yb = pieces(keep)
        m_b, c_b, x_b = _payload.solve(placement, Yb, Xb, yb, w, com)
        jack.append(np.array([m_b, *c_b]))
        jack_joints.append(np.array(x_b))  # (n, 4)
    half = _payload.jackknife_interval(np.array(jack), JACKKNIFE_BLOCKS, T95_JACKKNIFE)
    jh = _payload.jackknife_interval(np.array(jack_joints), JACKKNIFE_BLOCKS, T95_JACKKNIFE)  # (n, 4)
    model = robot.model.copy()
    model.inertias[joint] = model.inertias[joint] + _payload.point_mass(robot, frame, mass, com)
    carrying = Robot(model, robot.name, dict(robot.source), robot.end_effector)
    return (
        Payload(frame, mass, float(half[0]), com, half[1:]),
        carrying,
        {key: jh[:, k] for k, key in enumerate(KEYS)},
    )


def identify(
    robot: Robot,
    logs: Sequence[Log],
    *,
    cutoff: float | None = None,
    velocity_threshold: float = VELOCITY_THRESHOLD,
    payload_frame: str | None = None,
) -> Identification:
    """Identify each joint's armature, viscous damping and Coulomb friction from ``logs`` (the method of
    this module's docstring).

    Args:
        robot: the arm (its links are the nominal rigid body; its own joint dynamics are not used).
        logs: one or more :class:`Log` of it, joints matched by name.
        cutoff: the low-pass cutoff [Hz] (default: :func:`choose_cutoff` of the first log).
        velocity_threshold: samples with ``|q̇_j|`` below it [rad/s] are left out of joint j's fit (≥ 0).
        payload_frame: also fit a payload fixed at this frame (:mod:`ftsmc.identification.payload`).

    Raises:
        LogError: a log not of this arm, too short for the filter, or a joint that does not move.
    """
    if not isinstance(robot, Robot):
        raise _v.ParameterTypeError("robot", "an ftsmc Robot (ftsmc.load_robot)", robot)
    logs = list(logs)
    if not logs or not all(isinstance(g, Log) for g in logs):
        raise _v.ParameterTypeError(
            "logs", "one or more ftsmc.identification.Log (ftsmc.identification.read_log)", logs
        )
    vth = _v.nonnegative("velocity_threshold", velocity_threshold, upper=1e3)
    for g in logs:
        match_joints(robot, g)
    fc = choose_cutoff(logs[0], match_joints(robot, logs[0])) if cutoff is None else _v.positive("cutoff", cutoff)
    preps = [_prepare(robot, g, fc) for g in logs]
    n = robot.nv
    names = robot.joint_names
    for g, prep in zip(logs, preps):
        span = np.ptp(prep.q, axis=0)
        for j in range(n):
            if span[j] < 1e-3:
                raise LogError(
                    f"{g.name}: joint {names[j]!r} does not move (it spans {span[j]:.3g} rad); identify needs every "
                    "joint in motion (ftsmc excite designs such a motion)"
                )
    fs = 1.0 / float(np.median(np.diff(preps[0].t)))
    lags = int(math.ceil(2.0 * fs / fc))
    payload = None
    fit_robot = robot
    joint_fit_half: dict[str, np.ndarray] | None = None
    if payload_frame is not None:
        payload, fit_robot, joint_fit_half = _fit_payload(robot, preps, vth, payload_frame)
        preps = [_prepare(fit_robot, g, fc) for g in logs]  # the payload's torque known from here on
    robot_in = robot
    robot = fit_robot
    est, eps, masks = _fit(robot, preps, vth, SATURATION)
    for j in range(n):  # the data must hold the motion the fit needs
        if masks[:, j].sum() < 50:
            raise LogError(
                f"joint {names[j]!r} moves faster than the velocity threshold {vth:.3g} rad/s "
                f"in {int(masks[:, j].sum())} samples: too few to identify it from (ftsmc excite designs such a motion)"
            )
    # the method's own uncertainty: the estimate's spread over other filters and thresholds the data allows
    spread = {k: np.zeros(n) for k in est}
    variants = [(preps, vth, 2.0 * SATURATION)] + [
        ([_prepare(robot, g, fc * f) for g in logs], vth, SATURATION) for f in CUTOFF_VARIANTS
        if fc * f < 0.45 * fs
    ]  # fmt: skip
    for vpreps, vvth, vsat in variants:
        other, _, _ = _fit(robot, vpreps, vvth, vsat)
        for k in est:
            spread[k] = np.maximum(spread[k], np.abs(other[k] - est[k]))
    # the block jackknife: the fit without each of JACKKNIFE_BLOCKS contiguous blocks of the samples (robust to
    # the samples' correlation and to what varies along the motion, as a formula of the residuals alone is not)
    total = sum(p.t.shape[0] for p in preps)
    edges = np.linspace(0, total, JACKKNIFE_BLOCKS + 1).astype(int)
    jack = []
    for b in range(JACKKNIFE_BLOCKS):
        drop = np.zeros(total, dtype=bool)
        drop[edges[b] : edges[b + 1]] = True
        jack.append(_fit(robot, preps, vth, SATURATION, drop)[0])
    V = np.vstack([p.v for p in preps])
    A = np.vstack([p.a for p in preps])
    Y = np.vstack([p.tau - p.rnea for p in preps])
    TAU = np.vstack([p.tau for p in preps])
    half = {k: np.zeros(n) for k in est}
    stat = {k: np.zeros(n) for k in est}
    cond, rms, trms, used = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n, dtype=int)
    warnings: list[str] = []
    for j in range(n):
        m = masks[:, j]
        X = _columns(A[m, j], V[m, j], eps[j])
        theta = np.array([est[k][j] for k in KEYS])
        e = Y[m, j] - X @ theta
        scale = np.maximum(np.linalg.norm(X, axis=0), 1e-300)
        cov = _newey_west(X / scale, e, lags) / np.outer(scale, scale)
        cond[j] = float(np.linalg.cond(X / scale))
        if not cond[j] < MAX_CONDITION:  # columns the motion does not tell apart (one direction only, say)
            cov = np.full_like(cov, np.inf)
        K = JACKKNIFE_BLOCKS
        for i, key in enumerate(KEYS):
            values = np.array([jk[key][j] for jk in jack])
            jack_se = math.sqrt((K - 1) / K * float(np.sum((values - values.mean()) ** 2)))
            stat[key][j] = max(Z95 * math.sqrt(max(float(cov[i, i]), 0.0)), T95_JACKKNIFE * jack_se)
            half[key][j] = math.hypot(stat[key][j], spread[key][j])
            if joint_fit_half is not None:  # the joint fit with the payload: its own spread counts too
                half[key][j] = max(half[key][j], float(joint_fit_half[key][j]))
        rms[j] = float(np.sqrt(np.mean(e**2)))
        trms[j] = float(np.sqrt(np.mean(TAU[m, j] ** 2)))
        used[j] = int(m.sum())
        for key, (unit, motion) in PARAMETERS.items():
            if half[key][j] > abs(est[key][j]):
                warnings.append(
                    f"{key} of {names[j]} is not excited: ±{half[key][j]:.3g} {unit} (95 %) is wider than the value "
                    f"{est[key][j]:.3g} {unit}; a log with {motion} on {names[j]} would measure it"
                )
    notes = [f"{g.name}: {note}" for g in logs for note in g.notes]
    ident = Identification(
        robot=robot_in,
        joint_names=names,
        estimate=est,
        interval=half,
        condition=cond,
        residual_rms=rms,
        torque_rms=trms,
        samples=used,
        cutoff=fc,
        velocity_threshold=vth,
        logs=[log_to_json(g) for g in logs],
        warnings=warnings,
        notes=notes,
        payload=payload,
        fit_robot=fit_robot,
    )
    for p in preps:
        ident.fits.append((p.t, p.tau, p.rnea + _joint_terms(robot, est, p.v, p.a) + est["offset"]))
    return ident


__all__ = [
    "FILTER_ORDER",
    "Identification",
    "PARAMETERS",
    "VELOCITY_THRESHOLD",
    "choose_cutoff",
    "identify",
    "rigid_body",
]
