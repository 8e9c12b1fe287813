r"""Gains for your arm: a robust, saturation-aware gain search over a set of cases.

``tune(controller, arm, out)`` looks for the parameters of one law (built-in or plug-in) that
track well on one arm in every case of a **robustness set** (default: :data:`ftsmc.compare.CASES`,
the benchmark's ten cases scaled to the arm's motors, with its reference, horizon and step, and
:data:`ftsmc.compare.ROBUSTNESS_CASES`: a start 0.3 rad above and below, the plant's rotor inertia halved and doubled,
its damping doubled), then checks them on **held-out cases** the search never saw (default:
:data:`ftsmc.compare.HELDOUT_CASES` and :data:`ftsmc.compare.HELDOUT_ROBUSTNESS_CASES`).

**Objective** (minimised), of a candidate's runs over the search cases :math:`c = 1 … K`:

.. math::

    \ell_c = \log_{10} \max(\mathrm{RMS}_c, e_\text{floor}), \qquad
    J = \tfrac12 \Big( \frac{1}{K} \sum_c \ell_c + \max_c \ell_c \Big)

with :math:`\mathrm{RMS}_c` the RMS tracking error over the second half of case :math:`c` [rad],
:data:`ERROR_FLOOR` = 1e-4 rad (below it a case counts as tracked: the search gains nothing by
pushing an easy case further while a hard one lags), and a failed or diverged run counted as
:data:`FAILED_RAD` = 100 rad. The mean rewards every case, the worst-case term robustness: a set
that tracks nine cases and lets one drift is worse than one that tracks all ten a little less.

**Constraints**, per case; a candidate that breaks any is *infeasible*:

- no flailing: :math:`\mathrm{RMS}_c \le` :data:`ftsmc.compare.FLAIL_RAD` (1 rad), and the run did
  not fail;
- the arm's limits, over the **whole run**, the start included: every joint's :math:`|\tau_j| <` its
  effort limit (the runs clip the torque at the URDF limits: reaching the limit breaks it), its
  :math:`|\dot q_j| \le` its velocity limit and :math:`q_j` within its position range, as the URDF
  gives them (``allow_startup`` [s], ``--allow-startup``: the effort limit reached only within the
  first seconds of a case is allowed, where the user asks for it — a drive clipping its torque at the
  start is what the runs simulate, while a velocity or position breach trips a real arm's safety stop,
  so those two are judged over the whole run regardless); each violation names the joints;
- chattering: the worst joint's torque variation per second over the second half
  (:mod:`ftsmc.metrics`) at most ``chattering_factor`` (default 3) times that of the reference
  gains in the same case;
- a resolved run: the verdict's ``unresolved_step`` (the logged velocity of a joint is not the rate
  of its angle, :mod:`ftsmc.verdict`) makes the case's figures the integrator's, not the gains';
  gains that only track through an artefact of the step are not gains for the arm.

An infeasible candidate is scored :math:`1 + \max(J, 0) + \sum v`, its violations :math:`v`
(how far over each limit, in decades or shares) summed, so every infeasible candidate ranks below
every feasible one (:math:`J \le 0` there) and the search still sees which is closer to feasible.

The **reference gains** are the benchmark's gain rule for the law (:data:`ftsmc.compare.GAINS`:
the paper's gains, adaptation rate 10), or the law's defaults, with what the law asks a tune to hold
(``Params.tune_defaults``: ANFNFSMC's per-joint bound in N·m, ``adaptation = "torque"``, its switching
term on ``s``, ``switching_on = "s"``; ``fixed``
overrides it); they are the first candidate.

**Cases reach their reference** (``reach``, default): each case's reference is reached first from the case's
start (:func:`ftsmc.references.reaching`), so no case starts with a step.

**Judged in order, stopped early** (``prune``, default; :func:`judge_in_order`): a generation's candidates have their
cases judged in one order (where the best candidate so far errs most, then where most broke a constraint), in
:data:`STAGES`, up to the first breach or a stage after which the candidate's least objective cannot beat the
:data:`PRUNE_RANK`-th best judged in full by :data:`PRUNE_MARGIN`; the cases after the stop are not run, and the
verdicts are the same when they are (``prune=False``).

**Search**: the law's declared search intervals (``param(..., search=(lo, hi))``, on a log
scale where ``hi/lo ≥ 10``), overridable; Optuna's CMA-ES sampler (``cmaes``) after
``startup`` random candidates, warm-started from them; each generation of candidates ×
cases runs as batched sweep chunks (:func:`ftsmc.sweep.sweep`) on a local pool or any executor
(Dask's included). The study lives in ``out/study.journal`` (Optuna's file journal) and every run
in the sweep log ``out/evals/results.jsonl``, so a tune killed at any point resumes from ``out``
with no run lost or repeated; with one ``seed``, the same budget gives the same best anywhere.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from . import compare as cmp
from ._io import atomic_write_text, json_ready
from .controllers import CONTROLLERS, load_plugin
from .errors import FtsmcError, ParameterError, UnknownNameError
from .options import DEFAULT_ENGINE, ENGINES
from .plants.mujoco import MujocoEngine
from .robots import load_robot, robot_names
from .scenarios import Scenario
from .sensing import ESTIMATORS
from .sweep import _warm_up, parse_warnings, run_id, sweep

#: below this late RMS error a case counts as tracked [rad]
ERROR_FLOOR = 1e-4
#: the late RMS error a failed or diverged run counts as [rad]
FAILED_RAD = 100.0
#: random candidates before CMA-ES by default (the reference gains the first of them)
STARTUP = 35
#: the default chattering limit: times the reference gains' torque variation in the same case
CHATTERING_FACTOR = 3.0
#: the step at which the best gains are validated by default: ``ftsmc compare``'s [s]
VALIDATE_DT = 5e-4
#: how many of the search's best trials are run on the search cases at the validation step, the best
#: there chosen (the search's step can flatter a candidate: a torque that chatters at the step's
#: Nyquist rate varies twice as much per second at half the step)
FINALISTS = 5
#: the largest seed (CMA-ES is seeded ``seed + 1``, which numpy takes below 2**32)
MAX_SEED = 2**32 - 2
#: the version of the tune folder's layout and objective (a folder of another is not resumed)
FORMAT = 5


@dataclass(frozen=True)
class Dimension:
    """One searched parameter: ``lo ≤ value ≤ hi``, sampled on a log scale if ``log``."""

    name: str
    lo: float
    hi: float
    log: bool

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def reference_params(kind: str, fixed: dict[str, Any] | None = None) -> dict[str, Any]:
    """The reference gains of law ``kind``: the benchmark's gain rule (its first entry of that kind in
    :data:`ftsmc.compare.GAINS`), else the law's defaults (an empty override), with what the law asks a
    tune to hold (its ``Params.tune_defaults``: ANFNFSMC's ``adaptation = "torque"``, ``switching_on = "s"``).
    That variant is held as a whole: where ``fixed`` names any of its fields, none of it is held (the
    others keep the law's defaults unless ``fixed`` names them too: ``adaptation = "paper"`` alone is the
    paper's law)."""
    defaults = getattr(CONTROLLERS[kind].Params, "tune_defaults", {}) if kind in CONTROLLERS else {}
    if not isinstance(defaults, dict) or not all(isinstance(k, str) for k in defaults):
        raise ParameterError(
            f"{kind}.Params.tune_defaults", "be a table {parameter: value} the law asks a tune to hold", defaults
        )
    held = dict(defaults)
    if set(held) & set(fixed or {}):
        held = {}
    for k, params in cmp.GAINS.values():
        if k == kind:
            return {**params, **held}
    return held


#: a searched or held name of the velocity estimator's, not the law's: ``sensing.lipschitz``
SENSING = "sensing."


def _split(params: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(law's, estimator's)`` of a candidate's or a ``fixed`` table's names (``sensing.NAME`` → ``NAME``)."""
    law = {k: v for k, v in params.items() if not k.startswith(SENSING)}
    return law, {k[len(SENSING) :]: v for k, v in params.items() if k.startswith(SENSING)}


def tuned_for(scenarios: Sequence[Scenario]) -> dict[str, Any]:
    """The sensing of a tune's search cases, as :attr:`TuneResult.tuned_for` and ``best.toml`` hold it."""
    estimating = sum(1 for s in scenarios if (s.sensing or {}).get("velocity", "measured") != "measured")
    velocity = "measured" if estimating == 0 else "estimated" if estimating == len(scenarios) else "mixed"
    out: dict[str, Any] = {"velocity": velocity, "estimating_cases": estimating, "cases": len(scenarios)}
    estimator = estimator_of(scenarios)
    if estimator is not None:
        out["estimator"] = estimator
    return out


def _changes_the_model(s: Scenario) -> bool:
    """Whether a case's plant differs from the description the law's model is: its masses, payload, rotor
    inertia, damping or friction."""
    return (
        s.mass_scale != 1.0
        or s.payload != 0.0
        or s.armature is not None
        or any(getattr(s, k) != 1.0 for k in ("armature_scale", "damping_scale", "friction_scale"))
    )


def estimator_of(scenarios: Sequence[Scenario]) -> str | None:
    """The velocity estimator the cases use (``sensing.velocity``), ``None`` if none does; cases of two
    estimators are refused (their parameters differ)."""
    names = {(s.sensing or {}).get("velocity") for s in scenarios} & set(ESTIMATORS)
    if len(names) > 1:
        raise ParameterError(
            "cases", "estimate the velocity with one estimator (to search its parameters)", sorted(names)
        )
    return next(iter(names), None)


def candidate_scenarios(
    which: list[Scenario], held: dict[str, Any], params: dict[str, Any], estimator: str | None
) -> list[Scenario]:
    """The cases ``which`` with the values ``held`` (the reference gains and the ``fixed`` table) then a
    candidate's ``params`` on top: the law's parameters, and the estimator's (``sensing.NAME``) in the
    cases that estimate the velocity with ``estimator``. A run's id is its scenario's hash: the same
    gains in the same case are the same logged run."""
    law, sens = _split({**held, **params})
    out = []
    for s in which:
        v = s.vary({**s.to_dict(), "params": law})  # params is a per-run field: only it is checked again
        if sens and (s.sensing or {}).get("velocity") == estimator:
            v = v.replace(sensing={**(s.sensing or {}), **sens})  # not per-run: checked as a new scenario
        out.append(v)
    return out


def sensing_space(
    estimator: str | None, space: dict[str, tuple[float, float]], fixed: dict[str, Any]
) -> list[Dimension]:
    """The searched estimator parameters (``space``'s ``sensing.NAME`` intervals, minus ``fixed``'s):
    parameters of the cases' ``estimator``, inside their ranges."""
    if not space and not fixed:
        return []
    if estimator is None:
        name = next(iter(space or fixed))
        raise ParameterError(
            "space" if space else "fixed",
            "name sensing.* parameters only for search cases that estimate the velocity (sensing.velocity)",
            SENSING + name,
        )
    params = {p.name: p for p in ESTIMATORS[estimator].params}
    out = []
    for name in {**space, **fixed}:
        if name not in params:
            raise ParameterError(
                "space" if name in space else "fixed",
                f"name parameters of the {estimator!r} estimator (sensing.{', sensing.'.join(params)})",
                SENSING + name,
            )
    for name, iv in space.items():
        if name in fixed:
            continue
        p = params[name]
        if not (_is_interval(iv) and p.lo < iv[0] and iv[1] <= p.hi):
            raise ParameterError(f"space[sensing.{name}]", f"be an interval lo < hi inside ({p.lo:g}, {p.hi:g}]", iv)
        lo, hi = float(iv[0]), float(iv[1])
        out.append(Dimension(SENSING + name, lo, hi, lo > 0 and hi / lo >= 10))
    return out


def _is_interval(iv: Any) -> bool:
    """``(lo, hi)`` of finite real numbers with ``lo < hi``."""
    return (
        isinstance(iv, (tuple, list))
        and len(iv) == 2
        and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in iv)
        and iv[0] < iv[1]
    )


def search_space(
    kind: str,
    space: dict[str, tuple[float, float]] | None = None,
    fixed: dict[str, Any] | None = None,
    allow_empty: bool = False,
) -> list[Dimension]:
    """The searched parameters of law ``kind``: its declared search intervals, with ``space``
    adding or replacing intervals and ``fixed`` removing parameters (held at the given value);
    none at all only with ``allow_empty`` (the estimator's parameters searched alone).

    Raises:
        ParameterError: a name that is not a numeric parameter of the law, or an interval that is
            not ``lo < hi`` inside the parameter's allowed range.
    """
    if kind not in CONTROLLERS:
        raise UnknownNameError("controller", kind, sorted(CONTROLLERS))
    P = CONTROLLERS[kind].Params
    ranges = dict(P._ranges())
    out = dict(P.search_space())
    for name, iv in (space or {}).items():
        if name not in ranges:
            raise ParameterError("space", f"name numeric parameters of {kind} ({', '.join(sorted(ranges))})", name)
        if not _is_interval(iv):
            raise ParameterError(f"space[{name}]", "be an interval (lo, hi) of finite numbers with lo < hi", iv)
        rng = ranges[name]
        # an end naming another field (kappa2 < kappa1) is checked per candidate: one the law refuses
        # is an infeasible trial
        rng = dataclasses.replace(
            rng, lo=-math.inf if isinstance(rng.lo, str) else rng.lo, hi=math.inf if isinstance(rng.hi, str) else rng.hi
        )
        for x in iv:
            try:
                rng.check(name, float(x), P())
            except ParameterError as exc:
                raise ParameterError(f"space[{name}]", f"lie inside the parameter's range ({exc})", list(iv)) from None
        out[name] = (float(iv[0]), float(iv[1]))
    for name in fixed or {}:
        out.pop(name, None)
    if not out and not allow_empty:
        raise ParameterError(
            "space", f"name at least one parameter to search ({kind} declares none, or all are fixed)", space
        )
    return [Dimension(n, lo, hi, lo > 0 and hi / lo >= 10) for n, (lo, hi) in out.items()]


# ----------------------------------------------------------------------------- judging
@dataclass(frozen=True)
class Verdict:
    """A candidate judged on its cases: ``value`` (minimised), ``objective`` (J), ``feasible`` and
    the reasons it is not (``violations``: one line each)."""

    value: float
    objective: float
    feasible: bool
    violations: tuple[str, ...]
    #: mean over the cases of log10(torque variation / the reference gains'), nan without reference
    chattering: float = float("nan")
    #: the largest |τ| / effort limit over the second halves (nan without limits)
    effort_ratio: float = float("nan")
    #: where every violation is the effort limit reached, the last time it was [s] (what ``allow_startup``
    #: would have to exceed); None where any other constraint is broken, or none
    effort_only_until: float | None = None
    #: the cases after the first breach, which the search's judging left (:func:`judge_in_order`)
    cases_left: int = 0


def judge(
    rows: Sequence[dict[str, Any]],
    reference: Sequence[dict[str, Any] | None] | None = None,
    chattering_factor: float = CHATTERING_FACTOR,
    names: Sequence[str] | None = None,
    allow_startup: float = 0.0,
) -> Verdict:
    """The objective and constraints (module docstring) of one candidate's sweep rows, one per case;
    ``reference`` the reference gains' rows of the same cases (for the chattering limit; None: no
    chattering limit); ``allow_startup`` [s] the start-up transient within which the effort limit may be
    reached (0: none; the velocity and position limits are always judged over the whole run)."""
    if not rows:
        raise ParameterError("rows", "hold one sweep row per case", rows)
    if reference is not None and len(reference) != len(rows):
        raise ParameterError("reference", f"hold one row per case, as rows do ({len(rows)})", f"{len(reference)} rows")
    if names is not None and len(names) != len(rows):
        raise ParameterError("names", f"name each case of rows ({len(rows)})", list(names))
    names = list(names) if names is not None else [str(r.get("name", k)) for k, r in enumerate(rows)]
    logs, viol, why, chat, effort = [], 0.0, [], [], []
    effort_lasts: list[float] = []  # when each effort-limit breach of ``why`` was last
    for k, r in enumerate(rows):
        ok = r.get("status") == "ok"
        rms = r.get("rms_error_late") if ok else None
        if rms is not None and not (isinstance(rms, (int, float)) and not isinstance(rms, bool)):
            raise ParameterError("rows", f"hold a number as case {names[k]!r}'s rms_error_late", rms)
        if rms is not None and math.isfinite(rms) and rms < 0:  # an RMS is never negative: a corrupt row
            raise ParameterError("rows", f"hold an RMS >= 0 as case {names[k]!r}'s rms_error_late [rad]", rms)
        rms = FAILED_RAD if rms is None or not math.isfinite(rms) else float(rms)
        logs.append(math.log10(max(rms, ERROR_FLOOR)))
        if not ok:
            viol += 2.0
            why.append(f"{names[k]}: failed ({str(r.get('error', ''))[:120]})")
            continue
        if rms > cmp.FLAIL_RAD:
            viol += 1.0 + math.log10(rms / cmp.FLAIL_RAD)
            why.append(f"{names[k]}: flails, late RMS error {rms:.3g} rad > {cmp.FLAIL_RAD:g} rad")
        unresolved = sorted(joint for kind, joint in parse_warnings(r.get("warnings")) if kind == "unresolved_step")
        if unresolved:  # its figures are the integrator's: not a measurement of the gains
            viol += 1.0
            why.append(f"{names[k]}: the step does not resolve the closed loop ({', '.join(unresolved)})")
        ratio = r.get("effort_ratio_late")
        if ratio is not None:
            effort.append(float(ratio))
        for v, text, what, last in _limits_broken(r, allow_startup):
            viol += v
            why.append(f"{names[k]}: {text}")
            if what == "effort":
                effort_lasts.append(last)
        ref = reference[k] if reference is not None else None
        tv, tv_ref = r.get("worst_torque_variation"), (ref or {}).get("worst_torque_variation")
        if tv is not None and tv_ref is not None and tv > 0 and tv_ref > 0:
            chat.append(math.log10(tv / tv_ref))
        if tv is not None and tv_ref is not None and tv_ref > 0 and tv > chattering_factor * tv_ref:
            viol += math.log10(tv / (chattering_factor * tv_ref))
            why.append(
                f"{names[k]}: chatters, torque variation {tv:.3g} N·m/s > {chattering_factor:g} × the "
                f"starting gains' {tv_ref:.3g}"
            )
    J = 0.5 * (float(np.mean(logs)) + float(np.max(logs)))
    chattering = float(np.mean(chat)) if chat else float("nan")
    effort_ratio = float(max(effort)) if effort else float("nan")
    if why:
        until = max(effort_lasts) if len(effort_lasts) == len(why) else None  # nothing but the effort limit
        return Verdict(1.0 + max(J, 0.0) + viol, J, False, tuple(why), chattering, effort_ratio, until)
    return Verdict(J, J, True, (), chattering, effort_ratio)


#: the limits a tune judges over the whole run: (code, the row's figure, its last time, the warnings naming
#: the joints, what the limit is)
LIMITS = (
    ("e", "effort_ratio", "effort_until", ("torque_saturated", "effort_limit"), "effort"),
    ("v", "velocity_ratio", "velocity_until", ("velocity_limit",), "velocity"),
    ("q", "position_excess", "position_until", ("position_limit",), "position"),
)


def _limits_broken(r: dict[str, Any], allow_startup: float) -> list[tuple[float, str, str, float]]:
    """``(violation, text, limit, last time)`` for each URDF limit (effort, velocity, position) that the run of
    row ``r`` reached or broke (the effort limit: after the run's first ``allow_startup`` seconds; module
    docstring), naming the joints (the row's warnings)."""
    out = []
    warned = parse_warnings(r.get("warnings"))
    for _, figure, until, kinds, what in LIMITS:
        x, last = r.get(figure), r.get(until)
        startup = allow_startup if what == "effort" else 0.0  # a drive clips; a velocity or range breach trips it
        if x is None or last is None or last <= startup:
            continue
        last = float(last)
        joints = ", ".join(dict.fromkeys(j for k, j in warned if k in kinds)) or "a joint"
        since = f"after the first {startup:g} s, " if startup > 0 else ""
        if what == "position":
            out.append(
                (
                    1.0 + x / 0.1,
                    f"{joints} left the position range by {x:.3g} rad ({since}last at t = {last:.3g} s)",
                    what,
                    last,
                )
            )
        elif what == "velocity":
            out.append(
                (
                    1.0 + math.log10(max(x, 1.0)) * 4.0,
                    f"{joints} beyond the velocity limit ({x:.3g}× it; {since}last at t = {last:.3g} s)",
                    what,
                    last,
                )
            )
        else:
            out.append(
                (
                    1.0 + (x - 1.0),
                    f"{joints} at or beyond the effort limit (|τ|/limit = {x:.3g}; {since}last at t = {last:.3g} s)",
                    what,
                    last,
                )
            )
    return out


# ----------------------------------------------------------------------------- judging in order, stopping early
#: the search's stages: the first cases of :func:`case_order` run for every candidate, the next ones only for the
#: candidates whose judging goes on, then the rest (a stage's runs go out together, one batch of sweep chunks)
STAGES = (1, 2, 2, 2, 4)
#: a candidate whose objective can no longer be below the this-many-th best of the earlier generations' candidates
#: judged in full is judged no further: it can be no finalist (:data:`FINALISTS`)
PRUNE_RANK = FINALISTS
#: ... nor one that could beat it by less than this [decades of late RMS error]: 0.01, 2.3 % of the error, a
#: difference the validation at its finer step reorders (:data:`VALIDATE_DT`)
PRUNE_MARGIN = 0.01


def _late_log(r: dict[str, Any]) -> float:
    """A case's term of the objective: log10 of its late RMS error, floored (:func:`judge`'s)."""
    rms = r.get("rms_error_late") if r.get("status") == "ok" else None
    rms = FAILED_RAD if not isinstance(rms, (int, float)) or not math.isfinite(rms) else float(rms)
    return math.log10(max(rms, ERROR_FLOOR))


def case_order(
    reference: Sequence[dict[str, Any]],
    best: Sequence[dict[str, Any]] | None = None,
    breaches: Sequence[int] | None = None,
) -> list[int]:
    """The order in which a generation's candidates have their cases judged (indices into them): the cases where
    ``best`` (the rows of the best candidate judged in full so far, if any) has the largest term of the
    objective first (they set its worst term: a candidate's least objective is soon known), then the cases
    where most earlier candidates broke a constraint (``breaches``: per case), then the starting gains' hardest
    (their rows ``reference``: the largest late RMS, a failed run first), ties in the cases' order."""

    def error(r: dict[str, Any]) -> float:
        rms = r.get("rms_error_late") if r.get("status") == "ok" else None
        return float(rms) if isinstance(rms, (int, float)) and math.isfinite(rms) else math.inf

    def key(k: int) -> tuple[float, float, float, int]:
        first = -_late_log(best[k]) if best is not None else 0.0
        return (first, -(breaches[k] if breaches is not None else 0), -error(reference[k]), k)

    return sorted(range(len(reference)), key=key)


def stages(order: Sequence[int], sizes: Sequence[int] | None = None) -> list[list[int]]:
    """``order`` cut into the search's stages (``sizes``, default :data:`STAGES`, cases, then the rest)."""
    out, k = [], 0
    sizes = STAGES if sizes is None else sizes
    for n in sizes:
        if k < len(order):
            out.append(list(order[k : k + n]))
            k += n
    return out + ([list(order[k:])] if k < len(order) else [])


def pruning_bound(values: Sequence[float], rank: int | None = None) -> float | None:
    """The ``rank``-th best (default :data:`PRUNE_RANK`) of ``values``, the earlier generations' candidates judged
    in full and feasible; ``None`` while there are fewer."""
    rank = PRUNE_RANK if rank is None else rank
    got = sorted(values)
    return got[rank - 1] if len(got) >= rank else None


def least_objective(rows: Sequence[dict[str, Any]], n_cases: int) -> float:
    """The least objective a candidate can still reach with ``rows`` judged of its ``n_cases`` (each case not judged
    yet at the error floor's term): a lower bound of :func:`judge`'s on all of them."""
    logs = [_late_log(r) for r in rows]
    floor = math.log10(ERROR_FLOOR)
    return 0.5 * ((sum(logs) + (n_cases - len(logs)) * floor) / n_cases + max(logs))


def _walk(
    rows: Sequence[dict[str, Any] | None],
    plan: Sequence[Sequence[int]],
    bound: float | None,
    reference: Sequence[dict[str, Any] | None] | None,
    chattering_factor: float,
    allow_startup: float,
) -> tuple[int, str | None]:
    """How far the search's judging of one candidate goes: ``(cases that count, why it stops there)``, walking
    ``plan``'s stages in order: ``"breach"`` at the first case that breaks a constraint, ``"bound"`` at the end
    of a stage (not the last) after which its least objective (:func:`least_objective`) is not
    :data:`PRUNE_MARGIN` below ``bound`` (a tie is never ahead: of equal values the search's best is the
    earliest), ``None`` where every case is judged or rows are still to run."""
    n_cases = sum(len(st) for st in plan)
    seen: list[int] = []
    for st, cases in enumerate(plan):
        for k in cases:
            if rows[k] is None:
                return len(seen), None
            seen.append(k)
            ref = None if reference is None else [reference[k]]
            if not judge([rows[k]], ref, chattering_factor, allow_startup=allow_startup).feasible:  # type: ignore[list-item]
                return len(seen), "breach"
        if st < len(plan) - 1 and bound is not None:
            if least_objective([rows[k] for k in seen], n_cases) >= bound - PRUNE_MARGIN:  # type: ignore[misc]
                return len(seen), "bound"
    return len(seen), None


def judge_in_order(
    rows: Sequence[dict[str, Any] | None],
    order: Sequence[int],
    reference: Sequence[dict[str, Any] | None] | None = None,
    chattering_factor: float = CHATTERING_FACTOR,
    names: Sequence[str] | None = None,
    allow_startup: float = 0.0,
    bound: float | None = None,
) -> Verdict:
    """The search's verdict on a candidate whose cases are judged in ``order``, stage by stage (:func:`stages`),
    up to the first case that breaks a constraint, or up to the end of the first stage after which its least
    objective is not :data:`PRUNE_MARGIN` below ``bound`` (:func:`pruning_bound` of the earlier generations).
    :func:`judge` on the cases judged; after a breach, plus 1 for each case left (a candidate that gets further
    ranks better; every infeasible one above 1); stopped by the bound, not feasible (not every case was judged),
    its least objective as ``objective`` and a ``value`` in [0, 1): below every infeasible candidate's, above
    every one judged in full (J ≤ 0), lower the more stages it finished, then the lower its least objective. A
    candidate judged on every case gets :func:`judge`'s verdict. The rows after the stop (run or not) count for
    nothing, so a search that stops there and one that runs every case draw the same candidates."""
    return _judged_in_order(rows, order, reference, chattering_factor, names, allow_startup, bound)[0]


def _judged_in_order(
    rows: Sequence[dict[str, Any] | None],
    order: Sequence[int],
    reference: Sequence[dict[str, Any] | None] | None,
    chattering_factor: float,
    names: Sequence[str] | None,
    allow_startup: float,
    bound: float | None,
) -> tuple[Verdict, int | None]:
    """:func:`judge_in_order`'s verdict and the case whose breach stopped the judging (None: none did)."""
    plan = stages(order)
    n, why = _walk(rows, plan, bound, reference, chattering_factor, allow_startup)
    if why is None and any(r is None for r in rows):
        raise ParameterError("rows", "hold a row for every case its judging reaches", "a case not run")
    seen = [k for st in plan for k in st][:n]
    names = list(names) if names is not None else [str((rows[k] or {}).get("name", k)) for k in range(len(rows))]
    v = judge(
        [rows[k] for k in seen],  # type: ignore[misc]
        None if reference is None else [reference[k] for k in seen],
        chattering_factor,
        [names[k] for k in seen],
        allow_startup,
    )
    left = len(order) - n
    breach = seen[-1] if why == "breach" else None
    if why == "breach" and left:
        return dataclasses.replace(
            v,
            value=v.value + left,
            violations=v.violations + (f"stopped there: {left} cases after it not judged",),
            cases_left=left,
        ), breach
    if why == "bound":
        least = least_objective([rows[k] for k in seen], len(order))  # type: ignore[misc]
        done = sum(1 for st in plan if set(st) <= set(seen))  # stages finished, 1 … len(plan) - 1
        floor = -math.log10(ERROR_FLOOR)
        return dataclasses.replace(
            v,
            value=((len(plan) - 1 - done) + (min(least, 0.0) + floor) / floor) / (len(plan) - 1),
            objective=least,
            feasible=False,
            violations=(
                f"stopped after {n} cases: its objective is at least {least:.4f}, not {PRUNE_MARGIN:g} below the "
                f"{_ordinal(PRUNE_RANK)} of the earlier generations' ({bound:.4f}); {left} cases not judged",
            ),
            cases_left=left,
        ), None
    return v, breach


# ----------------------------------------------------------------------------- the study
def _optuna():
    try:
        import optuna
    except ImportError:  # pragma: no cover - a dependency of ftsmc
        raise FtsmcError("ftsmc tune needs Optuna and cmaes: pip install optuna cmaes") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def _storage(path: Path):
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    # an absolute path: Optuna's lock is a symbolic link to the journal, dangling if relative to elsewhere
    return JournalStorage(JournalFileBackend(str(Path(path).resolve())))


def _distributions(dims: Sequence[Dimension]):
    from optuna.distributions import FloatDistribution

    return {d.name: FloatDistribution(d.lo, d.hi, log=d.log) for d in dims}


@dataclass
class TuneResult:
    """What :func:`tune` found: the best parameters (``params``: the searched ones with the fixed
    ones, as ``best.toml`` holds them); its :class:`Verdict` on the search cases (``verdict``) and
    on the held-out cases (``heldout_verdict``, None without any), both run at ``validate_dt``; the
    best trial's value in the search (``search_value``, at the search's ``dt``); the rows of the best
    and of the reference gains on every case at ``validate_dt``; the number of trials."""

    params: dict[str, Any]
    verdict: Verdict
    heldout_verdict: Verdict | None
    search_value: float
    trials: int
    out: Path
    cases: list[str]
    heldout: list[str]
    rows: dict[str, list[dict[str, Any]]]
    settings: dict[str, Any]
    #: the velocity estimator's parameters searched or held with the law's (``space`` / ``fixed``
    #: names ``sensing.NAME``), as ``best.toml``'s ``[sensing]`` table holds them; empty without
    sensing: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: the chosen trial's number, its rank in the search (1: the search's best) and how many of the
    #: search's best were validated (:data:`FINALISTS`)
    trial: int = -1
    search_rank: int = 1
    finalists: int = 1
    #: the sensing the gains were tuned under (``best.toml``'s ``[tuned_for]``): ``velocity`` (``"measured"``:
    #: no search case estimated q̇; ``"estimated"``: every one; ``"mixed"``), ``estimating_cases`` of
    #: ``cases``, and the ``estimator`` where one was used
    tuned_for: dict[str, Any] = dataclasses.field(default_factory=dict)
    #: how many of the search's candidates were feasible on the search cases (at the search's ``dt``)
    feasible_trials: int = 0
    #: the candidates whose judging stopped at a breach before their last case, and the search's case runs
    stopped: int = 0
    case_runs: int = 0
    #: the cases (search and held out) whose plant differs from the law's model: mass, payload, rotor
    #: inertia, damping, friction of the description (``report.md``'s sensitivity table)
    model_cases: list[str] = dataclasses.field(default_factory=list)
    #: each step's wall time [s] (:class:`Tune`: check, search, validate, report)
    timings: dict[str, float] = dataclasses.field(default_factory=dict)


class Tune:
    """``ftsmc tune`` as named steps, each a method: **check** (the constructor: every argument, the cases as
    scenarios, the settings; nothing runs or is written), **search** (the study, resumed from ``out``),
    **validate** (the finalists and the reference gains at the validation step, the best on the held-out cases)
    and **report** (``best.toml``, ``trials.parquet``, ``report.md``, figures); :meth:`run` opens the folder (its
    lock, ``tune.json``, the pool), runs the last three and closes it, with each step's wall time in
    :attr:`timings` and the result's. :func:`tune` is ``Tune(...).run()``."""

    def __init__(
        self,
        controller: str,
        arm: str,
        out: str | os.PathLike,
        *,
        budget: int = 300,
        seed: int = 0,
        cases: Sequence[str] | None = None,
        heldout: Sequence[str] | None = None,
        custom_cases: dict[str, dict[str, Any]] | None = None,
        reference: dict[str, Any] | None = None,
        space: dict[str, tuple[float, float]] | None = None,
        fixed: dict[str, Any] | None = None,
        T: float = 3.0,
        dt: float = 1e-3,
        validate_dt: float | None = VALIDATE_DT,
        population: int | None = None,
        startup: int | None = None,
        chattering_factor: float = CHATTERING_FACTOR,
        allow_startup: float = 0.0,
        reach: bool = True,
        prune: bool = True,
        time_budget: float | None = None,
        executor: Any = None,
        workers: int | None = None,
        progress: bool = True,
        plugins: Sequence[str] = (),
        validate_engine: str = DEFAULT_ENGINE,
        validate_mjcf: str | None = None,
    ) -> None:
        """The check step: every argument, the cases as scenarios and the tune's settings, before anything runs
        or is written. Tune the parameters of law ``controller`` on ``arm`` (module docstring) into ``out``.

        Args:
            controller: a law's kind (built-in, or a plug-in's with ``plugins``).
            arm: a robot name, a URDF path or an arm file (as :func:`ftsmc.load_robot`).
            out: the tune's folder: ``best.toml`` (``controller`` and a ``[params]`` table, which a
                scenario file, ``ftsmc simulate --params-file``, ``ftsmc compare --gains`` and a sweep's
                ``[base]`` take as they are), ``trials.parquet`` (every trial), ``progress.png``,
                ``pareto.png``, ``report.md``, ``tune.json`` (the settings), ``study.journal`` and
                ``evals/`` (the resumable state). An existing folder of the same settings is resumed;
                one of other settings is refused.
            budget: candidate gain sets (trials), each run on every search case, ≥ 1.
            seed: the sampler's seed (the same best for the same seed, budget and settings).
            cases, heldout: the search and validation case names (defaults: :data:`ftsmc.compare.CASES` with
                :data:`ftsmc.compare.ROBUSTNESS_CASES`, the start 0.3 rad above and below and the plant's rotor
                inertia and damping changed; :data:`ftsmc.compare.HELDOUT_CASES` with
                :data:`ftsmc.compare.HELDOUT_ROBUSTNESS_CASES`); no case may be in both.
            custom_cases: cases of one's own, ``{name: scenario changes}`` (e.g. ``{"payload 5 kg":
                {"payload": 5.0}}``), which ``cases`` and ``heldout`` may name.
            reference: the reference gains (default :func:`reference_params`); the searched ones start
                there, the others are held.
            space: ``{param: (lo, hi)}`` intervals added to or replacing the law's declared ones; a
                name ``sensing.NAME`` searches the velocity estimator's parameter NAME (``lipschitz``,
                ``beta``, ``cutoff``, …) with the law's, in the cases that estimate q̇ (one estimator).
            fixed: ``{param: value}`` held (not searched), on top of the reference gains (``sensing.NAME``:
                the estimator's, in those cases). The estimator's best values go to ``best.toml``'s
                ``[sensing]`` table (and :attr:`TuneResult.sensing`).
            T: horizon of every run [s].
            dt: the RK4 step of the search's runs [s] (default 1e-3: half the cost of compare's 5e-4).
            validate_dt: the step at which the search's :data:`FINALISTS` best and the reference gains are
                then run on every search case, the best there chosen, and it on the held-out cases, for the
                report, ``best.toml``'s verdict and the table [s] (default compare's 5e-4; None: the
                search's ``dt``).
            population: candidates per CMA-ES generation (default: CMA-ES's ``4 + 3 ln n``).
            startup: random candidates before CMA-ES (default :data:`STARTUP`; a budget up to it is all
                random). Not part of the budget's choice, so that a longer budget resumes a tune.
            chattering_factor: the chattering limit, times the reference gains' variation, > 0.
            allow_startup: a start-up allowance [s], in [0, T): the effort limit reached only within the
                first ``allow_startup`` seconds of a case does not make it infeasible (default 0: every limit
                over the whole run, the start included); the velocity and position limits are judged over
                the whole run whatever it is.
            reach: every case's reference reached first from the case's start, within the arm's limits
                (:func:`ftsmc.references.reaching`; default), so that a case's start is a motion the arm can make and
                the judge needs no start-up allowance; ``False``: the cases' references as compare runs them (a start
                0.3 rad off steps), the tunes before 2026-12-25.
            prune: run a candidate's cases in stages (:data:`STAGES`, in :func:`case_order`) and stop at the first
                stage where it breaks a constraint (default); ``False`` runs every case of every candidate, for the same
                verdicts (:func:`judge_in_order` judges up to the first breach either way) and the same best.
            time_budget: stop asking for new candidates after this many seconds [s] (None: no limit).
            executor: any ``concurrent.futures.Executor`` (e.g. Dask's); default a local pool of
                ``workers`` processes.
            progress: a progress bar with the best value so far.
            plugins: plug-in files or modules (trusted code: they run when loaded).
            validate_engine: the plants' engine of the validation (the finalists, the reference gains and the
            validate_mjcf: a MuJoCo model of the arm (an MJCF) the validation runs on in place of ftsmc's robot
                (implies ``validate_engine = "mujoco"``): every case that does not change the plant; the cases that
                scale the model (masses, payload, rotor inertia, damping, friction) stay on ftsmc's robot, whose
                model those scales apply to, and the report says so.
                held-out cases): ``"pinocchio"`` (ftsmc's, the search's) or ``"mujoco"`` (MuJoCo's step: the
                gains checked on a plant ftsmc did not write).
        """
        t0 = time.perf_counter()
        for p in plugins:
            load_plugin(p)
        if controller not in CONTROLLERS:
            raise UnknownNameError("controller", controller, sorted(CONTROLLERS))
        _check_numbers(budget, seed, population, startup, workers, chattering_factor, time_budget, out, T)
        self.cases, self.heldout, left_out = _case_lists(arm, cases, heldout, custom_cases)
        law = _law_settings(controller, fixed, space, reference)
        self.P, self.ref_params, self.ref_obj = law.P, law.ref_params, law.ref_obj
        self.sens_fixed = law.sens_fixed
        validate_dt = dt if validate_dt is None else validate_dt
        for name, v in (("dt", dt), ("validate_dt", validate_dt)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v <= T and math.isfinite(v)):
                raise ParameterError(name, f"be a step in (0, T = {T:g}] [s]", v)
        if (
            isinstance(allow_startup, bool)
            or not isinstance(allow_startup, (int, float))
            or not (0 <= allow_startup < T)
        ):
            raise ParameterError("allow_startup", f"be a time in [0, T = {T:g}) [s]", allow_startup)
        for name, flag in (("reach", reach), ("prune", prune)):
            if not isinstance(flag, bool):
                raise ParameterError(name, "be True or False", flag)
        self.controller, self.arm, self.out = controller, arm, Path(out)
        self.budget, self.seed, self.allow_startup = int(budget), int(seed), float(allow_startup)
        self.chattering_factor, self.prune, self.time_budget = chattering_factor, prune, time_budget
        self.executor, self.workers, self.progress = executor, workers, progress
        # the cases as scenarios, built once (checks the arm and the case names); a candidate is each with other
        # params (and estimator parameters)
        study_of = {"tune": (controller, self.ref_params)}
        base = cmp.scenarios([arm], self.cases, study_of, T=T, dt=dt, plugins=plugins, custom=custom_cases, reach=reach)
        by_case = {s.name.split(" | ")[1]: s for s in base}
        self.search_base = [by_case[c] for c in self.cases]
        self.estimator = estimator_of(self.search_base)
        sens_dims = sensing_space(self.estimator, law.sens_space, law.sens_fixed)
        self.dims = search_space(controller, law.space, law.fixed, allow_empty=bool(sens_dims)) + sens_dims
        #: the estimator's parameters in the first case that uses it (the search's start)
        self.case_sensing = next(
            (dict(s.sensing or {}) for s in self.search_base if (s.sensing or {}).get("velocity") == self.estimator),
            {},
        )
        self.startup = STARTUP if startup is None else startup
        self.popsize = population or 4 + int(math.floor(3 * math.log(max(len(self.dims), 1))))
        val_base = cmp.scenarios([arm], self.cases + self.heldout, study_of, T=T, dt=validate_dt, plugins=plugins,
                                 custom=custom_cases, reach=reach)  # fmt: skip
        self.val_base, validate_engine = _on_validation_plant(val_base, validate_engine, validate_mjcf)
        self.settings = self._settings(
            law, T, dt, validate_dt, chattering_factor, reach, custom_cases, left_out, plugins, validate_engine,
            validate_mjcf,
        )  # fmt: skip
        self._fixed_named = {**self.ref_params, **{SENSING + k: v for k, v in law.sens_fixed.items()}}
        #: per finished trial (by index): its verdict, rows and the case where a breach stopped its judging
        self.judged: list[tuple[Verdict, list[dict[str, Any] | None], int | None]] = []
        #: each step's wall time [s]
        self.timings: dict[str, float] = {"check": time.perf_counter() - t0}
        self._pool: Any = None
        self._own_pool: Any = None

    def _settings(self, law, T, dt, validate_dt, chattering_factor, reach, custom_cases, left_out, plugins,
                  validate_engine, validate_mjcf) -> dict[str, Any]:  # fmt: skip
        """``tune.json``: every setting that decides what the tune draws and judges (a folder resumes only with
        the same)."""
        controller, arm = self.controller, self.arm
        return json_ready(
            {
                "format": FORMAT,
                "controller": controller,
                "arm": arm,
                "arm_model": cmp.arm_identity(arm),
                "joint_names": load_robot(arm).joint_names,
                "cases": self.cases,
                "heldout": self.heldout,
                "dims": [d.to_dict() for d in self.dims],
                "fixed": {**law.fixed, **{SENSING + k: v for k, v in law.sens_fixed.items()}},
                "reference": self.ref_params,
                "T": T,
                "dt": dt,
                "validate_dt": validate_dt,
                "seed": self.seed,
                "population": self.popsize,
                "startup": self.startup,
                "chattering_factor": chattering_factor,
                "allow_startup": self.allow_startup,
                "reach": reach,
                "custom_cases": custom_cases or {},
                **({"left_out": left_out} if left_out else {}),
                "plugins": list(plugins),
                **({} if validate_engine == DEFAULT_ENGINE else {"validate_engine": validate_engine}),
                **({} if validate_mjcf is None else {"validate_mjcf": str(Path(validate_mjcf).resolve())}),
            }
        )

    # ------------------------------------------------------------------------- the folder
    def run(self) -> TuneResult:
        """Open the folder, search, validate, report, close it: the tune's result."""
        self._open()
        try:
            study = self._timed("search", self.search)
            result = self._timed("validate", lambda: self.validate(study))
            self._timed("report", lambda: self.report(result, study))
            result.timings = dict(self.timings)
            return result
        finally:
            self._close()

    def _timed(self, step: str, call: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return call()
        finally:
            self.timings[step] = time.perf_counter() - t0

    def _open(self) -> None:
        """Take the folder: its lock (one tune at a time), its ``tune.json`` (the same settings resume; others are
        refused), its journal repaired, the pool started."""
        out = self.out
        out.mkdir(parents=True, exist_ok=True)
        self._lock = _hold_folder(out)  # a lock a dead tune left is then stale
        try:
            _same_settings(out / "tune.json", self.settings)
            _repair_journal(out / "study.journal", self.dims)
            if self.executor is None and (self.workers or min(2, os.cpu_count() or 1)) > 1:
                self._own_pool = _local_pool(self.workers, self.search_base[0])
            self._pool = self.executor if self.executor is not None else self._own_pool
        except BaseException:
            self._lock.close()
            raise

    def _close(self) -> None:
        if self._own_pool is not None:
            self._own_pool.shutdown(wait=True, cancel_futures=True)
        self._lock.close()

    def _run(self, scns: list[Scenario]) -> list[dict[str, Any]]:
        """Every scenario's row (the sweep log keeps each run once: a resumed tune re-reads them). On the tune's
        own pool each case's runs go out in as many chunks as there are workers (a stage's few runs evenly
        shared, each chunk one batched integration)."""
        pool = self._pool
        size = None
        if self._own_pool is not None:
            per_case = math.ceil(len(scns) / max(1, len({s.name for s in scns})))
            size = max(1, math.ceil(per_case / (self.workers or min(2, os.cpu_count() or 1))))
        table = sweep(scns, self.out / "evals", executor=pool, workers=1 if pool is None else None, progress=False,
                      chunk_size=size)  # fmt: skip
        got = {r["run_id"]: r for r in table.rows}
        return [got[run_id(s)] for s in scns]

    def _scenarios(self, params: dict[str, Any], which: list[Scenario]) -> list[Scenario]:
        return candidate_scenarios(which, self._fixed_named, params, self.estimator)

    # ------------------------------------------------------------------------- search
    def search(self) -> Any:
        """The study (Optuna's journal in ``out``) with ``budget`` finished trials (or what ``time_budget``
        allowed), each candidate judged in order and in stages (:meth:`_evaluate`); a resumed tune first judges
        its finished trials again from the log (nothing runs) and finishes those a kill left drawn."""
        optuna = _optuna()
        self.ref_search = self._run(self._scenarios({}, self.search_base))
        given = _given_sampler()  # hands Optuna the candidates the tune computes (Candidates)
        study = optuna.create_study(study_name="ftsmc-tune", storage=_storage(self.out / "study.journal"),
                                    direction="minimize", load_if_exists=True, sampler=given)  # fmt: skip
        dists = _distributions(self.dims)
        start = _clip_to(
            self.dims,
            {
                **{n: getattr(self.ref_obj, n) for n in self.P.names()},
                **self.ref_params,
                **{SENSING + k: v for k, v in self.case_sensing.items() if isinstance(v, (int, float))},
            },
        )
        self.candidates = Candidates(self.dims, start, self.seed, self.startup, self.popsize)
        bar = None
        if self.progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=self.budget, unit="trial", desc=f"ftsmc tune {self.controller} on {Path(self.arm).stem}")
        self._resume(study, dists, bar)
        t0 = time.monotonic()
        while len(_finished(study)) < self.budget:
            if self.time_budget is not None and time.monotonic() - t0 > self.time_budget:
                break
            history = [(dict(t.params), float(t.value)) for t in _finished(study)]
            trials = []
            for params in self.candidates.next(history, self.budget - len(history)):
                given.params = params
                trials.append(study.ask(dists))
            self._tell(study, trials, self._evaluate([dict(t.params) for t in trials], len(self.judged)), bar)
        if bar is not None:
            bar.close()
        return study

    def _resume(self, study: Any, dists: dict[str, Any], bar: Any) -> None:
        """A tune killed between ask and tell left trials running: those whose candidate was drawn are finished
        (their runs are logged); one killed inside ask, before all its parameters were stored, has no candidate:
        it is marked failed, counts for nothing, and the next ask draws again. The finished trials are judged
        again first, generation by generation, for the stage objectives that set the later bounds."""
        import optuna

        running = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.RUNNING]
        drawn = [t for t in running if set(t.params) >= set(dists)]
        for t in running:
            if t not in drawn:
                study.tell(t.number, state=optuna.trial.TrialState.FAIL)
        earlier = _finished(study)
        for k0 in sorted({self.candidates.generation_start(k) for k in range(len(earlier))}):
            members = [t for k, t in enumerate(earlier) if self.candidates.generation_start(k) == k0]
            self.judged.extend(self._evaluate([dict(t.params) for t in members], k0))
        if bar is not None:
            bar.update(len(earlier))
        if drawn:
            self._tell(
                study, [t.number for t in drawn], self._evaluate([dict(t.params) for t in drawn], len(earlier)), bar
            )

    def _tell(self, study: Any, trials: list[Any], got: list[tuple[Verdict, list[Any], int | None]], bar: Any) -> None:
        for tr, (v, *_) in zip(trials, got):
            study.tell(tr if isinstance(tr, int) else tr.number, v.value)
        self.judged.extend(got)
        if bar is not None:
            bar.update(len(trials))
            b = _finalists(study, 1)
            if b:
                bar.set_postfix_str(f"best {b[0].value:.3f}")

    def _evaluate(self, params_list: list[dict[str, Any]], first: int) -> list[tuple[Verdict, list[Any], int | None]]:
        """The verdicts (:func:`judge_in_order`) of candidates ``first`` … of the search, one generation, with their
        rows and the case where a breach stopped their judging (None: none did); their cases in the order and
        with the bound that the earlier generations set (:meth:`_order_and_bound`); with ``prune``, run stage by
        stage, a candidate whose judging stopped running no more."""
        cases, ref, cf, allow = self.cases, self.ref_search, self.chattering_factor, self.allow_startup
        order, bound = self._order_and_bound(self.candidates.generation_start(first))
        plan = stages(order)
        out: list[Any] = [None] * len(params_list)
        case_scns: dict[int, list[Scenario]] = {}
        for i, params in enumerate(params_list):
            try:
                self.P(**{**self.ref_params, **_split(params)[0]})  # a candidate the law refuses is infeasible
                case_scns[i] = self._scenarios(params, self.search_base)
            except FtsmcError as exc:
                out[i] = (Verdict(1.0 + 2.0 + 2.0 * len(cases), 2.0, False, (f"refused by the law: {exc}",)), [], None)
        rows: dict[int, list[dict[str, Any] | None]] = {i: [None] * len(cases) for i in case_scns}
        alive = list(case_scns)
        for stage in plan if self.prune else [order]:
            todo = [(i, k) for i in alive for k in stage]
            for (i, k), r in zip(todo, self._run([case_scns[i][k] for i, k in todo]) if todo else []):
                rows[i][k] = r
            alive = [i for i in alive if _walk(rows[i], plan, bound, ref, cf, allow)[1] is None]
        for i, rs in rows.items():
            verdict, breach = _judged_in_order(rs, order, ref, cf, cases, allow, bound)
            out[i] = (verdict, rs, breach)
        return out

    def _order_and_bound(self, k0: int) -> tuple[list[int], float | None]:
        """The case order (:func:`case_order`) and the pruning bound (:func:`pruning_bound`) of the generation that
        starts at candidate ``k0``: of the candidates before it (their verdicts, rows and breaches)."""
        earlier = self.judged[:k0]
        full = [(v.value, rs) for v, rs, _ in earlier if v.feasible and not v.cases_left]
        best = min(full, key=lambda x: x[0])[1] if full else None
        breaches = [0] * len(self.cases)
        for *_, k in earlier:
            if k is not None:
                breaches[k] += 1
        return case_order(self.ref_search, best, breaches), pruning_bound([v for v, _ in full])  # type: ignore[arg-type]

    # ------------------------------------------------------------------------- validate
    def validate(self, study: Any) -> TuneResult:
        """The search's best few (:data:`FINALISTS`) and the reference gains on the search cases at the validation
        step; the best of those there is the tune's (the search's step can flatter a candidate the finer step
        does not); then it alone on the held-out cases, which choose nothing."""
        finalists = _finalists(study, FINALISTS)
        if not finalists:
            raise FtsmcError("the tune finished no trial")
        cases, heldout, k, val_base = self.cases, self.heldout, len(self.cases), self.val_base
        cf, allow = self.chattering_factor, self.allow_startup
        ref_val = self._run(self._scenarios({}, val_base))
        tuned_of = [{d.name: float(t.params[d.name]) for d in self.dims} for t in finalists]
        on_search = self._run([s for tu in tuned_of for s in self._scenarios(tu, val_base[:k])])
        judged_val = [
            judge(on_search[i * k : (i + 1) * k], ref_val[:k], cf, cases, allow) for i in range(len(tuned_of))
        ]
        pick = min(range(len(finalists)), key=lambda i: (judged_val[i].value, i))
        best, tuned = finalists[pick], tuned_of[pick]
        best_params = {**self.ref_params, **_split(tuned)[0]}
        self.P(**best_params)  # re-validated by the law's own ranges
        best_val = on_search[pick * k : (pick + 1) * k] + (
            self._run(self._scenarios(tuned, val_base[k:])) if heldout else []
        )
        held = judge(best_val[k:], ref_val[k:], cf, heldout, allow) if heldout else None
        arm, settings = self.arm, self.settings
        return TuneResult(
            best_params,
            judged_val[pick],
            held,
            float(best.value),
            len(_finished(study)),
            self.out,
            cases,
            heldout,
            {"best": best_val, "reference": ref_val},
            settings,
            {**self.sens_fixed, **_split(tuned)[1]},
            trial=best.number,
            search_rank=pick + 1,
            finalists=len(finalists),
            tuned_for={
                **tuned_for(self.search_base),
                "arm": arm if arm in robot_names() else str(Path(arm).resolve()),
                "arm_model": settings["arm_model"],
                "nv": len(settings["joint_names"]),
            },
            model_cases=[s.name.split(" | ")[1] for s in val_base if _changes_the_model(s)],
        )

    # ------------------------------------------------------------------------- report
    def report(self, result: TuneResult, study: Any) -> None:
        """The search's figures into ``result`` and every output into ``out``."""
        judged = self.judged
        result.feasible_trials = sum(1 for v, *_ in judged if v.feasible)
        result.stopped = sum(1 for v, *_ in judged if v.cases_left)
        result.case_runs = sum(sum(r is not None for r in rs) for _, rs, _ in judged)
        _write_outputs(result, _finished(study), [v for v, *_ in judged], self.dims)


def tune(controller: str, arm: str, out: str | os.PathLike, **options: Any) -> TuneResult:
    """Tune the parameters of law ``controller`` on ``arm`` (module docstring) into ``out``: ``Tune(controller,
    arm, out, **options).run()`` (:class:`Tune` names the options)."""
    return Tune(controller, arm, out, **options).run()


def _check_numbers(budget, seed, population, startup, workers, chattering_factor, time_budget, out, T) -> None:
    """The tune's counts, limits, folder and horizon, each a clear error naming it."""
    for name, v, lo in (
        ("budget", budget, 1),
        ("seed", seed, 0),
        ("population", population, 2),
        ("startup", startup, 0),
        ("workers", workers, 1),
    ):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo):
            raise ParameterError(name, f"be an integer >= {lo}", v)
    if seed > MAX_SEED:  # CMA-ES is seeded seed + 1, a 32-bit seed
        raise ParameterError("seed", f"be an integer in [0, {MAX_SEED}]", seed)
    for name, v in (("chattering_factor", chattering_factor), ("time_budget", time_budget)):
        if v is not None and (
            isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0 and math.isfinite(v))
        ):
            raise ParameterError(name, "be a number > 0", v)
    if isinstance(out, bool) or not isinstance(out, (str, os.PathLike)) or not os.fspath(out):
        raise ParameterError("out", "be the tune's folder (a path)", out)
    if isinstance(T, bool) or not isinstance(T, (int, float, np.floating)) or not (T > 0 and math.isfinite(T)):
        raise ParameterError("T", "be a horizon > 0 [s]", T)


def _case_lists(
    arm: str, cases: Sequence[str] | None, heldout: Sequence[str] | None, custom: dict[str, Any] | None
) -> tuple[list[str], list[str], dict[str, str]]:
    """``(cases, heldout, left_out)``: the search's and the held-out cases (the defaults where None), without the
    model cases that would run the arm's nominal plant (``left_out``, each with why)."""
    for name, given in (("cases", cases), ("heldout", heldout)):
        if given is not None and (
            isinstance(given, (str, bytes))
            or not isinstance(given, (list, tuple))
            or not all(isinstance(c, str) for c in given)
        ):
            raise ParameterError(name, "be a list of case names", given)
    cases = list(cmp.CASES + cmp.ROBUSTNESS_CASES if cases is None else cases)
    heldout = list(cmp.HELDOUT_CASES + cmp.HELDOUT_ROBUSTNESS_CASES if heldout is None else heldout)
    if not cases:
        raise ParameterError("cases", "name at least one case", cases)
    # a model-error case that scales what the arm does not have would be its nominal case again
    left_out = cmp.nominal_plant_cases(arm, cases + heldout, custom)
    cases = [c for c in cases if c not in left_out]
    heldout = [c for c in heldout if c not in left_out]
    if not cases:
        raise ParameterError("cases", "name at least one case that is not the arm's nominal plant", left_out)
    both = sorted(set(cases) & set(heldout))
    if both:
        raise ParameterError("heldout", "name cases the search does not use (held out)", both)
    return cases, heldout, left_out


@dataclass(frozen=True)
class _Law:
    """What a tune holds and searches of its law: the law's ``Params``, the held and searched parameters (the
    law's and the estimator's, ``sensing.`` split off), the reference gains and their object."""

    P: Any
    fixed: dict[str, Any]
    sens_fixed: dict[str, Any]
    space: dict[str, Any]
    sens_space: dict[str, Any]
    ref_params: dict[str, Any]
    ref_obj: Any


def _law_settings(controller: str, fixed: dict[str, Any] | None, space: dict[str, Any] | None,
                  reference: dict[str, Any] | None) -> _Law:  # fmt: skip
    """The tune's law: ``fixed``, ``space`` and ``reference`` checked against its parameters."""
    fixed, sens_fixed = _split(dict(fixed or {}))
    space, sens_space = _split(dict(space or {}))
    P = CONTROLLERS[controller].Params
    names = list(P.names())
    for what, table in (("fixed", fixed), ("reference", reference or {})):
        unknown = sorted(k for k in table if k not in names)
        if unknown:
            raise ParameterError(what, f"name parameters of {controller} ({', '.join(names)})", unknown)
    both_ways = sorted(set(space) & set(fixed)) + sorted(set(sens_space) & set(sens_fixed))
    if both_ways:
        raise ParameterError(
            "space", f"not name a parameter that fixed holds ({', '.join(both_ways)}: search it or fix it)", both_ways
        )
    ref_params = {**(reference_params(controller, fixed) if reference is None else dict(reference)), **fixed}
    try:
        ref_obj = P(**ref_params)
    except (TypeError, ValueError) as exc:  # a value the law refuses: its own message, the key named
        bad = next((k for k in fixed if k in str(exc)), None)
        raise ParameterError(
            f"fixed.{bad}" if bad else ("reference" if reference is not None else "fixed"),
            f"be a value {controller} takes ({str(exc).strip()})",
            fixed.get(bad) if bad else ref_params,
        ) from None
    return _Law(P, fixed, sens_fixed, space, sens_space, ref_params, ref_obj)


def _on_validation_plant(val_base: list[Scenario], engine: str, mjcf: str | None) -> tuple[list[Scenario], str]:
    """The validation's scenarios on its plant (``engine``; an MJCF for the cases that keep the plant) and the
    engine's name."""
    if not isinstance(engine, str) or engine not in ENGINES:
        raise ParameterError("validate_engine", f"be one of {', '.join(map(repr, ENGINES))}", engine)
    if mjcf is not None:
        path = Path(mjcf)
        if path.suffix.lower() != ".xml" or not path.is_file():
            raise ParameterError("validate_mjcf", "be the path of an existing MJCF file (.xml)", str(mjcf))
        keep = {"mjcf": str(path.resolve())}
        return [
            s.replace(engine=MujocoEngine.name, **({} if _changes_the_model(s) else {"mujoco": keep})) for s in val_base
        ], MujocoEngine.name
    if engine != DEFAULT_ENGINE:
        return [s.replace(engine=engine) for s in val_base], engine
    return val_base, engine


def _same_settings(cfg: Path, settings: dict[str, Any]) -> None:
    """``cfg`` (a folder's ``tune.json``) written with ``settings``, or, where it is there, checked to hold them:
    a tune of other settings, or an unreadable file, is refused naming what differs."""
    out = cfg.parent
    if not cfg.is_file():
        atomic_write_text(cfg, json.dumps(settings, indent=2) + "\n")
        return
    try:
        old = json.loads(cfg.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError):
        old = None
    if not isinstance(old, dict):
        raise FtsmcError(
            f"{cfg} is unreadable (not a JSON table of a tune's settings); remove the folder's tune.json, "
            "study.journal and evals/ to start again, or tune into another --out"
        )
    if old != settings:
        changed = sorted(k for k in settings if old.get(k) != settings[k])
        raise FtsmcError(
            f"{out} holds a tune of other settings ({', '.join(changed) or 'unreadable tune.json'} "
            "differ); resume it with the same settings or tune into another --out"
        )


def _finished(study: Any) -> list[Any]:
    """The study's finished trials, by number."""
    import optuna

    complete = optuna.trial.TrialState.COMPLETE
    return sorted((t for t in study.get_trials(deepcopy=False) if t.state == complete), key=lambda t: t.number)


def _hold_folder(out: Path):
    """An open file holding an exclusive lock on ``out/.tune.lock`` (``flock``: the kernel drops it when
    the process ends, however it ends), or an error naming the folder when another live tune holds it.
    Holding it, this tune is the journal's only writer: a ``study.journal.lock`` already there is what a
    killed tune left, and is removed (Optuna would wait on it forever where its link is relative)."""
    import fcntl

    fh = open(out / ".tune.lock", "a+")
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        raise FtsmcError(
            f"another ftsmc tune is running in {out} (it holds {out / '.tune.lock'}); wait for it to "
            "end, or tune into another --out"
        ) from None
    for stale in (out / "study.journal.lock",):
        if stale.is_symlink() or stale.exists():
            stale.unlink()
    return fh


def _repair_journal(path: Path, dims: Sequence[Dimension]) -> None:
    """The study's journal as Optuna can read it: a last record cut short (a kill or a full disk mid-write)
    is dropped, as the sweep log drops a cut line; a journal that is not one (garbage, another format) or
    that holds trials of another search space (another law's) is refused with one line naming it."""
    if not path.is_file():
        return
    data = path.read_bytes()
    if not data:
        return
    lines = data.split(b"\n")
    cut = lines[-1] != b""  # no newline after the last record: cut short
    complete = lines[:-1]
    names = {d.name for d in dims}
    for i, raw in enumerate(complete, start=1):
        try:
            rec = json.loads(raw.decode("utf-8"))
        except (ValueError, UnicodeDecodeError):
            rec = None
        if not isinstance(rec, dict) or "op_code" not in rec:
            raise FtsmcError(
                f"{path}: record {i} is not an Optuna journal record; this folder's study is damaged: remove "
                "study.journal (its runs stay in evals/ and are not run again) or tune into another --out"
            )
        param = rec.get("param_name")
        if isinstance(param, str) and param not in names:
            raise FtsmcError(
                f"{path}: holds a study of another search space (parameter {param!r}, not of this tune's "
                f"{', '.join(sorted(names))}); tune into another --out"
            )
        if isinstance(param, str) and isinstance(rec.get("distribution"), str):
            try:  # the same name searched over another range or scale: Optuna's own error is a traceback
                attrs = json.loads(rec["distribution"]).get("attributes", {})
                theirs = (float(attrs["low"]), float(attrs["high"]), bool(attrs.get("log", False)))
            except (ValueError, TypeError, KeyError, AttributeError):
                theirs = None
            d = next(x for x in dims if x.name == param)
            if theirs is not None and (
                not math.isclose(theirs[0], d.lo, rel_tol=1e-12) or not math.isclose(theirs[1], d.hi, rel_tol=1e-12)
                or theirs[2] != d.log
            ):  # fmt: skip
                scale = lambda log: "log" if log else "linear"  # noqa: E731
                raise FtsmcError(
                    f"{path}: holds a study that searched {param} in [{theirs[0]:g}, {theirs[1]:g}] "
                    f"({scale(theirs[2])}), not this tune's [{d.lo:g}, {d.hi:g}] ({scale(d.log)}); tune into "
                    "another --out, or give the space it was tuned with"
                )
    if cut:
        with open(path, "r+b") as fh:
            fh.truncate(len(data) - len(lines[-1]))


def _finalists(study, n: int) -> list[Any]:
    """The ``n`` best finished trials by their search value (distinct parameters; ties by number)."""
    import optuna

    done = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    out, seen = [], set()
    for t in sorted(done, key=lambda t: (t.value, t.number)):
        key = tuple(sorted(t.params.items()))
        if key not in seen:
            seen.add(key)
            out.append(t)
        if len(out) == n:
            break
    return out


def _clip_to(dims: Sequence[Dimension], params: dict[str, Any]) -> dict[str, float]:
    """``params``' values of the searched names, moved into the search box (the reference gains as
    the first candidate; a value outside the box is moved to its nearest end)."""
    return {d.name: min(max(float(params[d.name]), d.lo), d.hi) for d in dims}


class Candidates:
    """The tune's candidates, each a function of the seed, its index among the tune's trials (failed ones
    not counted) and the values of the trials before it — never of the process that draws it — so that a
    tune interrupted, resumed or extended draws exactly the candidates an uninterrupted one draws:

    - index 0: the reference gains (``start``);
    - indices 1 … ``startup`` − 1: uniform in the box (on a log scale for log dimensions), each from a
      generator seeded with ``(seed, index)``;
    - then CMA-ES (``cmaes.CMA``, seeded ``seed + 1``) in generations of ``popsize`` over the box (log
      dimensions on a log scale), warm-started from the random phase (``cmaes.get_warm_start_mgd``: the
      best tenth of its candidates, when there are 10 or more; else from the box's centre with σ a
      sixth of its narrowest side); replayed from the start on every call, each finished generation told
      its trials' values, so that the next generation is what an uninterrupted tune would ask.
    """

    def __init__(self, dims: Sequence[Dimension], start: dict[str, float], seed: int, startup: int, popsize: int):
        self.dims, self.start, self.seed = list(dims), dict(start), int(seed)
        self.startup, self.popsize = int(startup), int(popsize)
        self.first_cma = max(self.startup, 1)
        self.lo = np.array([math.log(d.lo) if d.log else d.lo for d in self.dims])
        self.hi = np.array([math.log(d.hi) if d.log else d.hi for d in self.dims])

    def generation_start(self, k: int) -> int:
        """The index of the first candidate of candidate ``k``'s generation: the random phase in batches of
        ``popsize`` from 0, then CMA-ES's generations of ``popsize`` from ``max(startup, 1)``."""
        if k < self.first_cma:
            return (k // self.popsize) * self.popsize
        return self.first_cma + ((k - self.first_cma) // self.popsize) * self.popsize

    def _params(self, x: np.ndarray) -> dict[str, float]:
        x = np.clip(x, self.lo, self.hi)
        return {d.name: float(min(max(math.exp(v) if d.log else v, d.lo), d.hi)) for d, v in zip(self.dims, x)}

    def _x(self, params: dict[str, float]) -> np.ndarray:
        return np.array([math.log(params[d.name]) if d.log else params[d.name] for d in self.dims])

    def random(self, k: int) -> dict[str, float]:
        """Candidate ``k`` of the random phase (0: the reference gains)."""
        if k == 0:
            return dict(self.start)
        u = np.random.default_rng([self.seed, k]).random(len(self.dims))
        return self._params(self.lo + u * (self.hi - self.lo))

    def next(self, history: Sequence[tuple[dict[str, float], float]], room: int) -> list[dict[str, float]]:
        """The next candidates after the finished trials ``history`` (their parameters and values, in
        order): the rest of the random phase's batch (at most ``popsize``) or of CMA-ES's generation, at
        most ``room``."""
        k0 = len(history)
        if room <= 0:
            return []
        if k0 < self.first_cma:  # the rest of k0's batch (a generation_start boundary, whatever came before)
            n = min(room, max(1, min(self.generation_start(k0) + self.popsize, self.startup) - k0))
            return [self.random(k) for k in range(k0, k0 + n)]
        from cmaes import CMA, get_warm_start_mgd

        values = np.array([v for _, v in history], dtype=float)
        worst = float(np.max(values[np.isfinite(values)])) if np.isfinite(values).any() else 1e6
        value = lambda v: v if math.isfinite(v) else worst + 1.0  # noqa: E731
        bounds = np.stack([self.lo, self.hi], axis=1)
        source = [(self._x(p), value(v)) for p, v in history[: self.startup]]
        if len(source) >= 10:
            mean, sigma, cov = get_warm_start_mgd(source, gamma=0.1, alpha=0.1)
            opt = CMA(
                mean=np.clip(mean, self.lo, self.hi),
                sigma=sigma,
                cov=cov,
                bounds=bounds,
                seed=self.seed + 1,
                population_size=self.popsize,
            )
        else:
            opt = CMA(
                mean=(self.lo + self.hi) / 2,
                sigma=float(np.min(self.hi - self.lo)) / 6,
                bounds=bounds,
                seed=self.seed + 1,
                population_size=self.popsize,
            )
        done = k0 - self.first_cma
        for g in range(done // self.popsize):  # the finished generations, told again
            at = self.first_cma + g * self.popsize
            opt.tell([(opt.ask(), value(history[at + i][1])) for i in range(self.popsize)])
        generation = [opt.ask() for _ in range(self.popsize)]
        offset = done % self.popsize
        return [self._params(x) for x in generation[offset : offset + room]]


def _given_sampler():
    """An Optuna sampler that proposes what it is handed (``.params``): the tune computes its candidates
    itself (:class:`Candidates`) and Optuna stores them (the study's journal, ask and tell)."""
    import optuna

    class Given(optuna.samplers.BaseSampler):
        params: dict[str, float] = {}

        def infer_relative_search_space(self, study, trial):
            return {}

        def sample_relative(self, study, trial, search_space):
            return {}

        def sample_independent(self, study, trial, param_name, param_distribution):
            return self.params[param_name]

    return Given()


def _local_pool(workers: int | None, scn: Scenario):
    """A process pool for the whole tune (its workers load numba, the robot and the law once)."""
    from concurrent.futures import ProcessPoolExecutor

    from ._pool import _exit_with_parent

    _warm_up(scn)  # before the pool forks, so its workers inherit it
    n = workers or min(2, os.cpu_count() or 1)
    return ProcessPoolExecutor(max_workers=n, initializer=_exit_with_parent, initargs=(os.getpid(),))


# ----------------------------------------------------------------------------- outputs
def _write_outputs(result: TuneResult, trials, verdicts: list[Verdict], dims) -> None:
    import tomli_w

    out, settings = result.out, result.settings
    controller, arm = settings["controller"], settings["arm"]
    head = (
        f"# ftsmc tune: {controller} on {arm}, {result.trials} trials over {len(result.cases)} cases "
        f"(seed {settings['seed']});\n# validated at dt = {settings['validate_dt']:g} s: objective "
        f"{result.verdict.objective:.4f} "
        f"({'feasible' if result.verdict.feasible else 'INFEASIBLE: ' + '; '.join(result.verdict.violations)})\n"
        + (f"# {_allowance_text(settings['allow_startup'])}\n" if settings.get("allow_startup") else "")
    )
    table: dict[str, Any] = {"controller": controller, "params": json_ready(result.params)}
    if result.sensing:  # the estimator's, for a scenario's [sensing] table (ftsmc simulate --params-file applies it)
        table["sensing"] = json_ready(result.sensing)
    if result.tuned_for:  # what the gains were tuned under: a run that estimates q̇ with full-state gains is told
        table["tuned_for"] = json_ready(result.tuned_for)
    atomic_write_text(out / "best.toml", head + tomli_w.dumps(table))
    _trials_table(trials, verdicts, dims, out / "trials.parquet")
    _figures(trials, verdicts, out)
    atomic_write_text(out / "report.md", report(result))


def _trials_table(trials, verdicts: list[Verdict], dims, path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ._io import atomic_path

    rows = []
    for t, v in zip(trials, verdicts):
        rows.append(
            {
                "number": t.number,
                "state": t.state.name,
                "value": t.value,
                "objective": v.objective,
                "feasible": v.feasible,
                "chattering": v.chattering,
                "effort_ratio": v.effort_ratio,
                "violations": "; ".join(v.violations),
                "cases_left": v.cases_left,  # the cases after its first breach, not judged (run only with prune off)
                **{f"param_{d.name}": t.params.get(d.name) for d in dims},
            }
        )
    with atomic_path(path) as tmp:
        pq.write_table(pa.Table.from_pylist(rows), tmp)


def pareto_front(points: np.ndarray) -> np.ndarray:
    """A mask of the non-dominated rows of ``points (n, k)`` (every column minimised; nan rows never
    on the front)."""
    pts = np.asarray(points, dtype=float)
    ok = np.isfinite(pts).all(axis=1)
    front = np.zeros(len(pts), bool)
    for i in np.nonzero(ok)[0]:
        others = pts[ok]
        dominated = np.any(np.all(others <= pts[i], axis=1) & np.any(others < pts[i], axis=1))
        front[i] = not dominated
    return front


def _figures(trials, verdicts: list[Verdict], out: Path) -> None:
    from .viz.plots import plt, save_figure

    n = np.array([t.number for t in trials])
    v = np.array([x.value for x in verdicts])
    feas = np.array([x.feasible for x in verdicts], bool)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.scatter(n[feas], v[feas], s=8, label="feasible")
    ax.scatter(n[~feas], v[~feas], s=8, marker="x", color="tab:red", label="infeasible")
    ax.plot(n, np.minimum.accumulate(v), color="k", lw=1.2, label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("value (J, log10 late RMS [rad];\n> 1: infeasible)")
    ax.legend(fontsize=8)
    ax.set_title("ftsmc tune: the objective's progress", fontsize=9)
    fig.tight_layout()
    save_figure(fig, out / "progress.png", dpi=110)

    J = np.array([x.objective for x in verdicts])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, key, label in (
        (axes[0], "chattering", "mean log10(torque variation / reference gains')"),
        (axes[1], "effort_ratio", "largest late |τ| / effort limit"),
    ):
        c = np.array([getattr(x, key) for x in verdicts])
        pts = np.stack([J, c], axis=1)
        pts[~feas] = np.nan
        front = pareto_front(pts)
        ax.scatter(c[~feas], J[~feas], s=8, marker="x", color="tab:red", alpha=0.5, label="infeasible")
        ax.scatter(c[feas & ~front], J[feas & ~front], s=8, color="tab:blue", label="feasible")
        order = np.argsort(c[front])
        ax.plot(c[front][order], J[front][order], "o-", color="k", ms=4, lw=1, label="Pareto front (feasible)")
        ax.set_xlabel(label, fontsize=8)
        ax.set_ylabel("objective J: ½ (mean + worst) log10 late RMS [rad]", fontsize=8)
        ax.legend(fontsize=7)
    fig.suptitle("ftsmc tune: tracking error against chattering and peak torque, every trial", fontsize=9)
    fig.tight_layout()
    save_figure(fig, out / "pareto.png", dpi=110)


def report(result: TuneResult, title: bool = True) -> str:
    """``report.md``: the best gains against the reference gains, on every search and held-out case
    (``title``: with its ``#`` heading)."""
    settings = result.settings
    controller, arm = settings["controller"], settings["arm"]
    lines = ([f"# ftsmc tune: {controller} on {arm}", ""] if title else []) + [
        f"{result.trials} trials (seed {settings['seed']}, "
        + (
            f"CMA-ES after {settings['startup']} random, {settings['population']} a generation),"
            if result.trials > settings["startup"]
            else f"all random: CMA-ES would have begun after {settings['startup']}),"
        )
        + f" {len(result.cases)} search cases at dt = {settings['dt']:g} s "
        f"(best value {result.search_value:.4f}), validated at dt = {settings['validate_dt']:g} s"
        + (
            ""
            if settings.get("validate_engine", DEFAULT_ENGINE) == DEFAULT_ENGINE
            else f" on {settings['validate_engine']}"
        )
        + (
            f" (the MJCF {Path(settings['validate_mjcf']).name} for the cases that keep the plant, ftsmc's robot "
            "for those that scale its model)"
            if settings.get("validate_mjcf")
            else ""
        )
        + " on those and "
        f"{len(result.heldout)} held-out cases; T = {settings['T']:g} s. The search's {result.finalists} best were "
        f"run on the search cases at the validation step; the best there is the tune's (trial {result.trial}, "
        f"the search's {_ordinal(result.search_rank)}).",
        "",
        _reach_text(settings.get("reach", False)),
        *(
            [
                "",
                f"Each candidate's cases judged in stages of {', '.join(str(n) for n in STAGES)} and the rest "
                "(first where the best candidate so far errs most, then where most candidates broke a constraint), "
                "stopping at the first case that breaks one or after a stage where its objective can no longer be "
                f"{PRUNE_MARGIN:g} below the "
                f"{_ordinal(PRUNE_RANK)} of the earlier generations': {result.stopped} of {result.trials} "
                "candidates stopped early; "
                f"{result.case_runs} of {result.trials * len(result.cases)} case runs.",
            ]
            if result.case_runs
            else []
        ),
        *(["", _allowance_text(settings["allow_startup"]) + "."] if settings.get("allow_startup") else []),
        *(
            [
                "",
                "Left out, as they would run the nominal plant: "
                + "; ".join(f"{c} ({why})" for c, why in settings["left_out"].items())
                + ". To tune against their error, give the arm's rotor inertia (an arm file's `armature`, an SRDF's "
                "`<rotor_params>`, a URDF's `drake:rotor_inertia`, an MJCF's `armature`) or damping (the URDF's "
                "`<dynamics damping>`), or measure them: `ftsmc identify`.",
            ]
            if settings.get("left_out")
            else []
        ),
        "",
        "Objective ½ (mean + worst) of log10 late RMS [rad], validated: search cases "
        + _verdict_text(result.verdict)
        + ("" if result.heldout_verdict is None else "; held-out cases " + _verdict_text(result.heldout_verdict))
        + ".",
        "",
        "| parameter | starting gains | tuned |",
        "|---|---|---|",
    ]
    refp = CONTROLLERS[controller].Params(**settings["reference"]).to_dict()
    for k, v in result.params.items():
        lines.append(f"| {k} | {refp.get(k)} | {v:.6g} |" if isinstance(v, float) else f"| {k} | {refp.get(k)} | {v} |")
    for k, v in result.sensing.items():
        lines.append(f"| sensing.{k} | the cases' | {v:.6g} |")
    lines += ["", report_table(result), *model_table(result)]
    return "\n".join(lines)


def model_table(result: TuneResult) -> list[str]:
    """``report.md``'s sensitivity to the model: the tuned gains on each case whose plant is not the law's model
    (rotor inertia, damping, friction, masses, payload), their late RMS error against the nominal case's and
    their whole-run limit figures; empty without such cases."""
    names = result.cases + result.heldout
    rows = dict(zip(names, result.rows["best"]))
    mine = [c for c in result.model_cases if c in rows]
    if not mine:
        return []
    nominal = rows.get("nominal", {}).get("rms_error_late") if rows.get("nominal", {}).get("status") == "ok" else None

    out = [
        "Sensitivity to the model: the tuned gains where the plant is not the law's model (the law keeps the "
        "description's), late RMS error against the nominal case's"
        + ("" if nominal else " (no nominal case ran)")
        + ", and the whole run's largest |τ|/limit and |q̇|/limit.",
        "",
        "| case | set | tuned RMS | × nominal | |τ|/limit | |q̇|/limit |",
        "|---|---|---|---|---|---|",
    ]
    for c in mine:
        r = rows[c]
        rms = r.get("rms_error_late") if r.get("status") == "ok" else None
        ratio = "×" if rms is None or not nominal else f"{rms / nominal:.3g}"
        out.append(
            f"| {c} | {'search' if c in result.cases else 'held out'} | "
            f"{_figure(r, 'rms_error_late', '.3g')} | {ratio} | "
            f"{_figure(r, 'effort_ratio', '.3f')} | {_figure(r, 'velocity_ratio', '.3f')} |"
        )
    return [*out, ""]


#: what each kind of violation says, for :func:`binding` (a phrase of the judge's lines → its name)
_BINDING = (
    ("beyond the velocity limit", "velocity limit"),
    ("at or beyond the effort limit", "effort limit"),
    ("left the position range", "position range"),
    (": flails", "flailing"),
    (": failed", "failed runs"),
    (": chatters", "chattering"),
    ("does not resolve", "unresolved step"),
)


def binding(violations: Sequence[str]) -> str:
    """What binds, from a verdict's violation lines: each constraint broken and in how many cases, the most
    broken first (e.g. ``"velocity limit (9 cases), effort limit (4 cases)"``)."""
    cases: dict[str, set[str]] = {}
    for line in violations:
        for phrase, name in _BINDING:
            if phrase in line:
                cases.setdefault(name, set()).add(line.split(": ", 1)[0])
    ranked = sorted(cases.items(), key=lambda kv: -len(kv[1]))
    return ", ".join(f"{name} ({len(c)} case{'s' if len(c) != 1 else ''})" for name, c in ranked)


#: an infeasible tune whose only breaches are the effort limit, all within this share of T, is told of the
#: start-up allowance (:func:`startup_hint`)
STARTUP_HINT = 0.1


def _reach_text(reach: bool) -> str:
    """How a tune's cases start, said in its report."""
    if reach:
        return (
            "Each case reaches its reference from its start first (a ruckig segment within half the URDF's velocity "
            "limits, `ftsmc.references.reaching`), then tracks it delayed by that segment: no case starts with a step."
        )
    return "The cases' references as compare runs them (`--no-reach`): a start off the reference steps."


def startup_hint(verdict: Verdict, T: float) -> str | None:
    """The start-up allowance that would accept ``verdict``, where its only breaches are the effort limit
    within the first :data:`STARTUP_HINT` of the runs' horizon ``T``; else None."""
    until = verdict.effort_only_until
    if until is None or until > STARTUP_HINT * T:
        return None
    return (
        f"every breach is the effort limit, the last at t = {until:.3g} s: a start-up transient. --allow-startup "
        f"{math.ceil(until * 100) / 100:g} allows the drive to clip there (velocity and position limits are judged "
        "over the whole run regardless)"
    )


def _allowance_text(s: float) -> str:
    """What a tune with a start-up allowance judged differently, said in its report and ``best.toml``."""
    return (
        f"Start-up allowance (--allow-startup {s:g}): the effort limit reached in a case's first {s:g} s does not "
        "make it infeasible; the velocity and position limits are judged over the whole run"
    )


def _ordinal(k: int) -> str:
    return "best" if k == 1 else f"{k}{'nd' if k == 2 else 'rd' if k == 3 else 'th'} best"


def _verdict_text(v: Verdict) -> str:
    return f"{v.objective:.4f}, " + ("feasible" if v.feasible else "**infeasible**: " + "; ".join(v.violations))


def _figure(r: dict[str, Any], k: str, fmt: str) -> str:
    """A row's figure ``k`` in ``fmt``, ``×`` where the run failed or has none."""
    v = r.get(k) if r.get("status") == "ok" else None
    return "×" if v is None else format(v, fmt)


def report_table(result: TuneResult) -> str:
    """The per-case table of a tune: the reference and the tuned gains on every search and held-out case."""
    best, ref = result.rows["best"], result.rows["reference"]
    names = result.cases + result.heldout
    joints = result.settings.get("joint_names")
    lines = [
        f"Per case at dt = {result.settings['validate_dt']:g} s: late RMS error [rad] (second half), worst "
        "joint's torque variation [N·m/s] over the second half, the largest |τ|/effort limit and |q̇|/velocity "
        "limit over the whole run; held-out cases were never seen by the search. The starting gains are the "
        "search's first candidate: the benchmark's gain rule for the law (`ftsmc.compare.GAINS`, the paper's "
        "gains) with what the tune holds (the law's `tune_defaults` and `--fix`): a variant of the paper's law, "
        "not the paper's law itself.",
        "",
        "| case | set | starting gains RMS | tuned RMS | starting variation | tuned variation | tuned |τ|/limit "
        "| tuned |q̇|/limit |",
        "|---|---|---|---|---|---|---|---|",
    ]

    for i, name in enumerate(names):
        b, r = best[i], ref[i]
        lines.append(
            f"| {name} | {'search' if i < len(result.cases) else 'held out'} | "
            f"{cmp.cell(r, joints)} | {cmp.cell(b, joints)} | "
            f"{_figure(r, 'worst_torque_variation', '.3g')} | {_figure(b, 'worst_torque_variation', '.3g')} | "
            f"{_figure(b, 'effort_ratio', '.3f')} | {_figure(b, 'velocity_ratio', '.3f')} |"
        )
    lines += [
        "",
        "Cells as in `ftsmc compare`: `flails` above 1 rad, `saturated` at the torque limit more than half "
        "the run, `unresolved` the step did not resolve the closed loop, `×` failed, " + cmp.LIMIT_LEGEND + ", "
        "`~` chattering.",
        "",
    ]
    return "\n".join(lines)


__all__ = [
    "CHATTERING_FACTOR",
    "Dimension",
    "ERROR_FLOOR",
    "FAILED_RAD",
    "STARTUP",
    "STARTUP_HINT",
    "TuneResult",
    "VALIDATE_DT",
    "Verdict",
    "judge",
    "pareto_front",
    "reference_params",
    "report",
    "report_table",
    "search_space",
    "startup_hint",
    "tune",
]
