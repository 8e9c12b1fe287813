r"""Flexible joints: each joint an elastic transmission between its motor and its link (Spong, 1987), the plant of
geared arms whose harmonic drives twist under load — registered as the engine ``"flexible"``.

With the link angles ``q`` and the motor angles ``θ`` (reflected through the gear):

.. math::

    M(q)\,\ddot q + C(q, \dot q)\,\dot q + g(q) &= K(\theta - q) + D(\dot\theta - \dot q) + d - \tau_f(\dot q) \\
    B\,\ddot\theta + K(\theta - q) + D(\dot\theta - \dot q) + D_m \dot\theta &= \tau

``M``, ``C``, ``g`` are the plant-side robot's rigid bodies without its rotor inertia (its armature moves to the
motor side as ``B``, or ``flexible.rotor_inertia`` gives ``B`` in its place), ``K`` the joints' stiffness
(``flexible.joint_stiffness``), ``D`` the transmissions' damping, ``D_m`` the motors' viscous friction, ``d`` the
run's disturbance and ``τ_f`` the joint friction the rigid plant applies (the description's damping and friction
and ``RunOptions.friction``, on the link side as there). ``τ`` is the law's torque (after its limits, sensing and
motors, as on every plant). The law measures the link side (``q, q̇``) or, with ``flexible.measure = "motor"``,
the motor side (``θ, θ̇``: the motor encoders of most arms).

A run starts at rest in equilibrium: ``θ(0) = q0 + K⁻¹ g(q0)`` and ``θ̇(0) = q̇0`` (the springs hold the links
against gravity). The compiled loop's RK4 advances the ``4 nv`` states and the law's (``src/cpp/plants/
flexible.hpp``); the motor side is logged as ``Result.motor_q`` and ``Result.motor_dq``. A step RK4 cannot take
through the transmissions' oscillation (its fastest mode, linearised at the start) is refused before the run,
with the step that would. ``tests/flexible_oracle.py`` is the second implementation, in Python.
"""

from __future__ import annotations

import math
from typing import Any, Callable, NamedTuple

import numpy as np

from .. import _compiled
from .. import _validate as _v
from ..errors import ParameterError
from ..options import register_engine
from ..robots import MAX_STIFFNESS, Robot
from .engine import Batch, Logged, engine_table

#: the keys of ``RunOptions.flexible`` (the flexible-joint plant, :mod:`ftsmc.plants.flexible`)
KEYS = {
    "joint_stiffness": (
        "the transmissions' stiffness K [N·m/rad] > 0: one number, or one per joint (default: the arm file's "
        "joint_stiffness; one of the two is needed)"
    ),
    "damping": "the transmissions' damping D [N·m·s/rad] >= 0: one number or one per joint (default 0)",
    "rotor_inertia": (
        "the motors' rotor inertia B [kg·m²] > 0 on the motor side: one number or one per joint (default: the "
        "plant's armature; either way the link side holds none)"
    ),
    "motor_damping": "the motors' viscous friction D_m [N·m·s/rad] >= 0: one number or one per joint (default 0)",
    "measure": '"link" (default: the law reads q, q̇) or "motor" (the law reads the motor side θ, θ̇)',
}
#: the flexible plant's numbers: their unit, whether 0 is allowed, their largest value
RANGES = {
    "joint_stiffness": ("N·m/rad", False, MAX_STIFFNESS),
    "damping": ("N·m·s/rad", True, 1e6),
    "rotor_inertia": ("kg·m²", False, 1e6),
    "motor_damping": ("N·m·s/rad", True, 1e6),
}


def check_options(table: Any) -> dict[str, Any]:
    """``RunOptions.flexible`` checked: a table of :data:`KEYS`, each joint vector a tuple of floats."""
    out: dict[str, Any] = {}
    for key, value in engine_table(FlexibleEngine.name, table, KEYS):
        if key == "measure":
            if value not in ("link", "motor"):
                raise ParameterError("flexible.measure", 'be "link" or "motor"', value)
            out[key] = value
            continue
        name, (unit, zero, top) = f"flexible.{key}", RANGES[key]
        arr = np.atleast_1d(
            _v.vector(name, value, None, f"values [{unit}]") if np.ndim(value) else _v.real(name, value)
        )
        positive = not zero
        if arr.size == 0 or not np.all((arr > 0) if positive else (arr >= 0)) or not np.all(arr <= top):
            rng = f"in (0, {top:g}]" if positive else f"in [0, {top:g}]"
            raise ParameterError(
                name, f"contain only values {rng} [{unit}]", arr.tolist() if arr.size != 1 else float(arr[0])
            )
        out[key] = tuple(float(x) for x in arr)
    return out


class Transmission(NamedTuple):
    """The flexible plant's numbers per joint: stiffness ``K`` [N·m/rad], transmission damping ``D`` [N·m·s/rad],
    rotor inertia ``B`` [kg·m²], motor friction ``D_m`` [N·m·s/rad]; ``motor``: the law reads the motor side."""

    K: np.ndarray
    D: np.ndarray
    B: np.ndarray
    D_m: np.ndarray
    motor: bool


def transmission(robot: Robot, options: dict[str, Any]) -> Transmission:
    """The plant's numbers per joint from ``RunOptions.flexible`` (checked there) on ``robot``: ``K``, ``D``,
    ``B``, ``D_m`` (nv each) and ``motor`` (the law measures the motor side); each option one value for every
    joint or one per joint; the stiffness the arm file's (:attr:`Robot.joint_stiffness`) and the rotor inertia
    the robot's armature unless given."""
    nv = robot.nv

    def joints(key: str, default: np.ndarray | None) -> np.ndarray:
        v = options.get(key)
        if v is None:
            assert default is not None  # the stiffness: given, or the arm file's (checked above)
            return default
        if len(v) not in (1, nv):
            raise ParameterError(f"flexible.{key}", f"have 1 value or one per joint ({nv})", list(v))
        return np.full(nv, v[0]) if len(v) == 1 else np.asarray(v, dtype=float)

    if options.get("joint_stiffness") is None and robot.joint_stiffness is None:
        raise ParameterError(
            "flexible.joint_stiffness",
            "be given (the transmissions' stiffness [N·m/rad] > 0: one number or one per joint), in the run's "
            "flexible options or the arm file's joint_stiffness",
            None,
        )
    B = joints("rotor_inertia", robot.armature)
    missing = [name for name, b in zip(robot.joint_names, B) if not b > 0]
    if missing:
        raise ParameterError(
            "flexible.rotor_inertia",
            f"be given (values > 0 [kg·m²]) for a plant whose joints have no rotor inertia of their own ("
            f"{', '.join(map(repr, missing))}: armature 0); or give the arm its armature (an arm file or a sidecar)",
            None,
        )
    zeros = np.zeros(nv)
    return Transmission(
        joints("joint_stiffness", robot.joint_stiffness),
        joints("damping", zeros),
        B,
        joints("motor_damping", zeros),
        options.get("measure", "link") == "motor",
    )


def link_side(robot: Robot) -> Robot:
    """``robot`` without its rotor inertia (its links alone: the flexible plant's link side), kept on it (rebuilt
    when its model changed: Pinocchio's ``==``)."""
    held = robot.__dict__.get("_flexible_link")
    if held is not None and held[0] == robot.model:
        return held[1]
    model = robot.model.copy()
    model.armature = np.zeros(model.nv)
    link = Robot(model, f"{robot.name} (links)", dict(robot.source), robot.end_effector)
    robot.__dict__["_flexible_link"] = (robot.model.copy(), link)
    return link


def motor_start(robot: Robot, K: np.ndarray, Q0: np.ndarray, DQ0: np.ndarray) -> np.ndarray:
    """Each run's motor states at the start, ``[θ, θ̇]`` (B, 2 nv): ``θ = q0 + K⁻¹ g(q0)``, ``θ̇ = q̇0``."""
    return np.concatenate([Q0 + np.stack([robot.gravity(q) for q in Q0]) / K, DQ0], axis=1)


#: where RK4's stability region meets the imaginary axis (|λ dt| = 2√2: an undamped oscillation)
RK4_IMAGINARY = 2.0 * math.sqrt(2.0)


def _rk4_stable(z: np.ndarray) -> bool:
    """Whether RK4's amplification ``1 + z + z²/2 + z³/6 + z⁴/24`` is at most 1 in modulus at every ``z``."""
    R = 1.0 + z + z**2 / 2.0 + z**3 / 6.0 + z**4 / 24.0
    return bool(np.all(np.abs(R) <= 1.0 + 1e-9))


def check_step(robot: Robot, link: Robot, numbers: Transmission, Q0: np.ndarray, dt: float) -> None:
    """Refuse a step RK4 cannot take through the transmissions: the eigenvalues ``λ`` of the plant linearised
    at each start (springs, dampers and inertias; the links' ``M(q0)``, gravity's slope left out) with
    ``|R(λ dt)| > 1`` for RK4's amplification ``R``, named with the joint of the fastest mode and the largest
    step that takes it."""
    nv = robot.nv
    K, D, B, Dm = numbers.K, numbers.D, numbers.B, numbers.D_m
    Kt = np.block([[np.diag(K), -np.diag(K)], [-np.diag(K), np.diag(K)]])
    Dt = np.block([[np.diag(D), -np.diag(D)], [-np.diag(D), np.diag(D + Dm)]])
    worst: tuple[float, np.ndarray, int] | None = None
    for q in np.unique(Q0, axis=0)[:16]:
        Minv = np.zeros((2 * nv, 2 * nv))
        Minv[:nv, :nv] = np.linalg.inv(link.mass_matrix(q))
        Minv[nv:, nv:] = np.diag(1.0 / B)
        A = np.block([[np.zeros((2 * nv, 2 * nv)), np.eye(2 * nv)], [-Minv @ Kt, -Minv @ Dt]])
        lam, vec = np.linalg.eig(A)
        fast = np.abs(lam) > 1e-6 * np.max(np.abs(lam))  # the transmissions' modes (not the links' free motion)
        lam, vec = lam[fast], vec[:, fast]
        if _rk4_stable(lam * dt):
            continue
        lo, hi = 0.0, dt  # the largest stable step, by bisection on the amplification
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _rk4_stable(lam * mid) else (lo, mid)
        k = int(np.argmax(np.abs(lam)))
        if worst is None or lo < worst[0]:
            worst = (lo, lam, int(np.argmax(np.abs(vec[: 2 * nv, k])) % nv))
    if worst is None:
        return
    step, lam, j = worst
    digits = 10.0 ** (math.floor(math.log10(step)) - 2)
    step = math.floor(step / digits) * digits  # three digits, rounded down: the step said is one that runs
    omega = float(np.max(np.abs(lam)))
    raise ParameterError(
        "dt",
        f"be <= {step:.3g} s for RK4 to step through the flexible joints: their fastest mode ({robot.joint_names[j]}, "
        f"stiffness {K[j]:g} N·m/rad, rotor inertia {B[j]:g} kg·m²) oscillates at {omega:.4g} rad/s "
        f"({omega / (2 * math.pi):.4g} Hz); use a smaller dt, or a lower flexible.joint_stiffness",
        dt,
    )


class FlexibleEngine:
    """The engine ``"flexible"``: RK4 over the flexible-joint model (module docstring) in the compiled loop, the
    link side by Pinocchio's ABA of the plant's links."""

    name = "flexible"

    @staticmethod
    def check_options(table: Any) -> dict[str, Any]:
        return check_options(table)

    @staticmethod
    def describe(meta: dict[str, Any]) -> str:
        """``(stiffness 1e+04 N·m/rad, the law reads the link side)``."""
        fl = meta.get("flexible") or {}
        K = fl.get("joint_stiffness")
        stiffness = (
            "the arm file's stiffness"
            if K is None
            else f"stiffness {min(K):.3g}" + ("" if min(K) == max(K) else f"–{max(K):.3g}") + " N·m/rad"
        )
        return f"({stiffness}, the law reads the {fl.get('measure', 'link')} side)"

    def run(self, batch: Batch, progress: Any, threads: int, on_diverged: Callable[..., Any]) -> Logged:
        robot, nv = batch.robot, batch.robot.nv
        numbers = transmission(robot, batch.options.flexible or {})
        link = link_side(robot)  # the rotor inertia is the motor side's (B), never the links'
        check_step(robot, link, numbers, batch.Q0, batch.options.dt)
        params = (*numbers.K, *numbers.D, *numbers.B, *numbers.D_m, 1.0 if numbers.motor else 0.0)
        plant = _compiled.CompiledPlant(
            _compiled.module().PLANT_FLEXIBLE,
            link,
            tuple(float(x) for x in params),
            motor_start(link, numbers.K, batch.Q0, batch.DQ0),
            (("motor_q", slice(0, nv)), ("motor_dq", slice(nv, 2 * nv))),
        )
        return Logged(*_compiled.integrate(batch, progress, threads, on_diverged, plant))


ENGINE = register_engine(FlexibleEngine.name, FlexibleEngine())

__all__ = [
    "ENGINE",
    "FlexibleEngine",
    "Transmission",
    "check_step",
    "link_side",
    "motor_start",
    "transmission",
]
