r"""The closed loop: fixed-step RK4 over ``[q, q̇, x_c]``, returning a :class:`~ftsmc.results.Result`.

The plant's forward dynamics come from Pinocchio's ``aba``; the controller is evaluated
inside every RK4 stage (continuous control), or, with ``control_period``, once per period
with its torque held (zero-order hold) and its states advanced at the control rate by
forward Euler, as a sampled-data controller on hardware would.

Two implementations run it, with the same results to the bit: the compiled loop
(:mod:`ftsmc._compiled`, C++ over Pinocchio's C++) and the Python loop (:func:`_integrate`), which
also runs what only Python can evaluate (a Python law, a disturbance that depends on the state).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np

from . import _compiled
from . import _validate as _v
from .controllers.base import Controller
from .controllers.python_law import PythonLaw
from .disturbances import as_disturbance
from .errors import KernelError, OutputError, ParameterError, ShapeError, SimulationDivergedError
from .options import RunOptions
from .results import Result
from .robots import Robot
from .verdict import batch_warnings

def _shallow(x: Any) -> Any:
    return dict(x) if isinstance(x, dict) else x


def _describe(obj: Any) -> Any:
    to_dict = getattr(obj, "to_dict", None)
    return to_dict() if callable(to_dict) else repr(obj)


def simulate(plant: Robot, controller: Any, reference: Any, q0: Any, dq0: Any = None, *,
             T: float = 6.0, dt: float = 1e-4, disturbance: Any = None, t0: float = 0.0,
             control_period: float | None = None, torque_limit: Any = None,
             noise_std: tuple[float, float] | None = None, seed: int = 0, log_every: int = 1,
             max_abs_state: float = 1e6, progress: bool | Callable[[int, int], None] = False,
             meta: dict[str, Any] | None = None, memory_budget: float | None = None,
             friction: dict[str, Any] | None = None, delay: int = 0, options: RunOptions | None = None,
             engine: str = "auto") -> Result:
    r"""Run the closed loop ``M(q)q̈ + C(q,q̇)q̇ + G(q) = τ + d`` with fixed-step RK4.

    Args:
        plant: the true robot (integrated with ``aba``).
        controller: a compiled law (a :class:`~ftsmc.controllers.Controller`, holding the nominal
            model), or any Python callable ``law(t, q, dq, ref) -> tau`` (a law with its own states:
            see :class:`~ftsmc.controllers.PythonLaw`), run on the straightforward path.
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
        options: a :class:`~ftsmc.options.RunOptions` in place of ``T, dt, t0, control_period,
            torque_limit, noise_std, log_every, max_abs_state, friction, delay`` (what a Scenario passes).
        engine: ``"auto"`` (default): the compiled loop (:mod:`ftsmc._loop`, C++ over Pinocchio) for a
            compiled law and a time-only disturbance, the Python loop for a Python law or a disturbance
            that depends on the state; ``"compiled"``: the compiled loop or an error saying why not;
            ``"python"``: the Python loop (the straightforward one; same results to the bit).

    Returns:
        the :class:`Result`.

    Raises:
        ShapeError: ``q0``/``dq0`` of the wrong length (``expected 6 joint values, got 3``).
        ParameterError: a bad step, horizon, period, limit or noise level.
        SimulationDivergedError: the state stopped being finite or exceeded ``max_abs_state``.
    """
    out = simulate_batch(plant, [controller], reference, [q0], None if dq0 is None else [dq0], T=T, dt=dt,
                         disturbance=disturbance, t0=t0, control_period=control_period,
                         torque_limit=torque_limit, noise_std=noise_std, seeds=[seed], log_every=log_every,
                         max_abs_state=max_abs_state, progress=progress, meta=meta, memory_budget=memory_budget,
                         friction=friction, delay=delay, options=options, engine=engine, _single=True)
    if isinstance(out[0], BaseException):
        raise out[0]
    return out[0]


def simulate_batch(plant: Robot, controllers: Controller | Sequence[Controller], reference: Any, q0s: Any,
                   dq0s: Any = None, *, T: float = 6.0, dt: float = 1e-4, disturbance: Any = None, t0: float = 0.0,
                   control_period: float | None = None, torque_limit: Any = None,
                   noise_std: tuple[float, float] | None = None, seeds: Sequence[int] | None = None,
                   log_every: int = 1, max_abs_state: float = 1e6,
                   progress: bool | Callable[[int, int], None] = False, threads: int = 1,
                   meta: dict[str, Any] | None = None, memory_budget: float | None = None,
                   friction: dict[str, Any] | None = None, delay: int = 0,
                   options: RunOptions | None = None, engine: str = "auto",
                   _single: bool = False) -> list[Result | SimulationDivergedError]:
    r"""Advance many runs together: one initial state and one controller (parameter set) per run.

    All runs share the plant, the reference, the disturbance and the options of :func:`simulate`;
    the runs' controllers must be of one kind on one nominal model. Each result is bitwise the
    result of the same run through :func:`simulate` (the tests check it). Pinocchio's
    ``rneaInParallel`` / ``abaInParallel`` do the dynamics of all runs in one call per stage.

    Args:
        controllers: one controller per run, or one for all runs.
        q0s: ``(B, nv)`` initial positions [rad]; dq0s: ``(B, nv)`` velocities (default zeros).
        seeds: noise seed per run (default ``0, 1, …``; a single run uses ``seed``).
        threads: threads across runs (the compiled loop) or for Pinocchio's parallel dynamics (the
            Python loop).
        Other arguments: as :func:`simulate`.

    Returns:
        one entry per run: its :class:`Result`, or the :class:`SimulationDivergedError` that
        stopped it (the other runs go on).
    """
    if not isinstance(plant, Robot):
        raise _v.ParameterTypeError("plant", "an ftsmc.Robot", plant)
    nv = plant.nv
    if _single:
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
    B = Q0.shape[0]
    if isinstance(controllers, (Controller, PythonLaw)) or (callable(controllers)
                                                             and not isinstance(controllers, (list, tuple))):
        controllers = [controllers] * B
    if isinstance(controllers, (str, bytes)) or not isinstance(controllers, Sequence):
        raise _v.ParameterTypeError("controllers", "a controller, a callable law(t, q, dq, ref) -> tau, or a "
                                    "list of them (one per run)", controllers)
    controllers = [c if isinstance(c, Controller) else PythonLaw.wrap(c) for c in controllers]
    if len(controllers) != B:
        raise ShapeError("controllers", f"{B} (one per initial state)", len(controllers), "controllers")
    c0 = controllers[0]
    for c in controllers:
        if isinstance(c, Controller):
            if c.nv != nv:
                raise ShapeError("controller", f"a controller for {nv} joints (the plant's)", f"one for {c.nv}", "")
            if type(c) is not type(c0) or c.nominal.model is not c0.nominal.model:
                raise _v.ParameterError("controllers", "be of one kind on one nominal model (simulate_batch)",
                                        type(c).__name__)
            if c.nominal.nq != plant.nq or not np.array_equal(c.nominal._cont, plant._cont):
                raise _v.ParameterError("controller", "hold a nominal model with the plant's joints (the same "
                                        "continuous joints)", c.nominal.name)
        elif not isinstance(c0, PythonLaw) or c.n_states != c0.n_states:
            raise _v.ParameterError("controllers", "be all compiled laws of one kind, or all Python laws with "
                                    "the same n_states (simulate_batch)", repr(c))
    ref_nv = getattr(reference, "nv", nv)
    if not callable(reference):
        raise _v.ParameterTypeError("reference", "callable as reference(t) -> (qd, dqd, ddqd)", reference)
    if ref_nv != nv:
        raise ShapeError("reference", f"{nv} joints (the plant's)", ref_nv, "joints")
    if options is None:
        options = RunOptions(T=T, dt=dt, t0=t0, control_period=control_period, torque_limit=torque_limit,
                             noise_std=noise_std, log_every=log_every, max_abs_state=max_abs_state,
                             friction=friction, delay=delay)
    elif not isinstance(options, RunOptions):
        raise _v.ParameterTypeError("options", "an ftsmc.RunOptions", options)
    T, dt, t0, control_period = options.T, options.dt, options.t0, options.control_period
    n_steps, hold, log_every, max_abs_state = options.n_steps, options.hold, options.log_every, options.max_abs_state
    limit = options.torque_limits(plant)
    noise = options.noise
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
    if engine not in ENGINES:
        raise _v.UnknownNameError("engine", engine, list(ENGINES))
    dist = as_disturbance(disturbance)
    compiled = _use_compiled(engine, controllers[0], dist)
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

    _v.check_log_size(n_steps, int(log_every), B, nv, nc, memory_budget)
    log_idx = np.arange(0, n_steps + 1, log_every)
    if log_idx[-1] != n_steps:
        log_idx = np.append(log_idx, n_steps)
    friction = options.friction_of(nv)
    if compiled:
        logs = _compiled.RunLogs(log_idx, B, nv, 2 * nv + nc)
        dist_name = _dist_name(dist)

        def sample(ref, d, tk, th):
            return _sample_chunk(ref, d, tk, th, nv, dist_name)

        def diverged(ctrl, t, y, r, big):
            return _diverged_error(plant, ctrl, t, dt, y, r, big, max_abs_state)

        dead = _compiled.integrate(plant, controllers, reference, dist, Q0, DQ0, XC0, t0, dt, n_steps, hold, limit,
                                   noise, rngs, log_idx, max_abs_state, progress, int(threads), friction,
                                   options.delay, logs, sample, diverged, _chunk_steps(B, nv, noise is not None, hold))
        L_t, L_y, L_r, L_s, L_tau = logs.t, logs.y, logs.r, logs.s, logs.tau
    else:
        L_t, L_y, L_r, L_s, L_tau, dead = _integrate(plant, controllers, reference, dist, Q0, DQ0, XC0, t0, dt,
                                                     n_steps, hold, limit, noise, rngs, log_idx, max_abs_state,
                                                     progress, int(threads), friction, options.delay)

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
            "nominal": ({"name": c.nominal.name, "source": c.nominal.source} if isinstance(c, Controller)
                        else None),
            "joint_names": list(joint_names), "limits": dict(limits),
            "reference": _shallow(ref_info), "disturbance": _shallow(dist_info),
            "q0": Q0[b].tolist(), "dq0": DQ0[b].tolist(), "T": T, "dt": dt, "t0": t0,
            "control_period": control_period, "torque_limit": None if limit is None else limit.tolist(),
            "noise_std": None if options.noise_std is None else list(options.noise_std), "seed": int(seeds[b]),
            "log_every": int(log_every), "state_names": c.state_names(),
            "state_units": list(getattr(c, "state_units", lambda: [""] * c.n_states)()),
            "friction": None if options.friction is None else dict(options.friction), "delay": options.delay,
        }
        if meta:
            info["user"] = meta
        q, dq = y[:, :nv].copy(), y[:, nv:2 * nv].copy()
        qd, dqd = L_r[:, 0].copy(), L_r[:, 1].copy()
        res = Result(t=L_t.copy(), q=q, dq=dq, qd=qd, dqd=dqd, e=q - qd, de=dq - dqd,
                     s=L_s[:, b].copy(), tau=L_tau[:, b].copy(), xc=y[:, 2 * nv:].copy(), meta=info)
        results.append(res)
    ok = [r for r in results if isinstance(r, Result)]
    for res, warned in zip(ok, batch_warnings(ok)):  # judged together: one vectorised pass per check
        res.warnings = warned
    return results


def _chunk_steps(B: int, nv: int, noise: bool, hold: int) -> int:
    """Steps per chunk: what is sampled ahead of the loop (the reference and a time-only disturbance
    at each step's start and midpoint, each run's noise at each control instant) for at most
    :data:`_CHUNK_BYTES`, and at most :data:`_CHUNK_MAX` steps (each chunk costs a pass through
    Python: long chunks for a few runs, shorter ones for a large batch with noise)."""
    per_step = 8 * (2 * 3 * nv + 2 * nv) + (8 * B * 2 * nv / hold if noise else 0)
    return int(min(_CHUNK_MAX, max(_CHUNK_MIN, _CHUNK_BYTES // per_step)))


_CHUNK_MAX, _CHUNK_MIN, _CHUNK_BYTES = 8192, 256, 16 << 20
#: the closed-loop implementations simulate can run (see its ``engine`` argument)
ENGINES = ("auto", "compiled", "python")


def _use_compiled(engine: str, ctrl0: Any, dist: Any) -> bool:
    """Whether this job runs on the compiled loop; ``engine = "compiled"`` where it cannot is an error
    naming why, and a missing compiled module is an error unless ``engine = "python"``."""
    if engine == "python":
        return False
    why = None
    if isinstance(ctrl0, PythonLaw):
        why = "the controller is a Python law (the compiled loop runs compiled kernels)"
    elif not (getattr(dist, "time_only", False) and callable(getattr(dist, "sample", None))):
        why = "the disturbance depends on the state (a callable d(t, q, dq) is called from Python in every stage)"
    if why is not None:
        if engine == "compiled":
            raise _v.ParameterError("engine", f"be 'auto' or 'python' here: {why}", engine)
        return False
    _compiled.module()  # a missing or stale build is said, never silently replaced by the Python loop
    return True


def _dist_name(dist: Any) -> str:
    return f"disturbance {getattr(getattr(dist, 'f', None), '__qualname__', None) or getattr(dist, 'kind', '?')!r}"


def _integrate(plant, controllers, reference, dist, Q0, DQ0, XC0, t0, dt, n_steps, hold, limit, noise, rngs,
               log_idx, max_abs_state, progress, threads, friction=None, delay=0):
    """The Python loop: RK4 over a batch of B runs (the straightforward implementation, and the one
    for Python laws and state-dependent disturbances).

    State ``Y[b] = [q, q̇, x_c]`` in joint angles (mapped to Pinocchio's configuration for each
    call when the arm has continuous joints). References (and time-only disturbances) are
    sampled in chunks ahead of the loop. Per stage: the law's compiled kernel writes
    ``[u, s, ẋ_c]`` for every run (a single run calls it directly, a batch through its batched
    form), an acceleration-form law's ``u`` becomes τ through the nominal RNEA, and the plant's
    ABA gives q̈, each as one Pinocchio call over the batch (``rneaInParallel``,
    ``abaInParallel``, world convention). A Python law is called once per run instead. The
    plant's joint friction (unknown to the law) adds to the disturbance; with a measurement
    ``delay`` of k control periods the law, sampled at each control instant, sees the joint
    state of k instants before (its own states are current).
    """
    import pinocchio as pin

    from ._kernels import axpy, pack_stage, rk4_combine

    B = len(controllers)
    nv = plant.nv
    nc = XC0.shape[1]
    ny = 2 * nv + nc
    n2 = 2 * nv
    ctrl0 = controllers[0]
    python = isinstance(ctrl0, PythonLaw)
    plant_pool = pin.ModelPool(plant.model, threads)
    rnea_b, aba_b = pin.rneaInParallel, pin.abaInParallel
    time_only = bool(getattr(dist, "time_only", False)) and callable(getattr(dist, "sample", None))
    dist_name = _dist_name(dist)
    logs = _Logs(log_idx, B, nv, ny)
    # runs are columns (Fortran order): column b is run b's [q, q̇, x_c], rows :nv are q for all runs
    Y = np.asfortranarray(np.concatenate([Q0, DQ0, XC0], axis=1).T)
    Y_new = np.empty_like(Y, order="F")
    Ys = np.empty_like(Y, order="F")
    Ym = np.empty_like(Y, order="F")
    K = [np.empty_like(Y, order="F") for _ in range(4)]
    OUT = np.zeros((2 * nv + nc, B), order="F")
    TAU = np.zeros((nv, B), order="F")
    TAUD = np.zeros((nv, B), order="F")
    ACC = np.zeros((nv, B), order="F")
    HELD = np.zeros((nv, B), order="F")
    HELD_DXC = np.zeros((nc, B), order="F")
    S_NOW = np.zeros((nv, B), order="F")
    NOISE = np.zeros((ny, B), order="F")
    BIG = np.zeros(B)
    alive = np.ones(B, dtype=np.bool_)
    dead: dict[int, SimulationDivergedError] = {}
    lo = (-limit)[:, None] if limit is not None else None
    hi = limit[:, None] if limit is not None else None
    half = 0.5 * dt
    # the views each stage needs of each state buffer, made once: (q, q̇, transpose, column 0)
    YD = np.empty_like(Y, order="F")  # the delayed measurement the law sees
    MEAS = np.zeros((delay + 1, n2, B))  # the joint states of the last delay + 1 control instants
    n_samples = 0
    zoh = hold > 1 or delay > 0
    if friction is not None:
        F_VISC, F_COUL, F_EPS = friction[0][:, None], friction[1][:, None], friction[2]
    VIEWS = {id(a): (a[:nv], a[nv:n2], a.T, a[:, 0]) for a in (Y, Y_new, Ys, Ym, YD)}
    config = _config_map(plant, B)  # None unless the arm has continuous joints
    if python:
        OUT[nv:n2] = np.nan  # a Python law has no sliding variable
    else:
        accel = ctrl0.form == "acceleration"
        nom_pool = pin.ModelPool(ctrl0.nominal.model, threads) if accel else None
        P = np.ascontiguousarray(np.stack([c._p for c in controllers]))
        MT = np.zeros((ctrl0.n_terms, B), order="F")
        MT_views = [ctrl0.term_views(MT[:, b]) for b in range(B)]
        kernel = type(ctrl0).kernel
        batch = type(ctrl0).batch_kernel() if B > 1 else None
        n_terms, terms_at = ctrl0.n_terms, ctrl0.terms_at
        p0, m0, out0 = P[0], MT[:, 0], OUT[:, 0]  # a single run calls the kernel on 1-D views
        MT_T, OUT_T, OUT_U = MT.T, OUT.T, OUT[:nv]
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_steps, unit="step", leave=False, mininterval=0.5)
    cb = progress if callable(progress) else None
    tick = max(1, n_steps // 200)

    def control(ts, Yy, r):
        """Measure (state + this sample's noise), then the law (+ saturation): TAU and OUT for
        every run at state Yy."""
        if noise is not None:
            np.add(Yy, NOISE, out=Ym)
            Yy = Ym
        q, v, yt, y0 = VIEWS[id(Yy)]
        Q = q if config is None else config(q)
        if python:
            ref = (r[0].copy(), r[1].copy(), r[2].copy())
            for b in range(B):
                tau, dxc = controllers[b](ts, Yy[:nv, b].copy(), Yy[nv:n2, b].copy(), ref, Yy[n2:, b].copy())
                TAU[:, b] = tau
                OUT[n2:, b] = dxc
        else:
            if n_terms:
                for b in range(B):
                    terms_at(Q[:, b], v[:, b], MT_views[b])
            try:
                if batch is None:
                    kernel(ts, y0, r, p0, m0, out0)
                else:
                    batch(ts, yt, r, P, MT_T, OUT_T)
            except Exception as exc:  # the law's own error, named as the compiled loop names it
                raise KernelError(f"the law {ctrl0.kind!r} raised {type(exc).__name__}: {exc} at t = {ts:.6g} s") \
                    from exc
            if accel:
                rnea_b(threads, nom_pool, Q, v, OUT_U, TAU)
            else:
                TAU[:] = OUT_U
        if lo is not None:
            np.clip(TAU, lo, hi, out=TAU)

    def stage(ts, Yy, r, d_s, Kk, ctl):
        """One RK4 stage at time ts, state Yy: fills Kk = [q̇, q̈, ẋ_c] per run; the torque is
        evaluated here (ctl) or the one held since the last control instant."""
        if ctl:
            control(ts, Yy, r)
        applied = TAU if ctl else HELD
        q, v = VIEWS[id(Yy)][:2]
        if d_s is None:
            for b in range(B):
                TAUD[:, b] = applied[:, b] + _v.returned(dist_name, "d", dist(ts, q[:, b], v[:, b]), nv, ts)
        else:
            np.add(applied, d_s[:, None], out=TAUD)
        if friction is not None:
            np.subtract(TAUD, F_VISC * v + F_COUL * np.tanh(v / F_EPS), out=TAUD)
        aba_b(threads, plant_pool, q if config is None else config(q), v, TAUD, ACC)
        pack_stage(Yy, ACC, OUT, nv, ctl, Kk)

    try:
        chunk = _chunk_steps(B, nv, noise is not None, hold)
        for c0 in range(0, n_steps + 1, chunk):
            c1 = min(c0 + chunk, n_steps + 1)
            # the step's start t_k, midpoint and end t_{k+1} (the next step's start: one sample more)
            Rk = Rh = Dk = Dh = None  # the last chunk's samples go before this one's are made
            tk = t0 + np.arange(c0, c1 + 1) * dt
            th = tk[:-1] + half
            Rk, Rh, Dk, Dh = _sample_chunk(reference, dist if time_only else None, tk, th, nv, dist_name)
            # one RK4 step per j: the stage at t_k (the law evaluated there, or its output held since the
            # last control instant), two at t_k + dt/2 and one at t_{k+1}; Y <- Y + dt/6 (K1 + 2K2 + 2K3 + K4)
            for j in range(c1 - c0):
                step = c0 + j
                t = float(tk[j])
                sample_instant = step % hold == 0
                if sample_instant and noise is not None:
                    _draw_noise(NOISE, noise, rngs, nv)
                if not zoh:  # the law in every stage
                    stage(t, Y, Rk[j], Dk[j] if time_only else None, K[0], True)
                    applied = TAU
                    if step == logs.next:
                        S_NOW[:] = OUT[nv:n2]
                else:  # sampled: the law at control instants only, its output held in between
                    if sample_instant:
                        measured = Y
                        if delay:
                            MEAS[n_samples % (delay + 1)] = Y[:n2]
                            YD[:n2] = MEAS[max(0, n_samples - delay) % (delay + 1)]
                            YD[n2:] = Y[n2:]
                            measured = YD
                        n_samples += 1
                        control(t, measured, Rk[j])
                        HELD[:] = TAU
                        HELD_DXC[:] = OUT[n2:]
                        S_NOW[:] = OUT[nv:n2]
                    stage(t, Y, Rk[j], Dk[j] if time_only else None, K[0], False)
                    applied = HELD
                if step == logs.next:
                    logs.take(t, Y, Rk[j], S_NOW, applied)
                if step == n_steps:
                    break
                ctl = not zoh
                dh = Dh[j] if time_only else None
                axpy(Y, half, K[0], Ys)
                stage(float(th[j]), Ys, Rh[j], dh, K[1], ctl)
                axpy(Y, half, K[1], Ys)
                stage(float(th[j]), Ys, Rh[j], dh, K[2], ctl)
                axpy(Y, dt, K[2], Ys)
                stage(float(tk[j + 1]), Ys, Rk[j + 1], Dk[j + 1] if time_only else None, K[3], ctl)
                n_bad = rk4_combine(Y, K[0], K[1], K[2], K[3], dt, n2, alive, Y_new, BIG, max_abs_state)
                if zoh and (step + 1) % hold == 0:
                    # sampled-data controller: its states advance by forward Euler at the control rate
                    Y_new[n2:] = Y[n2:] + (hold * dt) * HELD_DXC
                if n_bad:
                    _retire_diverged(plant, controllers, t, dt, Y, Y_new, Rk[j], BIG, alive, dead, max_abs_state)
                Y, Y_new = Y_new, Y
                if step % tick == 0:
                    if bar is not None:
                        bar.update(tick)
                    if cb is not None:
                        cb(step, n_steps)
    except SimulationDivergedError:
        if B == 1:
            raise
    finally:
        if bar is not None:
            bar.close()
    if cb is not None and len(dead) < B:
        cb(n_steps, n_steps)
    return logs.t, logs.y, logs.r, logs.s, logs.tau, dead


def _config_map(plant: Robot, B: int):
    """For an arm with continuous joints, ``q ↦`` Pinocchio's configuration (cos, sin) of a batch of
    joint-angle columns, into one reused array; ``None`` otherwise."""
    if plant.nq == plant.nv:
        return None
    from ._kernels import angles_to_config

    QC = np.zeros((plant.nq, B), order="F")
    vidx, qidx, cont = plant._vidx, plant._qidx, plant._cont

    def to_config(q):
        angles_to_config(q, vidx, qidx, cont, QC)
        return QC

    return to_config


def _sample_chunk(reference, dist, tk: np.ndarray, th: np.ndarray, nv: int, dist_name: str):
    """The reference at the steps' starts ``tk`` and midpoints ``th`` of a chunk, and a time-only
    disturbance there (``None`` for one that depends on the state: it is called per stage)."""
    from .references import sample_reference

    Rk, Rh = sample_reference(reference, tk, nv), sample_reference(reference, th, nv)
    if dist is None:
        return Rk, Rh, None, None
    Dk, Dh = dist.sample(tk, nv), dist.sample(th, nv)
    if not (math.isfinite(Dk.sum() + Dh.sum()) or (np.all(np.isfinite(Dk)) and np.all(np.isfinite(Dh)))):
        raise OutputError(f"{dist_name} returned non-finite torques between t = {tk[0]:.6g} s and {tk[-1]:.6g} s")
    return Rk, Rh, Dk, Dh


class _Logs:
    """The samples a run keeps: the steps of ``log_idx`` (every k-th step and the last)."""

    def __init__(self, log_idx: np.ndarray, B: int, nv: int, ny: int) -> None:
        n = len(log_idx)
        self.idx = log_idx
        self.t = np.empty(n)
        self.y = np.empty((n, B, ny))
        self.r = np.empty((n, 3, nv))
        self.s = np.empty((n, B, nv))
        self.tau = np.empty((n, B, nv))
        self.i = 0
        self.next = int(log_idx[0])  # the next step to keep (-1: none left)

    def take(self, t: float, Y: np.ndarray, R: np.ndarray, S: np.ndarray, TAU: np.ndarray) -> None:
        i = self.i
        self.t[i] = t
        self.y[i] = Y.T
        self.r[i] = R
        self.s[i] = S.T
        self.tau[i] = TAU.T
        self.i = i + 1
        self.next = int(self.idx[i + 1]) if i + 1 < len(self.idx) else -1


def _draw_noise(NOISE: np.ndarray, noise: tuple[float, float], rngs, nv: int) -> None:
    """This control instant's measurement noise for every run, from each run's own generator."""
    for b in range(NOISE.shape[1]):
        NOISE[:nv, b] = noise[0] * rngs[b].standard_normal(nv)
        NOISE[nv:2 * nv, b] = noise[1] * rngs[b].standard_normal(nv)


def _retire_diverged(plant, controllers, t, dt, Y, Y_new, r, BIG, alive, dead, max_abs_state) -> None:
    """After a step at ``t`` some runs left the finite or bounded states: record why (their last
    finite state kept), stop advancing them; raise when no run is left."""
    for b in np.flatnonzero(~(BIG <= max_abs_state) & alive):
        dead[int(b)] = _diverged_error(plant, controllers[b], t, dt, Y[:, b].copy(), r, BIG[b], max_abs_state)
        alive[b] = False
        Y_new[:, b] = Y[:, b]
    if not alive.any():
        raise next(iter(dead.values()))


def _diverged_error(plant, ctrl, t, dt, y, r, big, max_abs_state) -> SimulationDivergedError:
    """The error of a run whose step from ``t`` (last finite state ``y``) left the finite or bounded states."""
    reason = ("the state is no longer finite" if math.isnan(big)
              else f"a state component reached {big:.3g} > max_abs_state = {max_abs_state:g}")
    cause, remedy = _diagnose(plant, ctrl, t, y, r, dt)
    return SimulationDivergedError(t + dt, y, f"{reason}; {cause}", remedy)


def _diagnose(plant: Robot, ctrl: Any, t: float, y: np.ndarray, r: np.ndarray, dt: float) -> tuple[str, str]:
    """``(cause, remedy)`` of a divergence, judged at the last finite state ``y`` at time ``t``: an
    ill-conditioned plant or nominal mass matrix, a control law whose output is no longer finite,
    or else a step too large for the closed loop's fastest motion."""
    nv = plant.nv
    q, dq = y[:nv], y[nv:2 * nv]
    models = [("plant", plant)] + ([("nominal model", ctrl.nominal)] if isinstance(ctrl, Controller) else [])
    for what, robot in models:
        ev = np.linalg.eigvalsh(robot.mass_matrix(q))
        cond = ev[-1] / ev[0] if ev[0] > 0 else math.inf
        if not cond < 1e12:
            return (f"the {what}'s mass matrix is singular or ill-conditioned at q = {np.round(q, 4).tolist()} "
                    f"(condition number {cond:.3g})",
                    "check the robot's inertias: a (nearly) massless or inertia-less link, or a joint axis through "
                    "a point mass, makes q̈ = M⁻¹(τ − h) blow up whatever dt")
    if isinstance(ctrl, Controller):
        # the law at the step's stage instants, from the last finite state: a non-finite output named
        # like a Python law's (law, instant, joint, value) before any advice on dt
        names = plant.joint_names if len(plant.joint_names) == nv else [f"joint {j + 1}" for j in range(nv)]
        states = ctrl.state_names()
        for tt in (t, t + 0.5 * dt, t + dt):
            with np.errstate(all="ignore"):
                try:
                    tau, dxc, _ = ctrl.outputs(tt, q, dq, (r[0], r[1], r[2]), y[2 * nv:])
                except (ArithmeticError, ValueError) as exc:
                    return (f"the law {ctrl.kind!r} raised {type(exc).__name__}: {exc} at t = {tt:.6g} s from a finite "
                            "state", "fix the law (or its parameters) for this state")
            out = np.concatenate([np.ravel(tau), np.ravel(dxc)])
            bad = np.flatnonzero(~np.isfinite(out))
            if bad.size:
                i = int(bad[0])
                what = (f"τ of {names[i]}" if i < nv else
                        f"ẋ_c of {states[i - nv] if i - nv < len(states) else f'state {i - nv}'}")
                big = float(np.max(np.abs(np.concatenate([q, dq, y[2 * nv:]]))))
                if math.isnan(out[i]):
                    return (f"the law {ctrl.kind!r} returned {what} = nan at t = {tt:.6g} s from a finite state "
                            f"(largest |state| {big:.3g})",
                            "fix the law's kernel (a 0/0, a log or a fractional power of a negative number, …) "
                            "or its parameters")
                return (f"the law {ctrl.kind!r} returned {what} = {out[i]} at t = {tt:.6g} s: it overflowed (a huge "
                        f"error raised to a high power; largest |state| {big:.3g})",
                        "use smaller gains or exponents, set torque_limit, or start closer to the reference")
        return (f"the controller asked for |τ| up to {np.max(np.abs(tau)):.3g} N·m, a motion too fast for RK4 at this "
                "step", f"use a smaller dt (now {dt:g} s), set torque_limit, or start closer to the reference")
    return ("the Python law's torques drove the state out of bounds",
            f"use a smaller dt (now {dt:g} s), set torque_limit, or start closer to the reference")


__all__ = ["simulate", "simulate_batch"]
