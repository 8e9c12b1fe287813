r"""The compiled closed loop: :mod:`ftsmc._loop` (C++ over Pinocchio, built when ftsmc is installed)
driven chunk by chunk from Python.

Python samples what the loop needs ahead of it, a chunk of steps at a time: the reference at the
steps' starts and midpoints, a time-only disturbance there, and each run's measurement noise for the
chunk's control instants (drawn from the run's own generator in the order the Python loop draws it).
The C++ loop runs each run over the chunk — RK4 stages, zero-order hold, measurement delay, torque
limits, friction, divergence check and logging — calling Pinocchio's C++ and the law's numba kernel
at its native address (:meth:`Controller.kernel_address`), so the law is still defined once.
The results are the Python loop's (:func:`ftsmc.simulate._integrate_python`), to the bit: the tests
compare the two for every law, single and batched, continuous and sampled.
"""

from __future__ import annotations

import importlib
from typing import Any

import numpy as np

from .errors import FtsmcError, KernelError

#: the model terms a law may declare, as the loop's codes
_TERM_CODES = {"M": 0, "C": 1, "h": 2, "g": 3}
_EMPTY = np.zeros(0)
_EMPTY_I = np.zeros(0, dtype=np.int64)
_EMPTY_U8 = np.zeros(0, dtype=np.uint8)


def term_codes(model_terms) -> np.ndarray:
    """A law's declared model terms as the loop's codes."""
    return np.array([_TERM_CODES[t] for t in model_terms], dtype=np.int64)


class CompiledLoopMissingError(FtsmcError):
    """ftsmc's compiled loop is not built (or was built against another Pinocchio)."""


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
                "reinstall ftsmc with `pip install -e .` (it compiles the loop), or pass engine='python' "
                "to run the Python loop") from None
        if mod.PINOCCHIO_VERSION != pin.__version__:
            raise CompiledLoopMissingError(
                f"ftsmc's compiled loop was built against Pinocchio {mod.PINOCCHIO_VERSION}, but Pinocchio "
                f"{pin.__version__} is installed; reinstall ftsmc (`pip install -e .`) to rebuild it")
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
        if held_threads == threads and held_plant == pm and (
                held_nominal is None if nm is None else (held_nominal is not None and held_nominal == nm)):
            return loop
    if len(cache) >= 4:  # a few (nominal model, threads) pairs per plant; older ones go
        cache.pop(0)
    text = pm.saveToString()
    nominal_text = "" if nm is None else (text if nm is pm else nm.saveToString())
    loop = module().Loop(text, nominal_text, threads)
    loop.set_joints(plant._vidx, plant._qidx, plant._cont.astype(np.uint8))
    cache.append((type(pm)(pm), None if nm is None else type(nm)(nm), threads, loop))
    return loop


class RunLogs:
    """The samples the runs keep, run-major (each run's log contiguous, as the C++ loop writes it);
    ``y``, ``s``, ``tau`` are (samples, runs, ·) views of it, as the Python loop's logs are."""

    def __init__(self, log_idx: np.ndarray, B: int, nv: int, ny: int) -> None:
        n = len(log_idx)
        self.t = np.empty(n)
        self.r = np.empty((n, 3, nv))
        self.y_rm, self.s_rm, self.tau_rm = np.empty((B, n, ny)), np.empty((B, n, nv)), np.empty((B, n, nv))
        self.y, self.s, self.tau = (a.transpose(1, 0, 2) for a in (self.y_rm, self.s_rm, self.tau_rm))


def integrate(plant, controllers, reference, dist, Q0, DQ0, XC0, t0, dt, n_steps, hold, limit, noise, rngs,
              log_idx, max_abs_state, progress, threads, friction, delay, logs: RunLogs, sample_chunk, on_diverged,
              chunk: int):
    """The compiled counterpart of the Python loop: same arguments, same logs and retired runs."""
    ctrl0 = controllers[0]
    B, nv = Q0.shape
    nc = XC0.shape[1]
    ny, n2 = 2 * nv + nc, 2 * nv
    accel = ctrl0.form == "acceleration"
    needs_nominal = accel or bool(ctrl0.model_terms)
    loop = loop_for(plant, ctrl0.nominal if needs_nominal else None, threads)
    address = type(ctrl0).kernel_address()
    terms = term_codes(ctrl0.model_terms)
    P = np.ascontiguousarray(np.stack([c._p for c in controllers]))
    Y = np.ascontiguousarray(np.concatenate([Q0, DQ0, XC0], axis=1))
    HELD, HELD_DXC, S_NOW = np.zeros((B, nv)), np.zeros((B, nc)), np.zeros((B, nv))
    MEAS = np.zeros((B, delay + 1, n2))
    NOISE_NOW = np.zeros((B, n2)) if noise is not None else _EMPTY
    alive = np.ones(B, dtype=np.uint8)
    dead_step = np.full(B, -1, dtype=np.int64)
    dead_big = np.zeros(B)
    err_step = np.full(B, -1, dtype=np.int64)
    err = np.zeros((B, 1 + ny + 3 * nv))
    lim = _EMPTY if limit is None else np.ascontiguousarray(limit, dtype=float)
    if friction is not None:
        fric, fric_eps = np.ascontiguousarray(np.stack([friction[0], friction[1]])), float(friction[2])
    else:
        fric, fric_eps = _EMPTY, 1.0
    log_idx = np.ascontiguousarray(log_idx, dtype=np.int64)
    dead: dict[int, Any] = {}
    n_samples, log_i = 0, 0
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_steps, unit="step", leave=False, mininterval=0.5)
    cb = progress if callable(progress) else None
    try:
        for c0 in range(0, n_steps + 1, chunk):
            c1 = min(c0 + chunk, n_steps + 1)
            Rk = Rh = Dk = Dh = NOISE = None  # the last chunk's samples go before this one's are made
            tk = t0 + np.arange(c0, c1 + 1) * dt
            th = tk[:-1] + 0.5 * dt
            Rk, Rh, Dk, Dh = sample_chunk(reference, dist, tk, th)  # dist is time-only here
            Rk, Rh = np.ascontiguousarray(Rk), np.ascontiguousarray(Rh)
            Dk = _EMPTY if Dk is None else np.ascontiguousarray(Dk)
            Dh = _EMPTY if Dh is None else np.ascontiguousarray(Dh)
            NOISE = _EMPTY if noise is None else _draw_chunk(noise, rngs, nv, c0, c1, hold)
            n_samples = loop.run(address, accel, terms, c0, n_steps, hold, delay, dt, tk, th, Rk, Rh, Dk, Dh,
                                 NOISE, NOISE_NOW, P, lim, fric, fric_eps, Y, HELD, HELD_DXC, S_NOW, MEAS,
                                 n_samples, alive, dead_step, dead_big, log_idx, log_i, logs.y_rm, logs.s_rm,
                                 logs.tau_rm, float(max_abs_state), err_step, err)
            # what the runs share: the logged instants and references of the chunk (log_idx is sorted)
            i0, i1 = log_i, int(np.searchsorted(log_idx, c1))
            if i1 > i0:
                at = log_idx[i0:i1] - c0
                step = int(at[1] - at[0]) if i1 - i0 > 1 else 1
                if step > 0 and (i1 - i0 < 3 or bool((np.diff(at) == step).all())):  # every k-th step: slices
                    logs.t[i0:i1] = tk[at[0]:at[-1] + 1:step]
                    logs.r[i0:i1] = Rk[at[0]:at[-1] + 1:step]
                else:
                    logs.t[i0:i1] = tk[at]
                    logs.r[i0:i1] = Rk[at]
                log_i = i1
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
    return dead


def _draw_chunk(noise, rngs, nv: int, c0: int, c1: int, hold: int) -> np.ndarray:
    """Each run's noise at the chunk's control instants, ``(instants, B, 2 nv)``: drawn from its own
    generator as the Python loop draws it (``nv`` position values, then ``nv`` velocity values)."""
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
    t, y, r = float(err[b, 0]), err[b, 1:1 + ny].copy(), err[b, 1 + ny:].reshape(3, nv).copy()
    m = np.zeros(max(ctrl.n_terms, 0))
    ctrl.model_terms_into(y[:nv], y[nv:2 * nv], m)
    try:
        type(ctrl).kernel(t, y, r, ctrl._p, m, np.zeros(ny))
    except Exception as exc:  # the law's own error, named like any law's (law, instant), the original chained
        raise KernelError(f"the law {ctrl.kind!r} raised {type(exc).__name__}: {exc} at t = {t:.6g} s"
                          + (f" (run {b})" if len(controllers) > 1 else "")) from exc
    raise FtsmcError(f"the {ctrl.kind} kernel failed in the compiled loop at t = {t:.6g} s (run {b}) but not when "
                     "called again at the same inputs; run with engine='python' to see where")


__all__ = ["CompiledLoopMissingError", "RunLogs", "available", "integrate", "loop_for", "module", "term_codes"]
