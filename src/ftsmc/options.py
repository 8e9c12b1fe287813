"""The options of a closed-loop run, validated in one place.

:class:`RunOptions` holds what :func:`ftsmc.simulate` needs besides the robot, the law, the
reference, the disturbance and the initial state: horizon, step, start time, zero-order-hold
period, torque limits, measurement noise, logging and the divergence bound. A
:class:`~ftsmc.Scenario` builds one (its keys of the same names) and hands it to the simulator,
which builds one itself from its keyword arguments when called directly; either way these
checks run once per run and say ``NAME must …; got VALUE``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _validate as _v
from .errors import ParameterError
from .sensing import actuator_table, check_sample_rate, estimator_vector, sensing_table

#: the plants' engines a run can name, by name: each registers where it is defined (:func:`register_engine`;
#: :mod:`ftsmc.plants`), the one place its name is spelled
ENGINES: dict[str, Any] = {}
#: the engine a run takes unless it names one (Pinocchio's, :mod:`ftsmc.plants.pinocchio`)
DEFAULT_ENGINE = "pinocchio"


def register_engine(name: str, engine: Any) -> Any:
    """Register ``engine`` (an :class:`ftsmc.plants.Engine`) under ``name``, a name ``RunOptions.engine`` then
    takes; returns the engine. Its ``check_options``, where it has one, checks the options table of its name
    (``RunOptions.mujoco`` for ``"mujoco"``)."""
    if not isinstance(name, str) or not name.isidentifier():
        raise ParameterError("name", "be an engine's name (an identifier)", name)
    ENGINES[name] = engine
    return engine


def _limit_values(value: Any) -> float | tuple[float, ...] | str | None:
    if value is None or (isinstance(value, str) and value == "urdf"):
        return value
    if np.ndim(value) == 0:
        v = _v.real("torque_limit", value)
        if v <= 0:
            raise ParameterError("torque_limit", 'contain only limits > 0 [N·m] (or be "urdf")', value)
        return v
    arr = _v.vector("torque_limit", value, None, "limits [N·m]")
    if arr.size == 0 or np.any(arr <= 0):
        raise ParameterError("torque_limit", 'contain only limits > 0 [N·m] (or be "urdf")', arr.tolist())
    return tuple(float(x) for x in arr)


def _friction(f: Any) -> dict[str, Any]:
    if not isinstance(f, dict):
        raise ParameterError("friction", "be a table of viscous [N·m·s/rad], coulomb [N·m], smoothing [rad/s]", f)
    unknown = sorted(set(f) - {"viscous", "coulomb", "smoothing"})
    if unknown:
        raise ParameterError(
            f"friction.{unknown[0]}", "not be given (keys: viscous, coulomb, smoothing)", f[unknown[0]]
        )
    out: dict[str, Any] = {}
    for key, unit in (("viscous", "N·m·s/rad"), ("coulomb", "N·m")):
        v = f.get(key, 0.0)
        arr = np.atleast_1d(
            _v.vector(f"friction.{key}", v, None, f"coefficients [{unit}]")
            if np.ndim(v)
            else np.array([_v.real(f"friction.{key}", v)])
        )
        if arr.size == 0 or np.any(arr < 0):
            raise ParameterError(
                f"friction.{key}",
                f"contain only coefficients >= 0 [{unit}]",
                arr.tolist() if arr.size != 1 else float(arr[0]),
            )
        out[key] = [float(x) for x in arr]
    out["smoothing"] = _v.positive("friction.smoothing", f.get("smoothing", 1e-3))
    return out


@dataclass(frozen=True)
class RunOptions:
    """Time grid, sampling, limits, noise and logging of one run.

    Attributes:
        T: horizon [s] > 0.
        dt: RK4 step [s] > 0, at most ``T``, dividing ``T`` into whole steps (at most 1e12).
        t0: start time [s].
        control_period: zero-order-hold period [s], a whole multiple of ``dt``, at most ``T``;
            ``None`` evaluates the controller in every RK4 stage.
        torque_limit: ``|τ| ≤ limit`` [N·m], one value or one per joint, ``"urdf"`` for the
            plant's URDF effort limits, or ``None``.
        noise_std: ``(σ_q [rad], σ_q̇ [rad/s])`` ≥ 0 of Gaussian measurement noise, or ``None``.
        log_every: keep every k-th step (an integer ≥ 1; the last instant is always kept).
        max_abs_state: a joint position or velocity beyond this counts as divergence (> 0).
        friction: joint friction of the plant, unknown to the controller: a table of
            ``viscous`` [N·m·s/rad] ≥ 0 and ``coulomb`` [N·m] ≥ 0 (one number for every joint or
            one per joint) and ``smoothing`` [rad/s] > 0 (default 1e-3), giving
            ``τ_f = −viscous·q̇ − coulomb·tanh(q̇ / smoothing)``; or ``None``.
        delay: the controller sees the state measured this many control periods earlier (an
            integer ≥ 0; > 0 needs ``control_period``).
        sensing: what the law measures, or ``None`` (the state itself): a table with
            ``encoder_counts``, the joint encoders' counts per revolution (an integer in [4, 2^40]):
            the law reads each joint angle quantised to ``2π / encoder_counts`` rad (rounded to the
            nearest count, after any noise; the logged state is the true one); ``velocity``:
            ``"measured"`` (default) or a velocity estimator fed the measured angles
            (``"difference"``, ``"levant"``, ``"fixed_time"``) with its parameters beside it
            (:mod:`ftsmc.sensing`).
        actuator: the motors, unknown to the law, or ``None`` (the torque applied as commanded):
            ``bandwidth`` [Hz] of a first-order torque lag and ``slew_rate`` [N·m/s], one value or
            one per joint (:mod:`ftsmc.sensing`).
        engine: the plant's engine, one of :data:`ENGINES`: ``"pinocchio"`` (ftsmc's compiled loop over Pinocchio's
            ABA, the default), ``"mujoco"`` (MuJoCo's ``mj_step``, :mod:`ftsmc.plants.mujoco`; the extra
            ``ftsmc[mujoco]``) or ``"flexible"`` (:mod:`ftsmc.plants.flexible`). An engine with options of its own
            reads them from the field of its name, checked by the engine (its ``check_options``).
        mujoco: the MuJoCo engine's options, or ``None``: ``integrator`` (``"rk4"`` default,
            ``"implicitfast"``, ``"implicit"``, ``"euler"``), ``mjcf`` (an MJCF file as the plant),
            ``frictionloss`` (the description's Coulomb friction as MuJoCo's), ``contacts``.
        flexible: the flexible-joint plant's options (engine ``"flexible"``, :mod:`ftsmc.plants.flexible`;
            needed there): ``joint_stiffness`` [N·m/rad], ``damping`` [N·m·s/rad], ``rotor_inertia`` [kg·m²],
            ``motor_damping`` [N·m·s/rad] (each one number or one per joint) and ``measure`` (``"link"`` or
            ``"motor"``), :data:`ftsmc.plants.flexible.KEYS`.
    """

    T: float = 6.0
    dt: float = 1e-4
    t0: float = 0.0
    control_period: float | None = None
    torque_limit: float | tuple[float, ...] | str | None = None
    noise_std: tuple[float, float] | None = None
    log_every: int = 1
    max_abs_state: float = 1e6
    friction: dict[str, Any] | None = None
    delay: int = 0
    sensing: dict[str, Any] | None = None
    actuator: dict[str, Any] | None = None
    engine: str = DEFAULT_ENGINE
    mujoco: dict[str, Any] | None = None
    flexible: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        T = _v.positive("T", self.T)
        dt = _v.positive("dt", self.dt)
        set_("T", T)
        set_("dt", dt)
        set_("t0", _v.real("t0", self.t0))
        if dt > T:
            raise ParameterError("dt", f"be <= T = {T:g} s", self.dt)
        if T / dt > 1e12:
            raise ParameterError("dt", f"give at most 1e12 steps over T = {T:g} s", self.dt)
        n = int(round(T / dt))
        if abs(n * dt - T) > 1e-9 * max(T, 1.0):
            raise ParameterError("dt", f"divide T = {T:g} s into a whole number of steps", self.dt)
        if self.control_period is not None:
            cp = _v.positive("control_period", self.control_period)
            if cp > T:
                raise ParameterError("control_period", f"be <= T = {T:g} s", self.control_period)
            hold = int(round(cp / dt))
            if hold < 1 or abs(hold * dt - cp) > 1e-9 * cp:
                raise ParameterError("control_period", f"be a whole multiple of dt = {dt:g} s", self.control_period)
            set_("control_period", cp)
        set_("torque_limit", _limit_values(self.torque_limit))
        if self.noise_std is not None:
            ns = _v.vector("noise_std", self.noise_std, 2, "standard deviations (q, dq)")
            if np.any(ns < 0):
                raise ParameterError("noise_std", "contain only values >= 0", ns.tolist())
            set_("noise_std", (float(ns[0]), float(ns[1])))
        le = self.log_every
        if isinstance(le, bool) or not isinstance(le, (int, np.integer)) or le < 1:
            raise ParameterError("log_every", "be an integer >= 1", le)
        set_("log_every", int(le))
        set_("max_abs_state", _v.positive("max_abs_state", self.max_abs_state))
        if self.friction is not None:
            set_("friction", _friction(self.friction))
        dl = self.delay
        if isinstance(dl, bool) or not isinstance(dl, (int, np.integer)) or not 0 <= dl <= 10_000:
            raise ParameterError("delay", "be an integer in [0, 10000] [control periods]", dl)
        if dl and self.control_period is None:
            raise ParameterError("delay", "be 0 without a control_period (the delay counts control periods)", dl)
        set_("delay", int(dl))
        if self.sensing is not None:
            set_("sensing", sensing_table(self.sensing))
            check_sample_rate(self.sensing, self.sample_period)
        if self.actuator is not None:
            set_("actuator", actuator_table(self.actuator) or None)
        if not isinstance(self.engine, str) or self.engine not in ENGINES:
            raise ParameterError("engine", f"be one of {', '.join(map(repr, ENGINES))}", self.engine)
        for name, engine in ENGINES.items():  # an engine's own table (RunOptions.<its name>), checked by it
            table = getattr(self, name, None) if hasattr(engine, "check_options") else None
            if table is not None:
                if self.engine != name:
                    raise ParameterError(name, f'be given only with engine = "{name}"', table)
                set_(name, engine.check_options(table) or None)

    @property
    def sample_period(self) -> float:
        """The law's sample period, ``control_period`` (or ``dt`` without one), in seconds."""
        return self.hold * self.dt

    @property
    def velocity_estimator(self) -> tuple[int, list[float]]:
        """The loop's ``(code, parameters)`` of the velocity estimator (``(0, [])``: q̇ measured)."""
        return estimator_vector(self.sensing, self.sample_period)

    @property
    def zero_order_hold(self) -> bool:
        """Whether the law runs at the control rate, its torque held between samples: with a
        control period longer than ``dt``, a delay, a velocity estimator or an actuator model
        (otherwise it is evaluated in every RK4 stage)."""
        return self.hold > 1 or self.delay > 0 or self.velocity_estimator[0] != 0 or self.actuator is not None

    @property
    def encoder_step(self) -> float:
        """The encoders' resolution ``2π / encoder_counts`` [rad], 0 for no quantisation."""
        counts = (self.sensing or {}).get("encoder_counts")
        return 0.0 if counts is None else 2.0 * math.pi / counts

    @property
    def n_steps(self) -> int:
        """Number of RK4 steps, ``T / dt``."""
        return int(round(self.T / self.dt))

    @property
    def hold(self) -> int:
        """Steps per control period (1 without zero-order hold)."""
        return 1 if self.control_period is None else int(round(self.control_period / self.dt))

    @property
    def noise(self) -> tuple[float, float] | None:
        """``(σ_q, σ_q̇)`` when some noise is drawn, else ``None``."""
        if self.noise_std is None or not (self.noise_std[0] > 0 or self.noise_std[1] > 0):
            return None
        return self.noise_std

    def friction_of(self, nv: int) -> tuple[np.ndarray, np.ndarray, float] | None:
        """``(viscous, coulomb, smoothing)`` per joint of an ``nv``-joint plant, or ``None``."""
        if self.friction is None or not (any(self.friction["viscous"]) or any(self.friction["coulomb"])):
            return None
        out = []
        for key in ("viscous", "coulomb"):
            v = self.friction[key]
            if len(v) not in (1, nv):
                raise ParameterError(f"friction.{key}", f"have 1 value or one per joint ({nv})", v)
            out.append(np.full(nv, v[0]) if len(v) == 1 else np.asarray(v, float))
        return out[0], out[1], float(self.friction["smoothing"])

    def torque_limits(self, plant: Any) -> np.ndarray | None:
        """The per-joint limits [N·m] on ``plant`` (``"urdf"`` resolved to its effort limits)."""
        limit = self.torque_limit
        if limit is None:
            return None
        if limit == "urdf":
            effort = plant.limits()["effort"]
            missing = [n for n, e in zip(plant.joint_names, effort) if e is None]
            if missing:
                raise ParameterError(
                    "torque_limit",
                    f"be 'urdf' only for a plant whose description gives every joint "
                    f"an effort limit (none for {', '.join(map(repr, missing))})",
                    limit,
                )
            limit = effort
        return _v.vector("torque_limit", limit, plant.nv, "limits [N·m]", broadcast=True)


__all__ = [
    "DEFAULT_ENGINE",
    "ENGINES",
    "RunOptions",
    "register_engine",
]
