r"""The closed loop: fixed-step RK4 over ``[q, q̇, x_c]``, returning a :class:`~ftsmc.results.Result`.

The plant's forward dynamics come from Pinocchio's ``aba``; the controller is evaluated
inside every RK4 stage (continuous control), or, with ``control_period``, once per period
with its torque held (zero-order hold) and its states advanced at the control rate by
forward Euler, as a sampled-data controller on hardware would.

One integrator runs every law: the compiled loop (:mod:`ftsmc._compiled`, C++ over Pinocchio's
C++), which calls a compiled law's kernel through its C entry and a Python law or a disturbance
that depends on the state through callbacks. This module validates a job, hands it to the loop and
makes the results.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from . import _compiled
from . import _validate as _v
from .controllers.base import Controller, guarded_first_call
from .controllers.python_law import PythonLaw
from .disturbances import as_disturbance
from .errors import FtsmcError, ParameterError, ShapeError, SimulationDivergedError
from .options import DEFAULT_ENGINE, ENGINES, RunOptions
from .plants import Batch, Friction, Logged
from .plants import mujoco as mujoco_plant
from .references import is_plan, plan_reference, sample_reference
from .results import OPTIONAL_ARRAYS, Result
from .robots import Robot
from .verdict import RK4_STABILITY, batch_warnings


def _shallow(x: Any) -> Any:
    return dict(x) if isinstance(x, dict) else x


def _describe(obj: Any) -> Any:
    to_dict = getattr(obj, "to_dict", None)
    return to_dict() if callable(to_dict) else repr(obj)


def simulate(
    plant: Robot,
    controller: Any,
    reference: Any,
    q0: Any,
    dq0: Any = None,
    *,
    T: float = 6.0,
    dt: float = 1e-4,
    disturbance: Any = None,
    t0: float = 0.0,
    control_period: float | None = None,
    torque_limit: Any = None,
    noise_std: tuple[float, float] | None = None,
    seed: int = 0,
    log_every: int = 1,
    max_abs_state: float = 1e6,
    progress: bool | Callable[[int, int], None] = False,
    meta: dict[str, Any] | None = None,
    memory_budget: float | None = None,
    friction: dict[str, Any] | None = None,
    delay: int = 0,
    sensing: dict[str, Any] | None = None,
    actuator: dict[str, Any] | None = None,
    engine: str = DEFAULT_ENGINE,
    mujoco: dict[str, Any] | None = None,
    flexible: dict[str, Any] | None = None,
    options: RunOptions | None = None,
) -> Result:
    r"""Run the closed loop ``M(q)q̈ + C(q,q̇)q̇ + G(q) = τ + d`` with fixed-step RK4.

    Args:
        plant: the true robot (integrated with ``aba``).
        controller: a compiled law (a :class:`~ftsmc.controllers.Controller`, holding the nominal
            model), or any Python callable ``law(t, q, dq, ref) -> tau`` (a law with its own states:
            see :class:`~ftsmc.controllers.PythonLaw`), called back from the loop.
        reference: callable ``t -> (qd, q̇d, q̈d)`` with ``nv`` joints.
        q0: initial joint positions [rad], ``nv`` values.
        dq0: initial joint velocities [rad/s] (default zeros).
        T: horizon [s] > 0.
        dt: RK4 step [s] > 0, at most ``T``, dividing ``T``.
        disturbance: ``None``, ``"paper"``, a table such as ``{"kind": "sinusoid", "amplitude":
            [1, 0.5], "frequency": 2}`` or ``{"kind": "step", "amplitude": 5, "t0": 1, "duration":
            0.05}`` (:mod:`ftsmc.disturbances`), or a callable ``d(t, q, q̇)`` [N·m].
        t0: start time [s].
        control_period: zero-order-hold period [s], an integer multiple of ``dt``; ``None``
            evaluates the controller in every RK4 stage.
        torque_limit: symmetric saturation ``|τ| ≤ limit`` [N·m], scalar or per joint, or ``"urdf"``
            for the plant's URDF effort limits.
        noise_std: ``(σ_q [rad], σ_q̇ [rad/s])`` of Gaussian measurement noise, seeded by ``seed``,
            drawn once per step (or per control period).
        log_every: keep every k-th step (the last instant is always kept).
        max_abs_state: a joint position or velocity beyond this counts as divergence.
        progress: ``True`` for a tqdm bar, or a callback ``(step, n_steps)``.
        meta: extra JSON-serialisable data stored with the result.
        memory_budget: the most the logs may take [bytes] (default ``$FTSMC_MEMORY_BUDGET`` or 2 GB);
            a larger job is refused before it starts.
        friction: the plant's joint friction, unknown to the controller: ``{"viscous": [N·m·s/rad],
            "coulomb": [N·m], "smoothing": [rad/s]}`` (:class:`~ftsmc.options.RunOptions`).
        delay: the controller sees the joint state of this many control periods before (needs
            ``control_period``).
        sensing: what the law measures: ``{"encoder_counts": N}`` quantises the joint angles it reads
            to ``2π/N`` rad; ``{"velocity": "fixed_time", "lipschitz": L}`` (or ``"difference"``,
            ``"levant"``) feeds it a velocity estimated from those angles (:mod:`ftsmc.sensing`).
        actuator: the motors, unknown to the law: ``{"bandwidth": Hz, "slew_rate": N·m/s}``
            (:mod:`ftsmc.sensing`).
        engine: the plant's engine, ``"pinocchio"`` (ftsmc's compiled loop), ``"mujoco"``
            (:mod:`ftsmc.plants.mujoco`, needs ``ftsmc[mujoco]``) or ``"flexible"`` (joints with elastic
            transmissions, :mod:`ftsmc.plants.flexible`).
        mujoco: the MuJoCo engine's options (``integrator``, ``mjcf``, ``frictionloss``, ``contacts``;
            :class:`~ftsmc.options.RunOptions`).
        flexible: the flexible-joint plant's options (``joint_stiffness``, ``damping``, ``rotor_inertia``,
            ``motor_damping``, ``measure``; :class:`~ftsmc.options.RunOptions`).
        options: a :class:`~ftsmc.options.RunOptions` in place of ``T, dt, t0, control_period,
            torque_limit, noise_std, log_every, max_abs_state, friction, delay`` (what a Scenario passes).

    Returns:
        the :class:`Result`.

    Raises:
        ShapeError: ``q0``/``dq0`` of the wrong length (``expected 6 joint values, got 3``).
        ParameterError: a bad step, horizon, period, limit or noise level.
        SimulationDivergedError: the state stopped being finite or exceeded ``max_abs_state``.
    """
    out = simulate_batch(
        plant,
        [controller],
        reference,
        [q0],
        None if dq0 is None else [dq0],
        T=T,
        dt=dt,
        disturbance=disturbance,
        t0=t0,
        control_period=control_period,
        torque_limit=torque_limit,
        noise_std=noise_std,
        seeds=[seed],
        log_every=log_every,
        max_abs_state=max_abs_state,
        progress=progress,
        meta=meta,
        memory_budget=memory_budget,
        friction=friction,
        delay=delay,
        sensing=sensing,
        actuator=actuator,
        engine=engine,
        mujoco=mujoco,
        flexible=flexible,
        options=options,
        _single=True,
    )
    if isinstance(out[0], BaseException):
        raise out[0]
    return out[0]


def simulate_batch(
    plant: Robot,
    controllers: Controller | Sequence[Controller],
    reference: Any,
    q0s: Any,
    dq0s: Any = None,
    *,
    T: float = 6.0,
    dt: float = 1e-4,
    disturbance: Any = None,
    t0: float = 0.0,
    control_period: float | None = None,
    torque_limit: Any = None,
    noise_std: tuple[float, float] | None = None,
    seeds: Sequence[int] | None = None,
    log_every: int = 1,
    max_abs_state: float = 1e6,
    progress: bool | Callable[[int, int], None] = False,
    threads: int = 1,
    meta: dict[str, Any] | None = None,
    memory_budget: float | None = None,
    friction: dict[str, Any] | None = None,
    delay: int = 0,
    sensing: dict[str, Any] | None = None,
    actuator: dict[str, Any] | None = None,
    engine: str = DEFAULT_ENGINE,
    mujoco: dict[str, Any] | None = None,
    flexible: dict[str, Any] | None = None,
    options: RunOptions | None = None,
    _single: bool = False,
) -> list[Result | SimulationDivergedError]:
    r"""Advance many runs together: one initial state and one controller (parameter set) per run.

    All runs share the plant, the reference, the disturbance and the options of :func:`simulate`;
    the runs' controllers must be of one kind on one nominal model. Each result is bitwise the
    result of the same run through :func:`simulate` (the tests check it). A compiled law's runs
    are spread over ``threads`` threads; a Python law runs on one (it holds the GIL).

    Args:
        controllers: one controller per run, or one for all runs.
        q0s: ``(B, nv)`` initial positions [rad]; dq0s: ``(B, nv)`` velocities (default zeros).
        seeds: noise seed per run (default ``0, 1, …``; a single run uses ``seed``).
        threads: threads across runs (a compiled law's).
        Other arguments: as :func:`simulate`.

    Returns:
        one entry per run: its :class:`Result`, or the :class:`SimulationDivergedError` that
        stopped it (the other runs go on).
    """
    if not isinstance(plant, Robot):
        raise _v.ParameterTypeError("plant", "an ftsmc.Robot", plant)
    Q0, DQ0 = _starts(plant, q0s, dq0s, _single)
    controllers = _checked_controllers(plant, controllers, Q0.shape[0])
    given = dict(T=T, dt=dt, t0=t0, control_period=control_period, torque_limit=torque_limit, noise_std=noise_std,
                 log_every=log_every, max_abs_state=max_abs_state, friction=friction, delay=delay, sensing=sensing,
                 actuator=actuator, engine=engine, mujoco=mujoco, flexible=flexible)  # fmt: skip
    options = _run_options(plant, reference, options, given)
    batch, job = _batch(plant, controllers, reference, Q0, DQ0, options, disturbance, seeds, threads, memory_budget)

    def diverged(ctrl, t, y, r, big):
        return _diverged_error(plant, ctrl, t, options.dt, y, r, big, options.max_abs_state, batch.mjcf, Q0[0])

    logged = ENGINES[options.engine].run(batch, progress, int(threads), diverged)
    return _results(batch, logged, job, meta)


def _starts(plant: Robot, q0s: Any, dq0s: Any, single: bool) -> tuple[np.ndarray, np.ndarray]:
    """The runs' starts ``(Q0, DQ0)``, (B, nv) each, checked against the plant's joints."""
    nv = plant.nv
    if not isinstance(plant, Robot):
        raise _v.ParameterTypeError("plant", "an ftsmc.Robot", plant)
    nv = plant.nv
    if single:
        Q0 = plant.check_q(q0s[0], "q0")[None, :]
        DQ0 = np.zeros((1, nv)) if dq0s is None else plant.check_q(dq0s[0], "dq0")[None, :]
    else:
        try:
            Q0 = np.array(q0s, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise _v.ParameterTypeError("q0s", f"an array of shape (runs, {nv}) of real numbers", q0s) from None
        if Q0.ndim != 2:
            raise ShapeError("q0s", f"an array of shape (runs, {nv})", f"shape {Q0.shape}", "")
        if Q0.shape[0] < 1:
            raise ShapeError("q0s", "at least 1", 0, "initial states")
        for b in range(Q0.shape[0]):
            plant.check_q(Q0[b], f"q0s[{b}]")
        if dq0s is None:
            DQ0 = np.zeros_like(Q0)
        else:
            try:
                DQ0 = np.array(dq0s, dtype=float)
            except (TypeError, ValueError, OverflowError):
                raise _v.ParameterTypeError("dq0s", f"an array of shape (runs, {nv})", dq0s) from None
            if DQ0.shape != Q0.shape:
                raise ShapeError("dq0s", f"shape {Q0.shape}", f"shape {DQ0.shape}", "")
            for b in range(DQ0.shape[0]):
                plant.check_q(DQ0[b], f"dq0s[{b}]")
    return Q0, DQ0


def _checked_controllers(plant: Robot, controllers: Any, B: int) -> list[Any]:
    """One controller per run (one given: the same for all), of one kind on one nominal model with the plant's
    joints; a callable law wrapped as a :class:`PythonLaw`."""
    nv = plant.nv
    if isinstance(controllers, (Controller, PythonLaw)) or (
        callable(controllers) and not isinstance(controllers, (list, tuple))
    ):
        controllers = [controllers] * B
    if isinstance(controllers, (str, bytes)) or not isinstance(controllers, Sequence):
        raise _v.ParameterTypeError(
            "controllers",
            "a controller, a callable law(t, q, dq, ref) -> tau, or a list of them (one per run)",
            controllers,
        )
    controllers = [c if isinstance(c, Controller) else PythonLaw.wrap(c) for c in controllers]
    if len(controllers) != B:
        raise ShapeError("controllers", f"{B} (one per initial state)", len(controllers), "controllers")
    c0 = controllers[0]
    for c in controllers:
        if isinstance(c, Controller):
            if c.nv != nv:
                raise ShapeError("controller", f"a controller for {nv} joints (the plant's)", f"one for {c.nv}", "")
            if type(c) is not type(c0) or c.nominal.model is not c0.nominal.model:
                raise _v.ParameterError(
                    "controllers", "be of one kind on one nominal model (simulate_batch)", type(c).__name__
                )
            if c.model_terms != c0.model_terms or c._p.size != c0._p.size:
                raise _v.ParameterError(
                    "controllers",
                    "need the same model terms and parameter vector (e.g. one adaptation mode) in one batch",
                    f"{c.params!r}",
                )
            if c.nominal.nq != plant.nq or not np.array_equal(c.nominal._cont, plant._cont):
                raise _v.ParameterError(
                    "controller",
                    "hold a nominal model with the plant's joints (the same continuous joints)",
                    c.nominal.name,
                )
        elif not isinstance(c0, PythonLaw) or c.n_states != c0.n_states:
            raise _v.ParameterError(
                "controllers",
                "be all compiled laws of one kind, or all Python laws with the same n_states (simulate_batch)",
                repr(c),
            )
    return controllers


def _run_options(plant: Robot, reference: Any, options: RunOptions | None, given: dict[str, Any]) -> RunOptions:
    """The run's options: ``options``, or the keywords ``given`` (never both); the reference checked against the
    plant's joints."""
    nv = plant.nv
    ref_nv = getattr(reference, "nv", nv)
    if not callable(reference) and not is_plan(reference):
        raise _v.ParameterTypeError("reference", "callable as reference(t) -> (qd, dqd, ddqd)", reference)
    if ref_nv != nv and ref_nv is not None:
        raise ShapeError("reference", f"{nv} joints (the plant's)", f"one of {ref_nv}", "")
    if options is None:
        options = RunOptions(**given)
    elif not isinstance(options, RunOptions):
        raise _v.ParameterTypeError("options", "an ftsmc.RunOptions", options)
    else:  # one source of a run's options: an options object, or the keywords, never both silently
        both = [k for k, v in given.items() if not _is_default(v, _RUN_DEFAULTS[k])]
        if both:
            raise _v.ParameterError(
                "options",
                f"be given alone (it holds {', '.join(_RUN_DEFAULTS)}); also given: {', '.join(both)}; pass "
                "options=dataclasses.replace(options, ...) to change a field",
                type(options).__name__,
            )
    return options


@dataclass(frozen=True)
class _Job:
    """What the results of a batch need besides it and what was logged: the seeds, the friction's step check,
    the description's joint dynamics."""

    seeds: list[int]
    friction_step: Any
    joint_dynamics: dict[str, Any]


def _batch(plant, controllers, reference, Q0, DQ0, options, disturbance, seeds, threads, memory_budget):
    """The engine's :class:`~ftsmc.plants.Batch` (the reference planned, the limits, the law's first states, the
    friction, the noise generators, the logged steps) and the :class:`_Job` its results need, every check said
    before anything runs."""
    nv, B = plant.nv, Q0.shape[0]
    dt, t0, n_steps, log_every = options.dt, options.t0, options.n_steps, options.log_every
    limit = options.torque_limits(plant)
    mjcf_plant = None
    if options.engine == mujoco_plant.MujocoEngine.name and (options.mujoco or {}).get("mjcf"):
        # the user's MJCF is the plant: its actuators' limits are the run's (the loop clips and logs there), its
        # joints' dynamics are what the record says
        mjcf_plant = mujoco_plant.read_mjcf(Path(options.mujoco["mjcf"]), plant)
        mj_limit = np.array([np.inf if x is None else x for x in mjcf_plant.torque_limit], dtype=float)
        if np.any(np.isfinite(mj_limit)):
            limit = mj_limit if limit is None else np.minimum(limit, mj_limit)
    if is_plan(reference):  # waypoints, a Cartesian path: planned from the runs' own start
        if not (np.all(Q0 == Q0[0]) and np.all(DQ0 == DQ0[0])):
            raise _v.ParameterError(
                "reference",
                f"be planned from one start: a {getattr(reference, 'kind', 'planned')} reference starts from the run's "
                "q0 and dq0, and these runs start from different ones (run them one by one)",
                getattr(reference, "kind", type(reference).__name__),
            )
        planner = controllers[0].nominal if isinstance(controllers[0], Controller) else plant
        reference = plan_reference(reference, planner, Q0[0], DQ0[0], t0)
    if seeds is None:
        seeds = list(range(B))
    seeds = list(seeds)
    if len(seeds) != B:
        raise ShapeError("seeds", B, len(seeds), "seeds")
    for sd in seeds:
        if isinstance(sd, bool) or not isinstance(sd, (int, np.integer)) or sd < 0:
            raise ParameterError("seed", "be an integer >= 0", sd)
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise ParameterError("threads", "be an integer >= 1", threads)
    dist = as_disturbance(disturbance)
    _compiled.module()  # a missing or stale build is said before anything runs
    # each run's noise generator (made only for noise: a generator costs ~20 µs, a sweep's runs are short)
    rngs = [np.random.default_rng(sd) for sd in seeds] if options.noise is not None else None

    nc = controllers[0].n_states
    ref0 = reference(t0)
    XC0 = np.zeros((B, nc))
    for b, c in enumerate(controllers):
        xc = np.asarray(c.initial_state(t0, Q0[b].copy(), DQ0[b].copy(), ref0), dtype=float)
        if xc.shape != (nc,):
            raise ShapeError("controller.initial_state", nc, xc.shape, "states")
        XC0[b] = xc

    if isinstance(controllers[0], Controller):  # a plug-in's kernel once with bounds checks, before the loop
        r0 = sample_reference(reference, np.array([t0]), nv)[0]
        guarded_first_call(controllers[0], t0, np.concatenate([Q0[0], DQ0[0], XC0[0]]), r0)
    _v.check_log_size(n_steps, int(log_every), B, nv, nc, memory_budget)
    if n_steps * B >= _v.ESTIMATE_FROM_STEPS:  # a long job: its duration estimated from this machine's floor
        floor = _compiled.loop_for(plant, None, 1).floor_us(
            np.ascontiguousarray(plant.configuration(Q0[0])), np.zeros(nv), np.zeros(nv), 200
        )
        # the loop's step over the floor: ~1.5 for a compiled law, ~12 for a Python law (ftsmc bench)
        _v.check_duration(n_steps, B, int(threads), (1.5 if isinstance(controllers[0], Controller) else 12.0) * floor)
    log_idx = np.arange(0, n_steps + 1, log_every)
    if log_idx[-1] != n_steps:
        log_idx = np.append(log_idx, n_steps)
    option_friction = options.friction_of(nv)
    friction_step = None if option_friction is None else _friction_step(plant, option_friction, Q0, dt)
    joint_dynamics = plant.joint_dynamics()  # the description's, its friction's smoothing computed once
    smoothing = np.asarray(joint_dynamics["friction_smoothing"])
    _check_joint_damping(plant, smoothing, Q0, dt)
    joint_friction = _run_friction(plant, smoothing, option_friction)
    batch = Batch(plant, controllers, reference, dist, Q0, DQ0, XC0, options, limit, joint_friction, rngs, log_idx,
                  mjcf=mjcf_plant)  # fmt: skip
    return batch, _Job(seeds, friction_step, joint_dynamics)


def _results(
    batch: Batch, logged: Logged, job: _Job, meta: dict[str, Any] | None
) -> list[Result | SimulationDivergedError]:
    """Each run's :class:`Result` (its record in ``meta``, its warnings judged with the others'), or the error that
    stopped it."""
    plant, controllers, reference, dist, options = (
        batch.robot,
        batch.controllers,
        batch.reference,
        batch.disturbance,
        batch.options,
    )
    Q0, DQ0, limit, mjcf_plant = batch.Q0, batch.DQ0, batch.torque_limit, batch.mjcf
    seeds, friction_step, joint_dynamics = job.seeds, job.friction_step, job.joint_dynamics
    L_t, L_y, L_r, L_s, L_tau, L_v, dead = logged.t, logged.y, logged.r, logged.s, logged.tau, logged.v, logged.dead
    plant_states = logged.plant_states or {}
    nv = plant.nv
    T, dt, t0, control_period, log_every = options.T, options.dt, options.t0, options.control_period, options.log_every
    results: list[Result | SimulationDivergedError] = []
    # what every run shares, described once (each result gets its own top-level copy)
    joint_names, limits = plant.joint_names, plant.limits()
    ref_info, dist_info = _describe(reference), _describe(dist)
    for b, c in enumerate(controllers):
        if b in dead:
            results.append(dead[b])
            continue
        y = L_y[:, b]
        info = {
            "plant": {"name": plant.name, "source": plant.source, "nv": nv},
            "controller": _describe(c),
            "nominal": ({"name": c.nominal.name, "source": c.nominal.source} if isinstance(c, Controller) else None),
            "joint_names": list(joint_names),
            "limits": dict(limits),
            "reference": _shallow(ref_info),
            "disturbance": _shallow(dist_info),
            "q0": Q0[b].tolist(),
            "dq0": DQ0[b].tolist(),
            "T": T,
            "dt": dt,
            "t0": t0,
            "control_period": control_period,
            "torque_limit": None if limit is None else limit.tolist(),
            "noise_std": None if options.noise_std is None else list(options.noise_std),
            "seed": int(seeds[b]),
            "log_every": int(log_every),
            "state_names": c.state_names(),
            "state_units": list(getattr(c, "state_units", lambda: [""] * c.n_states)()),
            "friction": None if options.friction is None else dict(options.friction),
            "friction_step": None if friction_step is None else friction_step[b].tolist(),
            "joint_dynamics": _shallow(joint_dynamics if mjcf_plant is None else mjcf_plant.joint_dynamics),
            "engine": options.engine,
            "mujoco": None if options.mujoco is None else dict(options.mujoco),
            "flexible": None if options.flexible is None else dict(options.flexible),
            "sensing": None if options.sensing is None else dict(options.sensing),
            "actuator": None if options.actuator is None else dict(options.actuator),
            "delay": options.delay,
        }
        if mjcf_plant is not None:  # how the MJCF's joints stand for the robot's, and what was left out
            info["mjcf_plant"] = {
                "joints": list(mjcf_plant.matched),
                "pairing": mjcf_plant.pairing,
                "locked": list(mjcf_plant.locked),
                "notes": list(mjcf_plant.notes),
            }
        if callable(getattr(reference, "plan_info", None)):  # a planned reference: what the plan came to
            info["reference_plan"] = reference.plan_info()
        if meta:
            info["user"] = meta
        q, dq = y[:, :nv].copy(), y[:, nv : 2 * nv].copy()
        qd, dqd = L_r[:, 0].copy(), L_r[:, 1].copy()
        res = Result(
            t=L_t.copy(),
            q=q,
            dq=dq,
            qd=qd,
            dqd=dqd,
            e=q - qd,
            de=dq - dqd,
            s=L_s[:, b].copy(),
            tau=L_tau[:, b].copy(),
            xc=y[:, 2 * nv :].copy(),
            dq_est=None if L_v is None else L_v[:, b].copy(),
            meta=info,
        )
        for name, arr in plant_states.items():  # the plant's own states, as the engine names them
            if name not in OPTIONAL_ARRAYS:
                raise FtsmcError(f"the engine {options.engine!r} logged {name!r}, which is no array of a Result")
            setattr(res, name, arr[:, b].copy())
        results.append(res)
    ok = [r for r in results if isinstance(r, Result)]
    for res, warned in zip(ok, batch_warnings(ok)):  # judged together: one vectorised pass per check
        res.warnings = warned
    return results


def _run_friction(
    plant: Robot, smoothing2: np.ndarray, option: tuple[np.ndarray, np.ndarray, float] | None
) -> Friction | None:
    """The friction the loop applies (:class:`ftsmc.plants.Friction`), or ``None``: the run option's friction
    (``RunOptions.friction``) plus the plant's description — its joints' viscous damping added to the viscous
    part, its Coulomb friction as a second term smoothed per joint (``smoothing2``,
    :meth:`Robot.friction_smoothing`)."""
    D, F = plant.damping, plant.coulomb_friction
    if option is None and not (np.any(D > 0) or np.any(F > 0)):
        return None
    nv = plant.nv
    viscous = D + (option[0] if option is not None else 0.0)
    coulomb = option[1] if option is not None else np.zeros(nv)
    smoothing = option[2] if option is not None else 1.0
    if np.any(F > 0):
        return Friction(viscous, coulomb, smoothing, F, smoothing2)
    return Friction(viscous, coulomb, smoothing)


def _check_joint_damping(plant: Robot, smoothing: np.ndarray, Q0: np.ndarray, dt: float) -> None:
    """Refuse a step that RK4 cannot take through the plant's own joint damping and smoothed friction:
    the fastest decay rate ``λ`` of ``M⁻¹ (D + F/ε)`` at each start, with ``λ dt`` beyond RK4's
    stability limit on the real axis (a light joint with a stiff bearing: the xArm7's wrist without its
    rotor inertia), named with the joint and the step that resolves it."""
    D, F = plant.damping, plant.coulomb_friction
    G = D + np.where(F > 0, F / smoothing, 0.0)
    if not np.any(G > 0):
        return
    g = np.sqrt(G)
    worst = (0.0, 0, 0.0)
    for q in np.unique(Q0, axis=0)[:64]:
        M = plant.mass_matrix(q)
        A = g[:, None] * np.linalg.inv(M) * g[None, :]
        rates, vec = np.linalg.eigh(0.5 * (A + A.T))
        if rates[-1] > worst[0]:
            k = int(np.argmax(np.abs(vec[:, -1])))
            worst = (float(rates[-1]), k, float(M[k, k]))
    lam, j, inertia = worst
    if lam * dt > RK4_STABILITY:
        name = plant.joint_names[j] if len(plant.joint_names) == plant.nv else f"joint {j + 1}"
        raise ParameterError(
            "dt",
            f"be <= {RK4_STABILITY / lam:.3g} s for RK4 to step through the plant's joint damping: {name} has "
            f"{D[j]:g} N·m·s/rad (and {F[j]:g} N·m of friction) on an inertia of {inertia:.3g} kg·m² (rotor "
            f"{plant.armature[j]:g}), a decay rate of {lam:.3g} 1/s; use a smaller dt, or give the joint its "
            "rotor inertia (armature, in an arm file or a sidecar)",
            dt,
        )


def _friction_step(
    plant: Robot, friction: tuple[np.ndarray, np.ndarray, float], Q0: np.ndarray, dt: float
) -> np.ndarray:
    """Per run and joint, the friction's steepest slope over the joint's inertia times the step,
    ``(viscous + coulomb/smoothing) (M⁻¹(q0))_ii dt``: above RK4's stability limit on the real axis the
    step does not resolve the friction near zero velocity (the verdict's ``stiff_friction``)."""
    viscous, coulomb, smoothing = friction
    slope = np.asarray(viscous, dtype=float) + np.asarray(coulomb, dtype=float) / smoothing
    out = np.empty(Q0.shape)
    for b, q in enumerate(Q0):
        out[b] = slope * np.diag(np.linalg.inv(plant.mass_matrix(q))) * dt
    return out


def _is_default(value: Any, default: Any) -> bool:
    return value is default or (type(value) is type(default) and value == default)


#: the defaults of the run options simulate takes as keywords (an ``options=`` object replaces them all),
#: read off simulate_batch's signature: its keywords named as RunOptions' fields
_RUN_DEFAULTS = {
    f.name: inspect.signature(simulate_batch).parameters[f.name].default for f in dataclasses.fields(RunOptions)
}


#: the integrator (the tests put their reference loop here to compare the two)


def _diverged_error(
    plant, ctrl, t, dt, y, r, big, max_abs_state, mjcf_plant=None, q_start=None
) -> SimulationDivergedError:
    """The error of a run whose step from ``t`` (last finite state ``y``) left the finite or bounded states."""
    reason = (
        "the state is no longer finite"
        if math.isnan(big)
        else f"a state component reached {big:.3g} > max_abs_state = {max_abs_state:g}"
    )
    cause, remedy = _diagnose(plant, ctrl, t, y, r, dt, mjcf_plant, q_start)
    return SimulationDivergedError(t + dt, y, f"{reason}; {cause}", remedy)


#: a plant and a law's model whose joint inertias (the mass matrix's diagonal) differ by more than this factor
#: on a joint are named as the cause of a divergence before any advice on the step
MODEL_MISMATCH = 1.5


def _diagnose(
    plant: Robot,
    ctrl: Any,
    t: float,
    y: np.ndarray,
    r: np.ndarray,
    dt: float,
    mjcf_plant: Any = None,
    q_start: np.ndarray | None = None,
) -> tuple[str, str]:
    """``(cause, remedy)`` of a divergence, judged at the last finite state ``y`` at time ``t``: an
    ill-conditioned plant or nominal mass matrix, a control law whose output is no longer finite, a plant
    and a law's model whose joint inertias differ by more than :data:`MODEL_MISMATCH`, or else a step too
    large for the closed loop's fastest motion."""
    nv = plant.nv
    q, dq = y[:nv], y[nv : 2 * nv]
    models = [("plant", plant)] + ([("nominal model", ctrl.nominal)] if isinstance(ctrl, Controller) else [])
    for what, robot in models:
        ev = np.linalg.eigvalsh(robot.mass_matrix(q))
        cond = ev[-1] / ev[0] if ev[0] > 0 else math.inf
        if not cond < 1e12:
            return (
                f"the {what}'s mass matrix is singular or ill-conditioned at q = {np.round(q, 4).tolist()} "
                f"(condition number {cond:.3g})",
                "check the robot's inertias: a (nearly) massless or inertia-less link, or a joint axis through "
                "a point mass, makes q̈ = M⁻¹(τ − h) blow up whatever dt",
            )
    if isinstance(ctrl, Controller):
        # the law at the step's stage instants, from the last finite state: a non-finite output named
        # like a Python law's (law, instant, joint, value) before any advice on dt
        names = plant.joint_names if len(plant.joint_names) == nv else [f"joint {j + 1}" for j in range(nv)]
        states = ctrl.state_names()
        for tt in (t, t + 0.5 * dt, t + dt):
            with np.errstate(all="ignore"):
                try:
                    tau, dxc, _ = ctrl.outputs(tt, q, dq, (r[0], r[1], r[2]), y[2 * nv :])
                except (ArithmeticError, ValueError) as exc:
                    return (
                        f"the law {ctrl.kind!r} raised {type(exc).__name__}: {exc} at t = {tt:.6g} s from a finite "
                        "state",
                        "fix the law (or its parameters) for this state",
                    )
            out = np.concatenate([np.ravel(tau), np.ravel(dxc)])
            bad = np.flatnonzero(~np.isfinite(out))
            if bad.size:
                i = int(bad[0])
                what = (
                    f"τ of {names[i]}"
                    if i < nv
                    else f"ẋ_c of {states[i - nv] if i - nv < len(states) else f'state {i - nv}'}"
                )
                big = float(np.max(np.abs(np.concatenate([q, dq, y[2 * nv :]]))))
                if math.isnan(out[i]):
                    return (
                        f"the law {ctrl.kind!r} returned {what} = nan at t = {tt:.6g} s from a finite state "
                        f"(largest |state| {big:.3g})",
                        "fix the law's kernel (a 0/0, a log or a fractional power of a negative number, …) "
                        "or its parameters",
                    )
                return (
                    f"the law {ctrl.kind!r} returned {what} = {out[i]} at t = {tt:.6g} s: it overflowed (a huge "
                    f"error raised to a high power; largest |state| {big:.3g})",
                    "use smaller gains or exponents, set torque_limit, or start closer to the reference",
                )
        mismatch = _model_mismatch(plant, ctrl.nominal, q if q_start is None else q_start, mjcf_plant)
        if mismatch:
            return mismatch
        return (
            f"the controller asked for |τ| up to {np.max(np.abs(tau)):.3g} N·m, a motion too fast for RK4 at this step",
            f"use a smaller dt (now {dt:g} s), set torque_limit, or start closer to the reference",
        )
    return (
        "the Python law's torques drove the state out of bounds",
        f"use a smaller dt (now {dt:g} s), set torque_limit, or start closer to the reference",
    )


def _model_mismatch(plant: Robot, nominal: Robot, q: np.ndarray, mjcf_plant: Any) -> tuple[str, str] | None:
    """The joint whose inertia (mass matrix diagonal at ``q``) differs most between the plant (the robot, or the
    MJCF's compiled model) and the law's nominal model, where it differs by more than :data:`MODEL_MISMATCH`."""
    if mjcf_plant is not None:
        Mp, where = mujoco_plant.mass_diagonal(mjcf_plant, q), "the MJCF plant"
        arm_p = np.asarray(mjcf_plant.joint_dynamics["armature"], dtype=float)
    else:
        Mp, where, arm_p = np.diag(plant.mass_matrix(q)), "the plant", plant.armature
    Mn = np.diag(nominal.mass_matrix(q))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.maximum(Mp / Mn, Mn / Mp)
    if not np.any(ratio > MODEL_MISMATCH):
        return None
    j = int(np.nanargmax(ratio))
    name = plant.joint_names[j]
    return (
        f"{where} and the law's model differ: joint {name!r}'s inertia at q = {np.round(q, 4).tolist()} (the start) is "
        f"{Mp[j]:.4g} kg·m² in {where} and {Mn[j]:.4g} in the law's model (rotor inertia {arm_p[j]:.4g} and "
        f"{nominal.armature[j]:.4g} kg·m²), a factor {ratio[j]:.3g}",
        "give the law the plant's model (its rotor inertia and damping: ftsmc identify measures them) or the plant "
        "the law's (an MJCF's armature), or tune gains for the mismatch; a smaller dt does not help",
    )


__all__ = ["simulate", "simulate_batch"]
