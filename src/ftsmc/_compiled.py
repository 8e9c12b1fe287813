r"""The closed loop: :mod:`ftsmc._loop` (C++ over Pinocchio, built when ftsmc is installed), the only
integrator ftsmc has, driven chunk by chunk from Python.

Python samples what the loop needs ahead of it, a chunk of steps at a time: the reference at the
steps' starts and midpoints, a time-only disturbance there, and each run's measurement noise for the
chunk's control instants. The C++ loop runs each run over the chunk — RK4 stages, zero-order hold,
measurement delay, torque limits, friction, divergence check and logging — calling Pinocchio's C++
and the law: a compiled law's numba kernel through its public C entry (a ``@cfunc``,
:meth:`Controller.kernel_address`), a Python law or a disturbance that depends on the state through a
callback into Python. The tests check it against a second implementation written plainly in Python
(``tests/reference_loop.py``), to the bit, for every law, single and batched, continuous and sampled.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from . import _validate as _v
from .errors import CompiledLoopMissingError, FtsmcError, KernelError, OutputError, ParameterError
from .options import RunOptions
from .references import sample_reference
from .sensing import ESTIMATORS, actuator_vectors

#: the model terms a law may declare, as the loop's codes
_TERM_CODES = {"M": 0, "C": 1, "h": 2, "g": 3}
_EMPTY = np.zeros(0)
_EMPTY_I = np.zeros(0, dtype=np.int64)
_EMPTY_U8 = np.zeros(0, dtype=np.uint8)


def term_codes(model_terms) -> np.ndarray:
    """A law's declared model terms as the loop's codes."""
    return np.array([_TERM_CODES[t] for t in model_terms], dtype=np.int64)


_module: Any = None


def module() -> Any:
    """The compiled module ``ftsmc._loop``, checked against the Pinocchio that is imported."""
    global _module
    if _module is None:
        import pinocchio as pin  # loads libpinocchio_default, which the compiled module links to

        try:
            mod = importlib.import_module("ftsmc._loop")
        except ImportError as exc:
            raise CompiledLoopMissingError(
                f"ftsmc's compiled closed loop (ftsmc._loop) is not built or cannot be loaded ({exc}); "
                "reinstall ftsmc with `pip install -e .` (it compiles the loop)"
            ) from None
        if mod.PINOCCHIO_VERSION != pin.__version__:
            raise CompiledLoopMissingError(
                f"ftsmc's compiled loop was built against Pinocchio {mod.PINOCCHIO_VERSION}, but Pinocchio "
                f"{pin.__version__} is installed; reinstall ftsmc (`pip install -e .`) to rebuild it"
            )
        _module = mod
    return _module


def available() -> bool:
    """Whether the compiled loop can be loaded (no error raised)."""
    try:
        module()
    except CompiledLoopMissingError:
        return False
    return True


def loop_for(plant, nominal, threads: int):
    """The compiled loop over ``plant`` (and the law's ``nominal`` model, or ``None``): the C++ side
    holds copies of the models (made by Pinocchio's serialisation, exact), kept on the plant beside
    Python-side copies of them; a model that no longer equals its copy (Pinocchio's ``==``, every
    member: 1.2 µs where serialising it again took 145–430 µs) gets a new loop, so a model edited in
    place is never run stale."""
    cache = plant.__dict__.setdefault("_compiled_loops", [])
    pm, nm, threads = plant.model, None if nominal is None else nominal.model, int(threads)
    for held_plant, held_nominal, held_threads, loop in cache:
        if (
            held_threads == threads
            and held_plant == pm
            and (held_nominal is None if nm is None else (held_nominal is not None and held_nominal == nm))
        ):
            return loop
    if len(cache) >= 4:  # a few (nominal model, threads) pairs per plant; older ones go
        cache.pop(0)
    text = pm.saveToString()
    nominal_text = "" if nm is None else (text if nm is pm else nm.saveToString())
    loop = module().Loop(text, nominal_text, threads)
    loop.set_joints(plant._vidx, plant._qidx, plant._cont.astype(np.uint8))
    cache.append((type(pm)(pm), None if nm is None else type(nm)(nm), threads, loop))
    return loop


@dataclass(frozen=True)
class CompiledPlant:
    """A plant of the compiled loop, as an engine hands it to :func:`integrate`: its ``code`` (``Job.plant``: the
    plant type of ``Loop::execute``'s registry in ``src/cpp/loop.cpp``, as the module names it: ``PLANT_ABA``,
    ``PLANT_MUJOCO``, ``PLANT_FLEXIBLE``), the ``robot`` whose model the loop
    advances, the plant's numbers ``params`` (``Job.plant_p``), its own states at the start ``states`` (B, nz;
    ``None``: none) and the arrays they log as (``arrays``: a Result's array name → its columns of the nz), and
    ``configure(job)`` setting any further fields of the Job (MuJoCo's addresses)."""

    code: int
    robot: Any
    params: tuple[float, ...] = ()
    states: np.ndarray | None = None
    arrays: tuple[tuple[str, slice], ...] = ()
    configure: Callable[[Any], None] | None = None


class RunLogs:
    """The samples the runs keep, run-major (each run's log contiguous, as the C++ loop writes it);
    ``y``, ``s``, ``tau`` (and ``v``, the velocity estimate, with ``estimated``) are (samples, runs, ·)
    views of it."""

    def __init__(self, log_idx: np.ndarray, B: int, nv: int, ny: int, estimated: bool = False, nz: int = 0) -> None:
        n = len(log_idx)
        self.z_rm = np.empty((B, n, nz)) if nz else np.zeros((0, 0, 0))
        self.z = self.z_rm.transpose(1, 0, 2) if nz else None
        self.t = np.empty(n)
        self.r = np.empty((n, 3, nv))
        self.y_rm, self.s_rm, self.tau_rm = np.empty((B, n, ny)), np.empty((B, n, nv)), np.empty((B, n, nv))
        self.y, self.s, self.tau = (a.transpose(1, 0, 2) for a in (self.y_rm, self.s_rm, self.tau_rm))
        self.v_rm = np.empty((B, n, nv)) if estimated else _EMPTY
        self.v = self.v_rm.transpose(1, 0, 2) if estimated else None


def loop_options(options, limit, friction, nv: int) -> Any:
    """``options`` (a :class:`~ftsmc.options.RunOptions`) as the loop's typed ``Options`` for an
    ``nv``-joint plant, with its resolved torque limits and friction (a :class:`ftsmc.plants.Friction`, or
    ``None``)."""
    o = module().Options()
    o.n_steps, o.hold, o.delay = int(options.n_steps), int(options.hold), int(options.delay)
    o.dt, o.max_abs_state = float(options.dt), float(options.max_abs_state)
    o.torque_limit = [] if limit is None else [float(x) for x in limit]
    o.encoder_step = float(options.encoder_step)
    o.zoh = bool(options.zero_order_hold)
    o.estimator, o.estimator_p = options.velocity_estimator
    o.slew_step, o.lag_half, o.lag_full = actuator_vectors(options.actuator, nv, float(options.dt))
    if friction is not None:
        o.viscous, o.coulomb = [float(x) for x in friction.viscous], [float(x) for x in friction.coulomb]
        o.smoothing = float(friction.smoothing)
        if friction.coulomb2 is not None:
            o.coulomb2 = [float(x) for x in friction.coulomb2]
            o.smoothing2 = [float(x) for x in friction.smoothing2]
    return o


def _python_law(job, controllers, nv: int, ny: int) -> None:
    """Python laws for the loop. Laws without states (``job.laws``, one per run) the loop calls itself,
    with fresh arrays it makes, and reads the torque they return (a float64 vector of ``nv`` values as
    it is, anything else through ``job.law_check``). A law with states goes through the callback
    ``law(t, b)``: run b's law at the state and reference the loop wrote into ``job.law_y`` and
    ``job.law_r`` (views of a fresh copy), its torque and state derivatives checked here and written
    into ``job.law_out``. The checks are :class:`~ftsmc.PythonLaw`'s; the loop checks that the
    values are finite (a non-finite value is named by the checked call at the same inputs)."""
    n2 = 2 * nv
    buf, out = np.zeros(ny + 3 * nv), np.zeros(ny)
    y, r = buf[:ny], buf[ny:].reshape(3, nv)
    tau_out, dx_out = out[:nv], out[n2:]
    nc = ny - n2
    f64, tau_shape, dx_shape = np.dtype(np.float64), (nv,), (nc,)
    laws = [c.law for c in controllers]
    ndarray = np.ndarray
    r0, r1, r2 = ny, ny + nv, ny + 2 * nv

    if nc == 0:  # called by the loop itself, with arrays it makes
        job.laws = laws
        law = None
    else:

        def law(t: float, b: int) -> Any:
            c = buf.copy()
            res = laws[b](t, c[:nv], c[nv:n2], (c[r0:r1], c[r1:r2], c[r2:]), c[n2:ny])
            if (
                type(res) is tuple
                and len(res) == 2
                and type(res[0]) is ndarray
                and type(res[1]) is ndarray
                and res[0].dtype == f64
                and res[1].dtype == f64
                and res[0].shape == tau_shape
                and res[1].shape == dx_shape
            ):
                tau_out[:], dx_out[:] = res
            else:
                tau_out[:], dx_out[:] = controllers[b].checked(res, nv, t)
            return None

    def check(tau: Any, t: float, b: int) -> np.ndarray:
        return controllers[b].checked(tau, nv, t)[0]

    job.law, job.law_check, job.law_y, job.law_r, job.law_out = law, check, y, r, out


def _python_disturbance(job, dist, nv: int, name: str) -> None:
    """A disturbance that depends on the state as the loop's callback ``disturbance(t, b)``: ``d(t, q, q̇)``
    at the state the loop wrote into ``job.dist_q``, ``job.dist_v``, checked, into ``job.dist_d``."""
    from ._validate import returned

    q, v, d = np.zeros(nv), np.zeros(nv), np.zeros(nv)

    def disturbance(t: float, b: int) -> None:
        d[:] = returned(name, "d", dist(t, q.copy(), v.copy()), nv, t)

    job.disturbance, job.dist_q, job.dist_v, job.dist_d = disturbance, q, v, d


def sample_chunk(reference, dist, tk: np.ndarray, th: np.ndarray, nv: int, dist_name: str):
    """The reference at the steps' starts ``tk`` and midpoints ``th`` of a chunk, and a time-only
    disturbance there (``None`` for none or one that depends on the state: it is called per stage)."""
    Rk, Rh = sample_reference(reference, tk, nv), sample_reference(reference, th, nv)
    if dist is None:
        return Rk, Rh, None, None
    Dk, Dh = dist.sample(tk, nv), dist.sample(th, nv)
    if not (math.isfinite(Dk.sum() + Dh.sum()) or (np.all(np.isfinite(Dk)) and np.all(np.isfinite(Dh)))):
        raise OutputError(f"{dist_name} returned non-finite torques between t = {tk[0]:.6g} s and {tk[-1]:.6g} s")
    return Rk, Rh, Dk, Dh


def time_only(dist) -> bool:
    """Whether a disturbance depends on time alone (sampled ahead of the loop) rather than on the state."""
    return bool(getattr(dist, "time_only", False)) and callable(getattr(dist, "sample", None))


def dist_name(dist) -> str:
    return f"disturbance {getattr(getattr(dist, 'f', None), '__qualname__', None) or getattr(dist, 'kind', '?')!r}"


def integrate(batch, progress, threads, on_diverged, plant: CompiledPlant | None = None):
    """The closed loop over a batch of runs (a :class:`ftsmc.plants.Batch`) on ``plant`` (``None``: Pinocchio's
    ABA of the batch's robot): ``(t, y, r, s, tau, v, dead, plant_states)``, the logs as (samples, runs, ·) arrays
    (``v`` the velocity estimate the law read, ``None`` for measured q̇), the runs that diverged (run → its error,
    from ``on_diverged(ctrl, t, y, r, big)``) and the plant's own states by the names of ``plant.arrays``
    (``None``: none).

    A compiled law runs through its kernel's C entry (:meth:`Controller.kernel_address`); a Python law
    (:class:`~ftsmc.PythonLaw`) and a disturbance that depends on the state through callbacks. Python
    samples what the loop needs ahead of it, a chunk of steps at a time: the reference at the steps'
    starts and midpoints, a time-only disturbance there, and each run's measurement noise for the
    chunk's control instants (from the run's own generator: ``nv`` position values, then ``nv``
    velocity values per instant)."""
    if plant is None:
        plant = CompiledPlant(module().PLANT_ABA, batch.robot)  # the codes are the loop's (its PLANT_*)
    spec, plant = plant, plant.robot
    controllers, reference, dist = batch.controllers, batch.reference, batch.disturbance
    Q0, DQ0, XC0, options = batch.Q0, batch.DQ0, batch.XC0, batch.options
    limit, friction, rngs, log_idx = batch.torque_limit, batch.friction, batch.rngs, batch.log_idx
    ctrl0 = controllers[0]
    B, nv = Q0.shape
    nc = XC0.shape[1]
    ny, n2 = 2 * nv + nc, 2 * nv
    n_steps, dt, t0, hold, delay = options.n_steps, options.dt, options.t0, options.hold, options.delay
    noise = options.noise
    compiled = hasattr(ctrl0, "kernel_address")  # a Controller (a compiled law), else a PythonLaw
    opt = loop_options(options, limit, friction, nv)
    estimated = opt.estimator != 0
    job = module().Job()
    if compiled:
        accel = ctrl0.form == "acceleration"
        needs_nominal = accel or bool(ctrl0.model_terms)
        loop = loop_for(plant, ctrl0.nominal if needs_nominal else None, threads)
        job.kernel, job.accel = type(ctrl0).kernel_address(), accel
        job.terms = [int(c) for c in term_codes(ctrl0.model_terms)]
        job.P = np.ascontiguousarray(np.stack([c._p for c in controllers]))
    else:
        loop = loop_for(plant, None, 1)
        _python_law(job, controllers, nv, ny)
        job.P = np.zeros((B, 0))
    name = dist_name(dist)
    sampled = time_only(dist)
    if dist is not None and not sampled:
        _python_disturbance(job, dist, nv, name)
    Z = np.zeros((B, 0)) if spec.states is None else np.ascontiguousarray(spec.states, dtype=float)
    logs = RunLogs(log_idx, B, nv, ny, estimated, Z.shape[1])
    job.Y = Y = np.ascontiguousarray(np.concatenate([Q0, DQ0, XC0], axis=1))
    job.HELD, job.HELD_DXC, job.S_NOW = np.zeros((B, nv)), np.zeros((B, nc)), np.zeros((B, nv))
    job.MEAS = np.zeros((B, delay + 1, n2))
    job.NOISE_NOW = np.zeros((B, n2)) if noise is not None else _EMPTY
    job.alive = np.ones(B, dtype=np.uint8)
    job.dead_step = dead_step = np.full(B, -1, dtype=np.int64)
    job.dead_big = dead_big = np.zeros(B)
    job.err_step = err_step = np.full(B, -1, dtype=np.int64)
    job.err = err = np.zeros((B, 1 + ny + 3 * nv))
    job.EST = np.zeros((B, n2)) if estimated else _EMPTY
    job.ACT = np.zeros((B, n2)) if opt.slew_step or opt.lag_half else _EMPTY
    job.log_idx = log_idx = np.ascontiguousarray(log_idx, dtype=np.int64)
    job.L_y, job.L_s, job.L_tau, job.L_v = logs.y_rm, logs.s_rm, logs.tau_rm, logs.v_rm
    job.plant, job.plant_p = int(spec.code), [float(x) for x in spec.params]
    job.Z, job.L_z = Z, logs.z_rm
    if spec.configure is not None:
        spec.configure(job)
    dead: dict[int, Any] = {}
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_steps, unit="step", leave=False, mininterval=0.5)
    cb = progress if callable(progress) else None
    chunk = chunk_steps(B, nv, noise is not None, hold)
    try:
        for c0 in range(0, n_steps + 1, chunk):
            c1 = min(c0 + chunk, n_steps + 1)
            job.Rk = job.Rh = job.Dk = job.Dh = job.NOISE = _EMPTY  # the last chunk's samples go first
            Rk = Rh = Dk = Dh = tk = th = None
            tk = t0 + np.arange(c0, c1 + 1) * dt
            th = tk[:-1] + 0.5 * dt
            Rk, Rh, Dk, Dh = sample_chunk(reference, dist if sampled else None, tk, th, nv, name)
            job.c0, job.tk, job.th = c0, tk, th
            job.Rk, job.Rh = np.ascontiguousarray(Rk), np.ascontiguousarray(Rh)
            job.Dk = _EMPTY if Dk is None else np.ascontiguousarray(Dk)
            job.Dh = _EMPTY if Dh is None else np.ascontiguousarray(Dh)
            job.NOISE = _EMPTY if noise is None else _draw_chunk(noise, rngs, nv, c0, c1, hold)
            job.n_samples = loop.run(opt, job)
            # what the runs share: the logged instants and references of the chunk (log_idx is sorted)
            i0, i1 = job.log_i, int(np.searchsorted(log_idx, c1))
            if i1 > i0:
                at = log_idx[i0:i1] - c0
                step = int(at[1] - at[0]) if i1 - i0 > 1 else 1
                if step > 0 and (i1 - i0 < 3 or bool((np.diff(at) == step).all())):  # every k-th step: slices
                    logs.t[i0:i1] = tk[at[0] : at[-1] + 1 : step]
                    logs.r[i0:i1] = Rk[at[0] : at[-1] + 1 : step]
                else:
                    logs.t[i0:i1] = tk[at]
                    logs.r[i0:i1] = Rk[at]
                job.log_i = i1
            if (err_step >= 0).any():
                _raise_kernel_error(controllers, err_step, err, nv, ny)
            new = [int(b) for b in np.flatnonzero(dead_step >= 0) if int(b) not in dead]
            for b in sorted(new, key=lambda b: (dead_step[b], b)):
                j = int(dead_step[b]) - c0
                dead[b] = on_diverged(controllers[b], float(tk[j]), Y[b].copy(), Rk[j], float(dead_big[b]))
            if len(dead) == B:
                if B == 1:
                    raise dead[0]
                break
            if bar is not None:
                bar.update(c1 - c0)
            if cb is not None:
                cb(min(c1, n_steps), n_steps)
    finally:
        if bar is not None:
            bar.close()
    states = None if logs.z is None else {name: logs.z[:, :, cols] for name, cols in spec.arrays}
    return logs.t, logs.y, logs.r, logs.s, logs.tau, logs.v, dead, states


def differentiate(q, sample_period: float, velocity: str, **params) -> np.ndarray:
    """The velocity estimate at each sample of angles ``q`` (samples, or samples × signals) taken
    every ``sample_period`` [s], by the loop's own estimator ``velocity`` (:data:`ftsmc.sensing.ESTIMATORS`)
    with its parameters (checked as in ``RunOptions.sensing``), as the closed loop feeds it to a law."""
    if not isinstance(velocity, str) or velocity not in ESTIMATORS:
        raise ParameterError("velocity", f"be one of {', '.join(map(repr, ESTIMATORS))}", velocity)
    h = _v.positive("sample_period", sample_period)
    options = RunOptions(T=h, dt=h, sensing={"velocity": velocity, **params})
    if np.iscomplexobj(q):
        raise ParameterError("q", "be real angles [rad]", "complex numbers")
    arr = np.asarray(q, dtype=float)
    if arr.ndim not in (1, 2) or arr.shape[0] < 1 or not np.all(np.isfinite(arr)):
        raise ParameterError("q", "be a finite array of angles, (samples,) or (samples, signals)", f"shape {arr.shape}")
    code, p = options.velocity_estimator
    out = np.asarray(module().differentiate(code, p, np.ascontiguousarray(arr.reshape(arr.shape[0], -1))))
    if not np.all(np.isfinite(out)):  # the differentiator's explicit step diverged: never NaNs without a word
        k = int(np.flatnonzero(~np.all(np.isfinite(out.reshape(out.shape[0], -1)), axis=1))[0])
        raise ParameterError(
            "sample_period",
            f"be short enough for the {velocity!r} estimator's explicit step to stay stable (its estimate is no "
            f"longer finite from sample {k}); use a shorter period or smaller gains",
            h,
        )
    return out.reshape(arr.shape)


def chunk_steps(B: int, nv: int, noise: bool, hold: int) -> int:
    """Steps per chunk: what is sampled ahead of the loop (the reference and a time-only disturbance
    at each step's start and midpoint, each run's noise at each control instant) for at most
    :data:`CHUNK_BYTES`, and at most :data:`CHUNK_MAX` steps (each chunk costs a pass through
    Python: long chunks for a few runs, shorter ones for a large batch with noise)."""
    per_step = 8 * (2 * 3 * nv + 2 * nv) + (8 * B * 2 * nv / hold if noise else 0)
    return int(min(CHUNK_MAX, max(CHUNK_MIN, CHUNK_BYTES // per_step)))


CHUNK_MAX, CHUNK_MIN, CHUNK_BYTES = 8192, 256, 16 << 20


def _draw_chunk(noise, rngs, nv: int, c0: int, c1: int, hold: int) -> np.ndarray:
    """Each run's noise at the chunk's control instants, ``(instants, B, 2 nv)``: drawn from its own
    generator (``nv`` position values, then ``nv`` velocity values per instant, as the reference loop draws them)."""
    k = len(range(-(-c0 // hold) * hold, c1, hold))
    out = np.empty((k, len(rngs), 2 * nv))
    for b, rng in enumerate(rngs):
        z = rng.standard_normal((k, 2, nv))
        out[:, b, :nv] = noise[0] * z[:, 0]
        out[:, b, nv:] = noise[1] * z[:, 1]
    return out


def _raise_kernel_error(controllers, err_step, err, nv: int, ny: int) -> None:
    """A kernel raised inside the compiled loop: call it (the numba function itself) at the inputs it
    was given there, so that its own exception is what the user sees."""
    b = int(np.flatnonzero(err_step >= 0)[0])
    ctrl = controllers[b]
    t, y, r = float(err[b, 0]), err[b, 1 : 1 + ny].copy(), err[b, 1 + ny :].reshape(3, nv).copy()
    if not hasattr(ctrl, "kernel"):  # a Python law returned non-finite values: its checked call says which
        ctrl(t, y[:nv].copy(), y[nv : 2 * nv].copy(), (r[0].copy(), r[1].copy(), r[2].copy()), y[2 * nv :].copy())
        raise FtsmcError(
            f"the Python law {getattr(ctrl, 'name', ctrl)!r} returned non-finite values at t = {t:.6g} s "
            f"(run {b}) but not when called again at the same inputs"
        )
    m = np.zeros(max(ctrl.n_terms, 0))
    ctrl.model_terms_into(y[:nv], y[nv : 2 * nv], m)
    try:
        type(ctrl).kernel(t, y, r, ctrl._p, m, np.zeros(ny))
    except Exception as exc:  # the law's own error, named like any law's (law, instant), the original chained
        raise KernelError(
            f"the law {ctrl.kind!r} raised {type(exc).__name__}: {exc} at t = {t:.6g} s"
            + (f" (run {b})" if len(controllers) > 1 else "")
        ) from exc
    raise FtsmcError(
        f"the {ctrl.kind} kernel failed in the compiled loop at t = {t:.6g} s (run {b}) but not when "
        "called again at the same inputs"
    )


__all__ = [
    "CompiledLoopMissingError",
    "CompiledPlant",
    "RunLogs",
    "available",
    "chunk_steps",
    "differentiate",
    "dist_name",
    "integrate",
    "loop_for",
    "loop_options",
    "module",
    "sample_chunk",
    "term_codes",
    "time_only",
]
