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
  its velocity limit [rad/s] (``peak``, ``limit``, ``first_t`` [s]).

Limits are checked on the logged samples (every step unless ``log_every`` > 1). They come from
``Result.meta["limits"]``, written by the simulator from the plant, so a saved run is judged
again the same way (:func:`run_warnings`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: the tolerance of ``not_settled`` in a result's own warnings [rad] (the metrics' default ``error_tol``)
DEFAULT_ERROR_TOL = 1e-2
KINDS = ("not_settled", "torque_saturated", "effort_limit", "position_limit", "velocity_limit")


def _names(result) -> list[str]:
    names = result.meta.get("joint_names")
    if isinstance(names, list) and len(names) == result.nv:
        return [str(n) for n in names]
    return [f"joint {j + 1}" for j in range(result.nv)]


def _limit(meta_limits: dict[str, Any], key: str, n: int) -> np.ndarray:
    """A limit per joint (nan where the description has none; None converts to nan)."""
    v = meta_limits.get(key)
    if v is None:
        return np.full(n, np.nan)
    return np.asarray(v, dtype=float).reshape(n)


def _adaptation_hint(meta: dict[str, Any]) -> str:
    ctrl = meta.get("controller") if isinstance(meta.get("controller"), dict) else {}
    params = ctrl.get("params") if isinstance(ctrl.get("params"), dict) else {}
    rate = params.get("adaptation_rate")
    if rate is not None:
        return (f"; the adaptive bound may build up too slowly: raise adaptation_rate (now {rate:g}; e.g. "
                f"--param adaptation_rate={max(10.0, 10 * float(rate)):g}) or run longer")
    return "; run longer, raise the gains, or check the reference is reachable"


def run_warnings(result, error_tol: float = DEFAULT_ERROR_TOL) -> list[dict[str, Any]]:
    """The warnings of ``result`` (see the module docstring); an empty list for a clean run.
    Each check is one vectorised pass over the joints; dicts are built only for what it flags."""
    n = result.nv
    names = _names(result)
    meta = result.meta
    t = np.asarray(result.t)
    out: list[dict[str, Any]] = []
    # not settled: |e| > tol at some sample up to and including the last one
    final = np.abs(result.e[-1])
    hint = None
    for j in np.flatnonzero(~(final <= error_tol)):
        hint = _adaptation_hint(meta) if hint is None else hint
        out.append({"kind": "not_settled", "joint": names[j], "final_error": float(final[j]), "tol": error_tol,
                    "message": f"{names[j]}: not settled, |e| = {final[j]:.3g} rad > {error_tol:g} rad at the end "
                               f"(t = {t[-1]:.6g} s){hint}"})
    tau = np.abs(result.tau)
    peak = tau.max(axis=0)
    lim = meta.get("torque_limit")
    if lim is not None:
        lim = np.broadcast_to(np.asarray(lim, dtype=float), (n,))
        for j in np.flatnonzero(peak >= lim * (1 - 1e-12)):
            share = float(np.mean(tau[:, j] >= lim[j] * (1 - 1e-12)))
            out.append({"kind": "torque_saturated", "joint": names[j], "share": share, "limit": float(lim[j]),
                        "message": f"{names[j]}: torque at its limit {lim[j]:g} N·m for {100 * share:.3g} % "
                                   "of the run"})
    limits = meta.get("limits") if isinstance(meta.get("limits"), dict) else {}
    if not limits:
        return out
    effort = _limit(limits, "effort", n)
    over = peak > effort * (1 + 1e-9)  # comparisons with nan (no limit) are False, without a warning
    for j in (np.flatnonzero(over) if over.any() else ()):
        share = float(np.mean(tau[:, j] > effort[j] * (1 + 1e-9)))
        out.append({"kind": "effort_limit", "joint": names[j], "peak": float(peak[j]), "limit": float(effort[j]),
                    "share": share,
                    "message": f"{names[j]}: torque reached {peak[j]:.4g} N·m, beyond its URDF effort limit "
                               f"{effort[j]:g} N·m ({100 * share:.3g} % of the run); torque_limit = \"urdf\" clips "
                               "it there"})
    lower, upper = _limit(limits, "lower", n), _limit(limits, "upper", n)
    q = result.q
    outside = (q.min(axis=0) < lower) | (q.max(axis=0) > upper)
    for j in (np.flatnonzero(outside) if outside.any() else ()):
        qj = q[:, j]
        bad = (qj < lower[j]) | (qj > upper[j])
        k = int(np.argmax(np.abs(qj - np.clip(qj, lower[j], upper[j]))))
        first = float(t[np.argmax(bad)])
        out.append({"kind": "position_limit", "joint": names[j], "peak": float(qj[k]),
                    "limit": [float(lower[j]), float(upper[j])], "first_t": first,
                    "message": f"{names[j]}: reached {qj[k]:.4g} rad, outside its limits [{lower[j]:.4g}, "
                               f"{upper[j]:.4g}] rad (first at t = {first:.4g} s): the real arm cannot take this "
                               "pose"})
    vel = _limit(limits, "velocity", n)
    speed = np.abs(result.dq).max(axis=0)
    fast = speed > vel
    for j in (np.flatnonzero(fast) if fast.any() else ()):
        first = float(t[np.argmax(np.abs(result.dq[:, j]) > vel[j])])
        out.append({"kind": "velocity_limit", "joint": names[j], "peak": float(speed[j]), "limit": float(vel[j]),
                    "first_t": first,
                    "message": f"{names[j]}: speed reached {speed[j]:.4g} rad/s, beyond its limit {vel[j]:g} "
                               f"rad/s (first at t = {first:.4g} s)"})
    return out


def format_warnings(warnings: list[dict[str, Any]]) -> str:
    """One line per warning: ``warning [kind] message``."""
    return "\n".join(f"warning [{w['kind']}] {w['message']}" for w in warnings)


__all__ = ["DEFAULT_ERROR_TOL", "KINDS", "format_warnings", "run_warnings"]
