r"""A run's verdict: what a result says besides its arrays, as warnings a user cannot miss.

Each warning is a plain dict with at least ``kind``, ``joint`` (where it applies) and
``message``, plus the figures behind it:

- ``not_settled``: the tracking error of a joint is not within ``error_tol`` [rad] from some
  time on, by the end of the run (``final_error`` [rad]);
- ``torque_saturated``: a joint's torque sat at the run's ``torque_limit`` (``share`` of the
  logged samples, ``limit`` [N·m]);
- ``effort_limit``: a joint's torque went beyond its URDF effort limit without being clipped
  (``peak`` and ``limit`` [N·m], ``share``);
- ``position_limit``, ``velocity_limit``: a joint left its URDF position range [rad] or exceeded
  its velocity limit [rad/s] (``peak``, ``limit``, ``first_t`` [s]);
- ``chattering``: over the second half of the run, the RMS of a joint's torque content above
  :data:`~ftsmc.metrics.CHATTER_CUTOFF_HZ` (the ripple, ``sqrt(torque_hf_share · variance)``) is at
  least :data:`CHATTER_RIPPLE` of its late peak ``|τ|``, and sustained: the torque's total variation per
  second is at least ``2 · cutoff · ripple``, a quarter of that of a sine of that RMS at the cutoff
  (a few isolated steps carry high-frequency power too, but little variation), and at least
  :data:`CHATTER_FLOOR` of the joint's motor limit where the run has motors (its ``torque_limit``: a
  ripple of a thousandth of what the motor gives is below what a motor's current loop resolves, not
  chattering a user should act on; a URDF's effort limit alone is not taken for a motor, as
  descriptions without motors write placeholders such as the two-link arm's 1e6 N·m), and at least
  :data:`CHATTER_NUMERICAL` of the largest torque the run applies on any joint (``share``,
  ``ripple`` [N·m], ``variation`` [N·m/s]);
- ``adaptive_runaway``: an adaptive gain (a controller state whose name contains ``_hat``) ended
  :data:`RUNAWAY_GROWTH` times or more above what it was when the torque was first clipped (and
  above 1 in its own units) while the torque sat at its limit for at least :data:`RUNAWAY_CLIPPED`
  of the run: the law asks for ever more than the motors give (``state``, ``start``, ``end``,
  ``share``). The remedies: smaller adaptation rate or gains (``ftsmc tune``), or a bound that
  cannot wind up.
- ``stiff_friction``: the plant's friction on a joint is stiffer than the RK4 step resolves: its
  steepest slope (``viscous + coulomb/smoothing``, at zero velocity) times the joint's inverse inertia
  ``(M⁻¹(q0))_ii`` times ``dt`` exceeds :data:`RK4_STABILITY`, RK4's stability limit on the real axis:
  near zero velocity the step does not resolve the friction, and the run may depend on the step
  (``ratio``, ``rate`` [1/s], ``dt`` [s]).
- ``unresolved_step``: the logged velocity of a joint is not the rate of its logged angle: over the
  second half of the run (what the late figures measure; a start-up transient is not judged), the
  RMS of ``(q_{k+1} − q_k)/h − (q̇_k + q̇_{k+1})/2`` (each step's mean velocity against the trapezoid
  of the velocities at its ends) exceeds :data:`UNRESOLVED_SHARE` of the RMS velocity (and
  :data:`UNRESOLVED_FLOOR`). For a motion the step resolves the two agree to ``(ωh)²/8``; a closed loop
  stiffer than RK4 at this ``dt`` resolves (a gain beyond the step's stability region, bounded by a
  saturation) can settle in a state whose velocity at the steps' starts says nothing of the motion,
  and the run's figures are the integrator's, not the arm's (``mismatch`` [rad/s], ``velocity``
  [rad/s], ``dt`` [s]). Checked on runs logged at every step (``log_every = 1``).

Limits are checked on the logged samples (every step unless ``log_every`` > 1). They come from
``Result.meta["limits"]``, written by the simulator from the plant, so a saved run is judged
again the same way (:func:`run_warnings`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .controllers import CONTROLLERS
from .metrics import CHATTER_CUTOFF_HZ, chattering, late_start
from .results import check_meta

#: the tolerance of ``not_settled`` in a result's own warnings [rad] (the metrics' default ``error_tol``)
DEFAULT_ERROR_TOL = 1e-2
KINDS = (
    "not_settled",
    "torque_saturated",
    "effort_limit",
    "position_limit",
    "velocity_limit",
    "chattering",
    "adaptive_runaway",
    "stiff_friction",
    "unresolved_step",
)
#: ``chattering``: the least RMS ripple above the cutoff, as a share of the joint's late peak torque
CHATTER_RIPPLE = 0.02
#: ``chattering``: the least RMS ripple as a share of the joint's motor limit (where the run has one)
CHATTER_FLOOR = 1e-3
#: ``chattering``: the least RMS ripple as a share of the largest torque the run applies on any joint (below it,
#: a joint with next to no load, e.g. a wrist at rest, ripples by rounding: 2.5e-19 N·m was called chattering)
CHATTER_NUMERICAL = 1e-6
#: ``adaptive_runaway``: the least growth of an adaptive gain while clipped, and the least clipped share
RUNAWAY_GROWTH = 100.0
RUNAWAY_CLIPPED = 0.05
#: ``stiff_friction``: where RK4's stability region meets the negative real axis (λ dt ≈ −2.785)
RK4_STABILITY = 2.785
#: ``unresolved_step``: the least mismatch, as a share of the RMS velocity (a sine sampled at ω h ≈ 1.7
#: reaches it), and in rad/s
UNRESOLVED_SHARE = 0.25
UNRESOLVED_FLOOR = 1e-3


def _names(result) -> list[str]:
    names = result.meta.get("joint_names")
    if isinstance(names, list) and len(names) == result.nv:
        return [str(n) for n in names]
    return [f"joint {j + 1}" for j in range(result.nv)]


def joint_limits(meta: dict[str, Any], key: str, n: int) -> np.ndarray:
    """A run's URDF limit ``key`` (``effort``, ``velocity``, ``lower``, ``upper``) per joint, from its
    ``meta["limits"]``: nan where the description gives none (a None, or no such limit at all)."""
    limits = meta.get("limits")
    v = limits.get(key) if isinstance(limits, dict) else None
    if not v:
        return np.full(n, np.nan)
    return np.asarray(v, dtype=float).reshape(n)


def _plant_hint(meta: dict[str, Any]) -> str:
    """What the run's motors and sensors change for the law (it was designed for instant torque and
    measured velocities), as the first part of a remedy; empty without them."""
    parts = []
    act = meta.get("actuator") if isinstance(meta.get("actuator"), dict) else {}
    sens = meta.get("sensing") if isinstance(meta.get("sensing"), dict) else {}
    if act.get("bandwidth"):  # type: ignore[union-attr]
        parts.append(f"motors lagging at {', '.join(f'{x:g}' for x in act['bandwidth'])} Hz")  # type: ignore[index]
    if act.get("slew_rate"):  # type: ignore[union-attr]
        parts.append(f"a torque slew limit of {', '.join(f'{x:g}' for x in act['slew_rate'])} N·m/s")  # type: ignore[index]
    if sens.get("velocity", "measured") != "measured":  # type: ignore[union-attr]
        parts.append(f"velocities estimated ({sens['velocity']})")  # type: ignore[index]
    if not parts:
        return ""
    return (
        f"; with {' and '.join(parts)} the law also sees a plant it was not designed for: a run without "
        "them tells their effect; ftsmc tune --cases-file with these tables tunes for them"
    )


def _adaptation_hint(meta: dict[str, Any]) -> str:
    return _rate_hint(meta) + _plant_hint(meta)


def _rate_hint(meta: dict[str, Any]) -> str:
    ctrl = meta.get("controller") if isinstance(meta.get("controller"), dict) else {}
    params = ctrl.get("params") if isinstance(ctrl.get("params"), dict) else {}  # type: ignore[union-attr]
    rate = params.get("adaptation_rate")  # type: ignore[union-attr]
    if rate is not None:
        return (
            f"; the adaptive bound may build up too slowly: raise adaptation_rate (now {rate:g}; e.g. "
            f"--param adaptation_rate={max(10.0, 10 * float(rate)):g}) or run longer"
        )
    return "; run longer, raise the gains, or check the reference is reachable"


def run_warnings(result, error_tol: float = DEFAULT_ERROR_TOL) -> list[dict[str, Any]]:
    """The warnings of ``result`` (see the module docstring); an empty list for a clean run. Its ``meta`` is
    checked first, as :meth:`ftsmc.Result.load` checks a file's: an entry of the wrong kind (a string where a
    limit belongs) is a :class:`~ftsmc.errors.ResultFileError` naming it, not a failure deep in a check."""
    meta = dict(result.meta) if isinstance(result.meta, dict) else {}
    nv = result.q.shape[1]
    lim = meta.get("torque_limit")
    if isinstance(lim, (int, float)) and not isinstance(lim, bool):  # one limit for every joint, as judged below
        meta["torque_limit"] = [float(lim)] * nv
    check_meta(Path("the run"), meta, nv)
    return batch_warnings([result], error_tol)[0]


def batch_warnings(results, error_tol: float = DEFAULT_ERROR_TOL) -> list[list[dict[str, Any]]]:
    """:func:`run_warnings` of each of ``results`` (runs of one plant and one set of options, e.g.
    one :func:`ftsmc.simulate_batch`), each check one vectorised pass over all runs and joints at
    once; dicts are built only for what it flags. Runs of different lengths are judged apart."""
    out: list[list[dict[str, Any]]] = [[] for _ in results]
    groups: list[list[int]] = []  # runs judged together: one shape, one plant's names and limits, one torque limit
    for i, r in enumerate(results):
        for g in groups:
            head = results[g[0]]
            if head.q.shape == r.q.shape and all(head.meta.get(k) == r.meta.get(k) for k in _SHARED):
                g.append(i)
                break
        else:
            groups.append([i])
    for g in groups:
        for i, w in zip(g, _warnings([results[i] for i in g], error_tol)):
            out[i] = _reconcile(results[i], w)
    return out


def _reconcile(result, warned: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One run's remedies made to agree (issue 36: ``not_settled`` said to raise ``adaptation_rate`` 10×
    while ``adaptive_runaway`` said to lower it). Where the torque sat at its limit (``torque_saturated``
    for :data:`RUNAWAY_CLIPPED` of the run or more) or an adaptive gain ran away, a joint that did not
    settle is told the motors' limit is the cause, not a slow adaptation; where q̇ was estimated, the
    estimate's error is named beside it."""
    clipped = any(
        w["kind"] == "adaptive_runaway" or (w["kind"] == "torque_saturated" and w["share"] >= RUNAWAY_CLIPPED)
        for w in warned
    )
    estimate = ""
    if result.dq_est is not None:
        err = np.sqrt(np.mean((np.asarray(result.dq_est) - np.asarray(result.dq)) ** 2, axis=0))
        j = int(np.argmax(err))
        estimate = (
            f"; q̇ was estimated ({(result.meta.get('sensing') or {}).get('velocity', 'estimated')}), its RMS error "
            f"up to {err[j]:.3g} rad/s ({_names(result)[j]}): the law acts on that error (a finer encoder, "
            "another estimator or its parameters, --sensing)"
        )
    if not clipped and not estimate:
        return warned
    for w in warned:
        if w["kind"] != "not_settled":
            continue
        base = w["message"].split("; ", 1)[0]
        if clipped:
            base += (
                "; the torque sat at its limit (torque_saturated, adaptive_runaway): the motors do not give "
                "what the motion asks, and a faster adaptation would not help: a gentler reference or start, "
                "or gains tuned within the limits (ftsmc tune)"
            )
        else:
            base += _rate_hint(result.meta)
        w["message"] = base + _plant_hint(result.meta) + estimate
    return warned


#: what runs judged together share (their first run's are used for all)
_SHARED = ("joint_names", "limits", "torque_limit")


def _over_time(reduce, X: np.ndarray) -> np.ndarray:
    """``reduce(X, axis=1)`` of ``X (runs, N, nv)``, each run's joint reduced along its own
    contiguous samples (a copy first: numpy reduces the time axis of this layout 16× slower, a few
    joints at a time); for max and min, exact in any order."""
    return reduce(np.ascontiguousarray(X.transpose(0, 2, 1)), axis=2)


def _warnings(results, error_tol: float) -> list[list[dict[str, Any]]]:
    """The warnings of runs of one shape, one plant's limits and one torque limit."""
    first = results[0]
    n = first.nv
    names = _names(first)
    meta = first.meta
    if len(results) == 1:  # no copy for a single run
        E_last, TAU = np.abs(first.e[-1])[None], np.abs(first.tau)[None]
    else:
        E_last = np.abs(np.stack([r.e[-1] for r in results]))
        TAU = np.abs(np.stack([r.tau for r in results]))
    out: list[list[dict[str, Any]]] = [[] for _ in results]
    # not settled: |e| > tol at some sample up to and including the last one
    for b, j in zip(*np.nonzero(~(E_last <= error_tol))):
        r, final = results[b], E_last[b, j]
        t_end = float(np.asarray(r.t)[-1])
        out[b].append(
            {
                "kind": "not_settled",
                "joint": names[j],
                "final_error": float(final),
                "tol": error_tol,
                "message": f"{names[j]}: not settled, |e| = {final:.3g} rad > {error_tol:g} rad at the end "
                f"(t = {t_end:.6g} s){_adaptation_hint(r.meta)}",
            }
        )
    peak = _over_time(np.max, TAU)
    lim = meta.get("torque_limit")
    if lim is not None:
        lim = np.broadcast_to(np.asarray(lim, dtype=float), (n,))
        for b, j in zip(*np.nonzero(peak >= lim * (1 - 1e-12))):
            share = float(np.mean(TAU[b, :, j] >= lim[j] * (1 - 1e-12)))
            out[b].append(
                {
                    "kind": "torque_saturated",
                    "joint": names[j],
                    "share": share,
                    "limit": float(lim[j]),
                    "message": f"{names[j]}: torque at its limit {lim[j]:g} N·m for {100 * share:.3g} % of the run",
                }
            )
        _runaway(results, TAU, lim, out)
    _chattering(results, names, out)
    _stiff_friction(results, names, out)
    _unresolved(results, names, out)
    limits = meta.get("limits") if isinstance(meta.get("limits"), dict) else {}
    if not limits:
        return out
    effort = joint_limits(meta, "effort", n)
    over = peak > effort * (1 + 1e-9)  # comparisons with nan (no limit) are False, without a warning
    for b, j in zip(*np.nonzero(over)) if over.any() else ():
        share = float(np.mean(TAU[b, :, j] > effort[j] * (1 + 1e-9)))
        out[b].append(
            {
                "kind": "effort_limit",
                "joint": names[j],
                "peak": float(peak[b, j]),
                "limit": float(effort[j]),
                "share": share,
                "message": f"{names[j]}: torque reached {peak[b, j]:.4g} N·m, beyond its URDF effort limit "
                f'{effort[j]:g} N·m ({100 * share:.3g} % of the run); this run does not clip it (torque_limit = "urdf" '
                "would)",
            }
        )
    lower, upper = joint_limits(meta, "lower", n), joint_limits(meta, "upper", n)
    has_range = np.isfinite(lower).any() or np.isfinite(upper).any()
    vel = joint_limits(meta, "velocity", n)
    Q = (first.q[None] if len(results) == 1 else np.stack([r.q for r in results])) if has_range else None
    outside = (
        ((_over_time(np.min, Q) < lower) | (_over_time(np.max, Q) > upper))  # type: ignore[arg-type]
        if has_range
        else np.zeros((len(results), n), bool)
    )
    for b, j in zip(*np.nonzero(outside)) if outside.any() else ():
        t, qj = np.asarray(results[b].t), Q[b, :, j]  # type: ignore[index]
        bad = (qj < lower[j]) | (qj > upper[j])
        k = int(np.argmax(np.abs(qj - np.clip(qj, lower[j], upper[j]))))
        first_t = float(t[np.argmax(bad)])
        out[b].append(
            {
                "kind": "position_limit",
                "joint": names[j],
                "peak": float(qj[k]),
                "limit": [float(lower[j]), float(upper[j])],
                "first_t": first_t,
                "message": f"{names[j]}: reached {qj[k]:.4g} rad, outside its limits [{lower[j]:.4g}, "
                f"{upper[j]:.4g}] rad (first at t = {first_t:.4g} s): the real arm cannot take "
                "this pose",
            }
        )
    if not np.isfinite(vel).any():
        return out
    DQ = first.dq[None] if len(results) == 1 else np.stack([r.dq for r in results])
    speed = _over_time(np.max, np.abs(DQ))
    fast = speed > vel
    for b, j in zip(*np.nonzero(fast)) if fast.any() else ():
        t = np.asarray(results[b].t)
        first_t = float(t[np.argmax(np.abs(DQ[b, :, j]) > vel[j])])
        out[b].append(
            {
                "kind": "velocity_limit",
                "joint": names[j],
                "peak": float(speed[b, j]),
                "limit": float(vel[j]),
                "first_t": first_t,
                "message": f"{names[j]}: speed reached {speed[b, j]:.4g} rad/s, beyond its limit {vel[j]:g} "
                f"rad/s (first at t = {first_t:.4g} s)",
            }
        )
    return out


def _motor_limit(meta: dict[str, Any], n: int) -> np.ndarray:
    """Each joint's motor limit [N·m]: the run's ``torque_limit``; nan without one."""
    lim = meta.get("torque_limit")
    if lim is None:
        return np.full(n, np.nan)
    out = np.broadcast_to(np.asarray(lim, dtype=float), (n,)).copy()
    out[~((out > 0) & np.isfinite(out))] = np.nan  # an MJCF joint without an actuator's limit: inf
    return out


def _chattering(results, names: list[str], out: list[list[dict[str, Any]]]) -> None:
    """``chattering`` warnings (see the module docstring)."""
    t = np.asarray(results[0].t)
    TAU = results[0].tau[None] if len(results) == 1 else np.stack([r.tau for r in results])
    tv, share = chattering(t, TAU)
    k0 = late_start(t)
    if TAU.shape[1] - k0 < 2:
        return
    late = np.ascontiguousarray(TAU[:, k0:].transpose(0, 2, 1))  # (runs, nv, samples)
    late_peak = np.abs(late).max(axis=2)
    with np.errstate(invalid="ignore"):
        ripple = np.sqrt(share * late.var(axis=2))
        flagged = (ripple >= CHATTER_RIPPLE * late_peak) & (late_peak > 0) & (tv >= 2 * CHATTER_CUTOFF_HZ * ripple)
        floor = CHATTER_FLOOR * _motor_limit(results[0].meta, TAU.shape[2])
        flagged &= ~(ripple < floor)  # no floor (nan) where the joint has no limit
        # a ripple a millionth of the largest torque the run applies on any joint is rounding, not a motor's motion
        flagged &= ~(ripple < CHATTER_NUMERICAL * np.abs(TAU).max(axis=(1, 2))[:, None])
    for b, j in zip(*np.nonzero(flagged)) if flagged.any() else ():
        out[b].append(
            {
                "kind": "chattering",
                "joint": names[j],
                "share": float(share[b, j]),
                "ripple": float(ripple[b, j]),
                "variation": float(tv[b, j]),
                "message": f"{names[j]}: the torque chatters: a ripple of {ripple[b, j]:.3g} N·m RMS above "
                f"{CHATTER_CUTOFF_HZ:g} Hz over the second half ({100 * ripple[b, j] / late_peak[b, j]:.3g} "
                f"% of its peak, {100 * share[b, j]:.3g} % of its power), total variation "
                f"{tv[b, j]:.3g} N·m/s; a boundary layer (boundary_layer, eps) or smaller "
                "switching gains smooth it",
            }
        )


def _runaway(results, TAU: np.ndarray, lim: np.ndarray, out: list[list[dict[str, Any]]]) -> None:
    """``adaptive_runaway`` warnings (see the module docstring)."""
    names = results[0].meta.get("state_names")
    if not isinstance(names, list):
        return
    hats = [i for i, nm in enumerate(names) if isinstance(nm, str) and "_hat" in nm]
    if not hats:
        return
    clipped = (TAU >= lim * (1 - 1e-12)).any(axis=2)  # (runs, N): some joint at its limit
    for b, r in enumerate(results):
        if r.xc.shape[1] != len(names) or not clipped[b].any():  # type: ignore[index]
            continue
        share = float(np.mean(clipped[b]))  # type: ignore[index]
        if share < RUNAWAY_CLIPPED:
            continue
        k = int(np.argmax(clipped[b]))  # type: ignore[index]
        for i in hats:
            start, end = float(abs(r.xc[k, i])), float(abs(r.xc[-1, i]))
            if end >= RUNAWAY_GROWTH * max(start, 1.0):
                out[b].append(
                    {
                        "kind": "adaptive_runaway",
                        "joint": names[i],
                        "state": names[i],
                        "start": start,
                        "end": end,
                        "share": share,
                        "message": f"{names[i]} ran away while the torque was clipped: {start:.3g} → "
                        f"{end:.3g} ({100 * share:.3g} % of the run at the torque limit); lower "
                        "adaptation_rate or the gains (ftsmc tune finds gains within the motors' "
                        "limits)" + _bounding_hint(r.meta),
                    }
                )


def _bounding_hint(meta: dict[str, Any]) -> str:
    """What the run's law could change to bound its adaptive law (its ``Params.runaway_remedies``), if anything."""
    ctrl: dict[str, Any] = meta["controller"] if isinstance(meta.get("controller"), dict) else {}
    params: dict[str, Any] = ctrl["params"] if isinstance(ctrl.get("params"), dict) else {}
    kind = ctrl.get("kind")
    law = CONTROLLERS.get(kind) if isinstance(kind, str) else None
    left = law.Params.runaway_remedies(params) if law is not None else []
    if not left:
        return ""
    return f", or bound the adaptive law (the {law.__name__}'s variants: {'; '.join(left)}; docs/method.md)"  # type: ignore[union-attr]


def _stiff_friction(results, names: list[str], out: list[list[dict[str, Any]]]) -> None:
    """``stiff_friction`` warnings (see the module docstring), from ``meta["friction_step"]``."""
    for b, r in enumerate(results):
        ratios, dt = r.meta.get("friction_step"), r.meta.get("dt")
        if not isinstance(ratios, list) or len(ratios) != len(names) or not dt:
            continue
        for j, ratio in enumerate(ratios):
            if ratio > RK4_STABILITY:
                rate = ratio / dt
                out[b].append(
                    {
                        "kind": "stiff_friction",
                        "joint": names[j],
                        "ratio": float(ratio),
                        "rate": float(rate),
                        "dt": float(dt),
                        "message": f"{names[j]}: the friction is stiffer than the step resolves: its slope over "
                        f"the joint's inertia, {rate:.3g} 1/s, times dt = {dt:g} s is {ratio:.3g} > "
                        f"{RK4_STABILITY:g} (RK4's stability limit): near zero velocity the step does not resolve "
                        f"it and the run may depend on dt; check with dt <= {RK4_STABILITY / rate:.2g} s "
                        "or a larger friction.smoothing",
                    }
                )


def _unresolved(results, names: list[str], out: list[list[dict[str, Any]]]) -> None:
    """``unresolved_step`` warnings (see the module docstring)."""
    first = results[0]
    t = np.asarray(first.t)
    k0 = late_start(t)
    if len(t) - k0 < 3 or first.meta.get("log_every", 1) != 1:
        return
    h = np.diff(t[k0:])[None, :, None]
    Q = first.q[None, k0:] if len(results) == 1 else np.stack([r.q[k0:] for r in results])
    V = first.dq[None, k0:] if len(results) == 1 else np.stack([r.dq[k0:] for r in results])
    trap = 0.5 * (V[:, 1:] + V[:, :-1])
    mismatch = np.sqrt(_over_time(np.mean, (np.diff(Q, axis=1) / h - trap) ** 2))
    velocity = np.sqrt(_over_time(np.mean, trap * trap))
    flagged = (mismatch > UNRESOLVED_SHARE * velocity) & (mismatch > UNRESOLVED_FLOOR)
    for b, j in zip(*np.nonzero(flagged)) if flagged.any() else ():
        dt = results[b].meta.get("dt")
        out[b].append(
            {
                "kind": "unresolved_step",
                "joint": names[j],
                "mismatch": float(mismatch[b, j]),
                "velocity": float(velocity[b, j]),
                "dt": None if dt is None else float(dt),
                "message": f"{names[j]}: the step does not resolve the closed loop: over the second half the "
                f"logged velocity is off the rate of the logged angle by {mismatch[b, j]:.3g} rad/s RMS (the "
                f"velocity's RMS {velocity[b, j]:.3g} rad/s); the run's figures are the integrator's, not the "
                f"arm's: use a smaller dt{'' if dt is None else f' (now {float(dt):g} s)'} or softer gains",
            }
        )


def format_warnings(warnings: list[dict[str, Any]]) -> str:
    """One line per warning: ``warning [kind] message``."""
    return "\n".join(f"warning [{w['kind']}] {w['message']}" for w in warnings)


__all__ = [
    "CHATTER_RIPPLE",
    "CHATTER_FLOOR",
    "DEFAULT_ERROR_TOL",
    "KINDS",
    "RK4_STABILITY",
    "RUNAWAY_CLIPPED",
    "RUNAWAY_GROWTH",
    "batch_warnings",
    "format_warnings",
    "joint_limits",
    "run_warnings",
]
