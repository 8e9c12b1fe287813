"""ftsmc tune: the objective and constraints, the search space, and tunes end to end (CLI, resume,
pool and Dask)."""

import importlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import ftsmc

tn = importlib.import_module("ftsmc.tune")  # the module (ftsmc.tune is the function)
from ftsmc import compare as cmp
from ftsmc.cli import main
from ftsmc.errors import ParameterError
from ftsmc.scenarios import load_params_file

CASES = ["nominal", "impact 30 %, 20 ms"]
HELD = ["sinusoid 8 %, 2.5 Hz"]
TINY = dict(T=0.6, dt=2e-3, validate_dt=1e-3, cases=CASES, heldout=HELD, progress=False)


def row(rms, tv=100.0, ratio=0.5, status="ok", **limits):
    return {
        "status": status,
        "error": "" if status == "ok" else "SimulationDivergedError: boom",
        "rms_error_late": rms,
        "worst_torque_variation": tv,
        "effort_ratio_late": ratio,
        **limits,
    }


# ----------------------------------------------------------------------------- judging
def test_objective_is_the_mean_and_worst_log_of_the_late_errors_with_a_floor():
    v = tn.judge([row(1e-3), row(1e-2), row(1e-9)], [row(1e-1)] * 3)
    assert v.feasible and v.violations == ()
    mean = (-3 - 2 + math.log10(tn.ERROR_FLOOR)) / 3
    assert v.value == v.objective == pytest.approx(0.5 * (mean - 2))
    # all cases a little worse beats one case drifting
    assert (
        tn.judge([row(2e-3)] * 3, [row(1.0)] * 3).value
        < tn.judge([row(1e-4), row(1e-4), row(5e-2)], [row(1.0)] * 3).value
    )


def test_cases_are_judged_in_order_up_to_the_first_breach_or_the_bound(monkeypatch):
    """Issue 46: a generation's candidates have their cases judged in one order (where the best candidate so far
    errs most, then where most broke a constraint, then the starting gains' hardest), stage by stage, up to the
    first case that breaks a constraint (each case left adds 1: a candidate that gets further ranks better) or the
    end of a stage after which its least objective is not below the bound (its value then in [0, 1): below the
    infeasible, above every candidate judged in full); what comes after the stop counts for nothing, run or not;
    a candidate judged on every case gets judge's verdict."""
    assert tn.stages(list(range(12))) == [[0], [1, 2], [3, 4], [5, 6], [7, 8, 9, 10], [11]]  # 1, 2, 2, 2, 4, rest
    monkeypatch.setattr(tn, "STAGES", (2, 4))
    ref = [row(1e-4), row(2e-3), row(None, status="failed"), row(1e-3)]
    order = tn.case_order(ref)
    assert order == [2, 1, 3, 0]  # the starting gains: the failed run, then from the largest late RMS down
    assert tn.case_order([row(1e-3), row(1e-3), row(2e-3)]) == [2, 0, 1]  # ties in the cases' order
    best = [row(1e-5), row(1e-5), row(3e-4), row(2e-3)]  # the best so far errs most in d, then c; a and b floored
    assert tn.case_order(ref, best, breaches=[0, 4, 0, 0]) == [3, 2, 1, 0]  # then b: where most broke a limit
    assert tn.stages(order) == [[2, 1], [3, 0]]
    good = [row(1e-4), row(1e-5), row(1e-6), row(1e-4)]
    v = tn.judge_in_order(good, order, ref, names=list("abcd"))
    assert v == tn.judge(good, ref, names=list("abcd")) and v.feasible and v.cases_left == 0
    sat = dict(effort_ratio=1.0, effort_until=0.5, warnings="torque_saturated:j1")
    broken = [row(1e-4), row(1e-4, **sat), row(1e-6), row(9.0)]  # b breaks the effort limit, d flails
    v = tn.judge_in_order(broken, order, ref, names=list("abcd"))
    prefix = tn.judge([broken[2], broken[1]], [ref[2], ref[1]], names=["c", "b"])  # c passes, then b: d unseen
    assert not v.feasible and v.cases_left == 2 and v.value == pytest.approx(prefix.value + 2)
    assert v.violations == prefix.violations + ("stopped there: 2 cases after it not judged",)
    not_run = [None, broken[1], broken[2], None]  # what a pruned search holds: the same verdict
    assert tn.judge_in_order(not_run, order, ref, names=list("abcd")) == v
    with pytest.raises(ParameterError, match="a row for every case its judging reaches"):
        tn.judge_in_order([None, good[1], good[2], None], order, ref)  # no stop after the first stage
    late = [row(1e-4), row(1e-4), row(1e-6), row(1e-4, **sat)]  # the breach in the last stage: further on
    assert tn.judge_in_order(late, order, ref).value < v.value
    # the bound: after the first stage (c, b) the least objective is ½((log c + log b + 2 log floor) / 4 + max)
    poor = [None, row(1e-2), row(1e-3), None]
    least = 0.5 * ((-2 - 3 - 4 - 4) / 4 - 2)
    assert tn.least_objective([poor[2], poor[1]], 4) == pytest.approx(least)
    v = tn.judge_in_order(poor, order, ref, names=list("abcd"), bound=least + tn.PRUNE_MARGIN - 1e-9)
    assert not v.feasible and v.objective == pytest.approx(least) and v.cases_left == 2
    assert v.value == pytest.approx((least + 4) / 4)  # of its 2 stages, 1 finished: in [0, 1), by its objective
    assert v.violations[0].startswith(f"stopped after 2 cases: its objective is at least {least:.4f}, not 0.01 below")
    assert tn.judge_in_order(poor, order, ref, bound=least + tn.PRUNE_MARGIN).cases_left == 2  # a tie: stopped
    with pytest.raises(ParameterError):  # a bound it can still beat by more than the margin: its last stage is needed
        tn.judge_in_order(poor, order, ref, bound=least + tn.PRUNE_MARGIN + 1e-6)
    assert tn.pruning_bound([-2.0, -3.0, -1.0], rank=2) == -2.0 and tn.pruning_bound([-1.0], rank=2) is None
    c = tn.Candidates([tn.Dimension("a", 0.1, 10.0, True)], {"a": 1.0}, seed=0, startup=25, popsize=10)
    assert [c.generation_start(k) for k in (0, 9, 10, 24, 25, 34, 35)] == [0, 0, 10, 20, 25, 25, 35]
    assert len(c.next([({"a": 1.0}, 0.0)] * 15, 100)) == 5  # the rest of 15's batch: its generation, resumed


def test_a_flailing_run_is_infeasible_and_ranks_below_every_feasible_one():
    good = tn.judge([row(0.9), row(0.9)], [row(1.0)] * 2)
    flail = tn.judge([row(1e-6), row(16.6)], [row(1.0)] * 2, names=["nominal", "impact"])
    assert good.feasible and not flail.feasible
    assert flail.value > 1.0 > 0.0 >= good.value
    assert "impact: flails" in flail.violations[0] and "16.6 rad" in flail.violations[0]


def test_a_failed_run_counts_as_the_failure_error_and_is_infeasible():
    v = tn.judge([row(None, status="failed"), row(1e-3)], [row(1e-3)] * 2, names=["a", "b"])
    assert not v.feasible and v.objective == pytest.approx(0.5 * ((math.log10(tn.FAILED_RAD) - 3) / 2 + 2))
    assert v.violations[0].startswith("a: failed (SimulationDivergedError")


def test_a_chattering_run_is_penalised_by_how_far_it_is_over_the_limit():
    ref = [row(1e-2, tv=1000.0)] * 2
    ok = tn.judge([row(1e-4, tv=2900.0)] * 2, ref)
    some = tn.judge([row(1e-4, tv=6000.0), row(1e-4, tv=2000.0)], ref, names=["noise", "nominal"])
    more = tn.judge([row(1e-4, tv=60000.0), row(1e-4, tv=2000.0)], ref)
    assert ok.feasible and not some.feasible and not more.feasible
    assert "noise: chatters" in some.violations[0] and "3 × the starting gains'" in some.violations[0]
    assert more.value - some.value == pytest.approx(1.0)  # one decade further over the limit
    assert tn.judge([row(1e-4, tv=6000.0)] * 2, ref, chattering_factor=10.0).feasible


def test_every_limit_over_the_whole_run_start_included_names_the_joint():
    """Issue 36: feasibility judged only the torque, only over the second half; the Gen3's tuned gains broke
    joint 7's velocity limit at t = 3 ms and were reported feasible."""
    sat = dict(effort_ratio=1.0, effort_until=0.01, warnings="torque_saturated:joint_2")
    v = tn.judge([row(1e-4, **sat)], [row(1e-3)], names=["nominal"])
    assert not v.feasible
    assert v.violations == ("nominal: joint_2 at or beyond the effort limit (|τ|/limit = 1; last at t = 0.01 s)",)
    assert tn.judge([row(1e-4, **sat)], [row(1e-3)], allow_startup=0.02).feasible  # within the allowance
    late = tn.judge([row(1e-4, **{**sat, "effort_until": 0.03})], [row(1e-3)], names=["d"], allow_startup=0.02)
    assert not late.feasible and "after the first 0.02 s, last at t = 0.03 s" in late.violations[0]
    fast = dict(velocity_ratio=1.69, velocity_until=0.003, warnings="velocity_limit:joint_7")
    (why,) = tn.judge([row(1e-4, **fast)], [row(1e-3)], names=["nominal"]).violations
    assert why == "nominal: joint_7 beyond the velocity limit (1.69× it; last at t = 0.003 s)"
    # the allowance is the effort limit's alone: a velocity or position breach trips a real arm at any time
    (why,) = tn.judge([row(1e-4, **fast)], [row(1e-3)], names=["nominal"], allow_startup=0.02).violations
    assert why == "nominal: joint_7 beyond the velocity limit (1.69× it; last at t = 0.003 s)"
    out = dict(position_excess=0.02, position_until=1.5, warnings="position_limit:j1; velocity_limit:j2")
    (why,) = tn.judge([row(1e-4, **out)], [row(1e-3)], names=["c"]).violations
    assert why == "c: j1 left the position range by 0.02 rad (last at t = 1.5 s)"
    assert not tn.judge([row(1e-4, **out)], [row(1e-3)], allow_startup=2.0).feasible
    within = dict(effort_ratio=0.7, velocity_ratio=0.9, position_excess=0.0)  # never reached: *_until None
    assert tn.judge([row(1e-4, ratio=0.999, **within)], [row(1e-3)]).feasible
    assert tn.judge([row(1e-4, ratio=None)], [row(1e-3)]).feasible  # no limits: no constraint
    # further over a limit ranks worse
    worse = tn.judge([row(1e-4, **{**fast, "velocity_ratio": 7.8})], [row(1e-3)])
    assert worse.value > tn.judge([row(1e-4, **fast)], [row(1e-3)]).value


def test_judge_on_rows_of_real_runs(plant, nominal):
    """The sweep's rows of a clipped, flailing run and of a tracking run, judged."""
    from ftsmc.sweep import run_one

    base = ftsmc.Scenario(T=0.5, dt=1e-3, disturbance={"kind": "none"})
    good = run_one(base.to_dict())
    clipped = run_one(base.replace(torque_limit=1.0).to_dict())  # far below what the arm needs
    assert good["rms_error_late"] < 1.0 and clipped["effort_ratio_late"] == pytest.approx(1.0)
    assert not tn.judge([clipped], [good]).feasible
    # the whole-run figures against the run itself
    res = ftsmc.Scenario(**{**base.to_dict(), "torque_limit": 1.0}).run()
    tau_ratio = np.max(np.abs(res.tau) / 1.0)
    assert clipped["effort_ratio"] == pytest.approx(tau_ratio) and clipped["effort_until"] == pytest.approx(
        res.t[np.nonzero((np.abs(res.tau) >= 1.0 - 1e-9).any(axis=1))[0][-1]] - res.t[0]
    )
    lim = res.meta["limits"]
    assert clipped["velocity_ratio"] == pytest.approx(np.max(np.abs(res.dq) / np.array(lim["velocity"])))
    assert clipped["velocity_until"] is None and good["position_excess"] == 0.0 and good["position_until"] is None


# ----------------------------------------------------------------------------- the space
def test_search_space_from_the_laws_declarations_overridable():
    dims = {d.name: d for d in tn.search_space("anfnfsmc")}
    assert set(dims) == {
        "alpha1",
        "c1",
        "phi1",
        "alpha2",
        "c2",
        "eps",
        "boundary_layer",
        "adaptation_rate",
        "a0_init",
        "integral_rate",
    }
    assert dims["adaptation_rate"].log and (dims["adaptation_rate"].lo, dims["adaptation_rate"].hi) == (0.1, 1000.0)
    dims = {d.name: d for d in tn.search_space("anfnfsmc", {"phi1": (0.55, 0.9)}, {"eps": 0.01})}
    assert "eps" not in dims and not dims["phi1"].log
    # NFNFSMC does not search the adaptive law it does not have
    assert not {"adaptation_rate", "a0_init", "integral_rate"} & {d.name for d in tn.search_space("nfnfsmc")}
    import oracle

    for kind in oracle.builtin_kinds():
        assert tn.search_space(kind)  # every built-in law declares where to search


def test_search_space_errors_name_the_parameter_and_the_range():
    with pytest.raises(
        ParameterError,
        match=r"space\[phi1\] must lie inside the parameter's range .*0\.5, 1.*"
        r"got \[0\.2, 0\.9\]",
    ):
        tn.search_space("anfnfsmc", {"phi1": (0.2, 0.9)})
    with pytest.raises(ParameterError, match=r"space must name numeric parameters of anfnfsmc .*; got 'nope'"):
        tn.search_space("anfnfsmc", {"nope": (1, 2)})
    with pytest.raises(ParameterError, match=r"space\[alpha1\] must be an interval"):
        tn.search_space("anfnfsmc", {"alpha1": (3, 1)})


def test_pareto_front():
    pts = np.array([[1, 5], [2, 2], [3, 3], [5, 1], [np.nan, 0], [2, 2]])
    assert tn.pareto_front(pts).tolist() == [True, True, False, True, False, True]


# ----------------------------------------------------------------------------- tunes
def test_a_tune_holds_what_the_law_asks_unless_told_otherwise():
    # ANFNFSMC asks for its torque-unit bound (the paper's winds up under the motors' limits)
    assert tn.reference_params("anfnfsmc") == {"adaptation_rate": 10.0, "adaptation": "torque", "switching_on": "s"}
    # the variant is held as a whole: fixing one of its fields holds none of it (the paper's law)
    assert tn.reference_params("anfnfsmc", {"adaptation": "paper"}) == {"adaptation_rate": 10.0}
    assert tn.reference_params("anfnfsmc", {"alpha1": 2.0})["switching_on"] == "s"
    assert tn.reference_params("nfnfsmc") == {} and tn.reference_params("controller1") == {}
    assert "adaptation" not in {d.name for d in tn.search_space("anfnfsmc")}  # held, never searched


def test_tiny_tune_from_the_cli_writes_gains_every_command_takes(tmp_path, capsys):
    out = tmp_path / "t"
    assert (
        main(
            [
                "tune",
                "--arm",
                "two_link",
                "--controller",
                "anfnfsmc",
                "--budget",
                "6",
                "--T",
                "0.6",
                "--dt",
                "2e-3",
                "--validate-dt",
                "1e-3",
                "--cases",
                ";".join(CASES),
                "--heldout",
                HELD[0],
                "--out",
                str(out),
                "--no-progress",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "6 trials" in text and "held out" in text
    for f in ("best.toml", "trials.parquet", "report.md", "progress.png", "pareto.png", "tune.json"):
        assert (out / f).is_file(), f
    kind, params = load_params_file(out / "best.toml")
    assert kind == "anfnfsmc" and set(params) >= {"alpha1", "adaptation_rate"}
    from ftsmc.tomlfiles import load_tuned_for

    made = load_tuned_for(out / "best.toml")  # the sensing it was tuned under (issue 36)
    assert made is not None and made["cases"] >= 1 and made["velocity"] in ("measured", "mixed", "estimated")
    assert (made["velocity"] == "measured") == (made["estimating_cases"] == 0)
    # the law's tune default: the per-joint bound in torque units, held (not searched), in the gains
    assert params["adaptation"] == "torque" and "| adaptation | torque | torque |" in text
    ftsmc.controllers.ANFNFSMC.Params(**params)  # the law's own ranges accept them
    scn = ftsmc.Scenario.load(out / "best.toml")  # a scenario file as is
    assert scn.params == params
    import pyarrow.parquet as pq

    trials = pq.read_table(out / "trials.parquet").to_pylist()
    assert [t["number"] for t in trials] == list(range(6)) and all(t["state"] == "COMPLETE" for t in trials)
    # the first trial is the reference gains (compare's gain rule)
    assert trials[0]["param_adaptation_rate"] == 10.0 and trials[0]["param_alpha1"] == 1.0
    best = min(trials, key=lambda t: (t["value"], t["number"]))
    assert best["param_alpha1"] == pytest.approx(params["alpha1"])
    # ftsmc simulate --params-file takes it; another law's file is refused by name
    assert (
        main(
            [
                "simulate",
                "--params-file",
                str(out / "best.toml"),
                "--T",
                "0.2",
                "--out",
                str(tmp_path / "s"),
                "--no-progress",
            ]
        )
        == 0
    )
    assert json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert ftsmc.Scenario.load(tmp_path / "s" / "scenario.toml").params == params
    assert (
        main(
            [
                "simulate",
                "--params-file",
                str(out / "best.toml"),
                "--controller",
                "controller1",
                "--out",
                str(tmp_path / "s2"),
            ]
        )
        == 2
    )
    assert "holds parameters of 'anfnfsmc', not of the scenario's controller 'controller1'" in capsys.readouterr().err


def test_a_tune_of_other_settings_is_refused_and_a_longer_budget_resumes(tmp_path):
    out = tmp_path / "t"
    tn.tune("anfnfsmc", "two_link", out, budget=4, **TINY)
    with pytest.raises(ftsmc.FtsmcError, match=r"holds a tune of other settings \(seed differ\)"):
        tn.tune("anfnfsmc", "two_link", out, budget=4, seed=1, **TINY)
    r = tn.tune("anfnfsmc", "two_link", out, budget=7, **TINY)
    assert r.trials == 7
    with pytest.raises(ftsmc.FtsmcError, match=r"other settings \(fixed, reference differ\)"):
        tn.tune("anfnfsmc", "two_link", out, budget=7, fixed={"adaptation": "paper"}, **TINY)
    paper = tn.tune("anfnfsmc", "two_link", tmp_path / "paper", budget=2, fixed={"adaptation": "paper"}, **TINY)
    assert paper.params["adaptation"] == "paper" and r.params["adaptation"] == "torque"  # --fix overrides it
    once = tn.tune("anfnfsmc", "two_link", tmp_path / "once", budget=7, **TINY)
    assert r.params == once.params  # resumed or not, the same best
    ids = [json.loads(x)["run_id"] for x in (out / "evals" / "results.jsonl").read_text().splitlines()[1:]]
    assert len(ids) == len(set(ids))  # every run logged once


def _candidates(out):
    import pyarrow.parquet as pq

    rows = sorted(pq.read_table(out / "trials.parquet").to_pylist(), key=lambda t: t["number"])
    return [{k: v for k, v in t.items() if k.startswith("param_") or k in ("value",)} for t in rows]


@pytest.mark.parametrize("startup", [35, 4])
def test_an_interrupted_tune_draws_the_candidates_an_uninterrupted_one_draws(tmp_path, startup):
    """Issue 38: a tune's trials are a function of (seed, trial number, settings): a 12-trial tune stopped
    at five random points and resumed each time (a longer budget resumes a tune, as a restart after an
    interrupt does) has the same 12 candidates and the same best as the tune run at once, in the random
    phase (startup 35) and in CMA-ES's (startup 4, generations of 4)."""
    kw = dict(TINY, population=4, startup=startup, workers=1)
    once = tn.tune("anfnfsmc", "two_link", tmp_path / "once", budget=12, **kw)
    stops = sorted(np.random.default_rng(startup).choice(np.arange(1, 12), size=5, replace=False).tolist())
    out = tmp_path / "resumed"
    for b in stops + [12]:
        resumed = tn.tune("anfnfsmc", "two_link", out, budget=b, **kw)
    a, b = _candidates(tmp_path / "once"), _candidates(out)
    assert len(a) == len(b) == 12
    assert a == b
    assert len({json.dumps(t, sort_keys=True) for t in a}) == 12  # no candidate drawn twice
    assert resumed.params == once.params


def test_a_pruned_tune_draws_what_one_running_every_case_draws_and_resumes_to_it(tmp_path):
    """Issue 46: stopping a candidate's judging early (a breach, or a stage outside the best quarter of the earlier
    generations') runs fewer cases but changes no verdict: the tune that runs every case of every candidate draws
    the same candidates with the same values and picks the same best; a pruned tune interrupted and resumed
    (longer budgets, as a restart does) gives the same again."""
    four = ["nominal", "impact 30 %, 20 ms", "paper's d(t)", "sinusoid 5 %"]
    kw = dict(TINY, cases=four, heldout=[], population=4, startup=4, workers=1)
    pruned = tn.tune("anfnfsmc", "two_link", tmp_path / "pruned", budget=24, **kw)
    full = tn.tune("anfnfsmc", "two_link", tmp_path / "full", budget=24, prune=False, **kw)
    a, b = _candidates(tmp_path / "pruned"), _candidates(tmp_path / "full")
    assert len(a) == 24 and a == b and pruned.params == full.params and pruned.trial == full.trial
    assert pruned.stopped == full.stopped > 0  # the same candidates stopped: the full tune ran their rest for nothing
    assert pruned.case_runs < full.case_runs == 24 * len(four)
    out = tmp_path / "resumed"
    for budget in (3, 9, 14, 24):
        resumed = tn.tune("anfnfsmc", "two_link", out, budget=budget, **kw)
    assert _candidates(out) == a and resumed.params == pruned.params
    report = (tmp_path / "pruned" / "report.md").read_text()
    assert f"{pruned.stopped} of 24 candidates stopped early; {pruned.case_runs} of 96 case runs" in report


def test_candidates_are_a_function_of_the_seed_and_the_index():
    dims = [tn.Dimension("a", 1e-2, 1e2, True), tn.Dimension("b", 0.5, 0.9, False)]
    c = tn.Candidates(dims, {"a": 1.0, "b": 0.6}, seed=3, startup=6, popsize=4)
    assert c.random(0) == {"a": 1.0, "b": 0.6}
    assert c.random(4) == tn.Candidates(dims, {"a": 1.0, "b": 0.6}, seed=3, startup=6, popsize=4).random(4)
    assert c.random(4) != tn.Candidates(dims, {"a": 1.0, "b": 0.6}, seed=4, startup=6, popsize=4).random(4)
    for k in range(1, 6):
        p = c.random(k)
        assert 1e-2 <= p["a"] <= 1e2 and 0.5 <= p["b"] <= 0.9
    hist = [(c.random(k), float(k % 3)) for k in range(6)]
    gen = c.next(hist, 10)
    assert len(gen) == 4 and gen == c.next(hist, 10)  # one CMA-ES generation, the same each time
    assert c.next(hist + [(gen[0], 0.5)], 10) == gen[1:]  # the rest of the generation after a resume
    nxt = c.next(hist + [(g, 1.0) for g in gen], 10)
    assert len(nxt) == 4 and nxt != gen


def test_a_tune_killed_inside_ask_resumes(tmp_path):
    """A kill between Optuna creating a trial and storing its parameters leaves a running trial
    without a candidate (seen in CI: the resume then crashed in CMA-ES's warm start, the empty
    trial shrinking the search space). It counts for nothing: the budget's trials all complete,
    the empty one is marked failed and left out of trials.parquet, and the best is as without it."""
    import optuna
    import pyarrow.parquet as pq

    out = tmp_path / "t"
    tn.tune("anfnfsmc", "two_link", out, budget=4, **TINY)
    study = optuna.load_study(study_name="ftsmc-tune", storage=tn._storage(out / "study.journal"))
    study.ask()  # what the killed process left: a running trial, no parameter drawn
    r = tn.tune("anfnfsmc", "two_link", out, budget=7, **TINY)
    states = [t.state for t in study.get_trials(deepcopy=False)]
    assert r.trials == 7 and states.count(optuna.trial.TrialState.COMPLETE) == 7
    assert states[4] == optuna.trial.TrialState.FAIL and len(states) == 8
    trials = pq.read_table(out / "trials.parquet").to_pylist()
    assert len(trials) == 7 and all(t["state"] == "COMPLETE" for t in trials) and 4 not in [t["number"] for t in trials]
    # killed inside the very first ask: the reference gains are still the first candidate
    first = tmp_path / "first"
    first.mkdir()
    optuna.create_study(study_name="ftsmc-tune", storage=tn._storage(first / "study.journal")).ask()
    r0 = tn.tune("anfnfsmc", "two_link", first, budget=2, **TINY)
    ref = tn.tune("anfnfsmc", "two_link", tmp_path / "ref", budget=2, **TINY)
    assert r0.params == ref.params and r0.trials == 2


def test_a_killed_tune_resumes_with_no_run_lost_or_repeated(tmp_path):
    out = tmp_path / "t"
    cmd = [
        sys.executable,
        "-m",
        "ftsmc.cli",
        "tune",
        "--arm",
        "two_link",
        "--controller",
        "anfnfsmc",
        "--budget",
        "40",
        "--population",
        "6",
        "--T",
        "0.6",
        "--dt",
        "2e-3",
        "--validate-dt",
        "1e-3",
        "--cases",
        ";".join(CASES),
        "--heldout",
        HELD[0],
        "--out",
        str(out),
        "--no-progress",
        "--workers",
        "1",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    log = out / "evals" / "results.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if log.is_file() and len(log.read_text().splitlines()) > 30:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (out / "best.toml").exists()  # killed before the end
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=300)
    import pyarrow.parquet as pq

    trials = pq.read_table(out / "trials.parquet").to_pylist()
    assert len(trials) == 40 and all(t["state"] == "COMPLETE" for t in trials)
    ids = [json.loads(x)["run_id"] for x in log.read_text().splitlines()[1:]]
    assert len(ids) == len(set(ids))
    once = tn.tune("anfnfsmc", "two_link", tmp_path / "once", budget=40, population=6, workers=1, **TINY)
    assert load_params_file(out / "best.toml")[1] == once.params


def test_pool_and_dask_give_the_same_best(tmp_path):
    distributed = pytest.importorskip("distributed")
    pool = tn.tune("anfnfsmc", "two_link", tmp_path / "pool", budget=8, workers=2, **TINY)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None, silence_logs=40
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        dask = tn.tune("anfnfsmc", "two_link", tmp_path / "dask", budget=8, executor=client.get_executor(), **TINY)
    assert pool.params == dask.params and pool.verdict == dask.verdict


def test_a_candidate_the_law_refuses_is_an_infeasible_trial(tmp_path):
    """Controller 1 requires kappa1 > kappa2: searching both can propose a pair the law refuses."""
    r = tn.tune(
        "controller1",
        "two_link",
        tmp_path / "c1",
        budget=8,
        space={"kappa1": (1.05, 3.0), "kappa2": (1.05, 1.9)},
        **TINY,
    )
    import pyarrow.parquet as pq

    trials = pq.read_table(tmp_path / "c1" / "trials.parquet").to_pylist()
    refused = [t for t in trials if "refused by the law" in t["violations"]]
    assert refused and all(not t["feasible"] for t in refused)
    assert r.params["kappa1"] > r.params["kappa2"]


def test_tune_arguments_are_checked_before_anything_runs(tmp_path):
    with pytest.raises(ParameterError, match="budget must be an integer >= 1; got 0"):
        tn.tune("anfnfsmc", "two_link", tmp_path / "x", budget=0)
    with pytest.raises(ParameterError, match=r"heldout must name cases the search does not use .*\['nominal'\]"):
        tn.tune("anfnfsmc", "two_link", tmp_path / "x", cases=["nominal"], heldout=["nominal"])
    with pytest.raises(ftsmc.FtsmcError, match="controller"):
        tn.tune("nope", "two_link", tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_tune_searches_the_velocity_estimators_parameters_with_the_laws(tmp_path):
    """``sensing.NAME`` in ``space`` searches the estimator of the cases that estimate q̇; best.toml's
    [sensing] holds the best values and ``ftsmc simulate --params-file`` applies them."""
    sens = {"encoder_counts": 16384, "velocity": "fixed_time", "lipschitz": 100.0}
    custom = {"real sensors": {"control_period": 2e-3, "sensing": sens}, "plain": {}}
    out = tmp_path / "t"
    r = tn.tune(
        "anfnfsmc",
        "two_link",
        out,
        budget=6,
        custom_cases=custom,
        **{**TINY, "cases": ["real sensors", "plain"], "heldout": []},
        space={"sensing.lipschitz": (20.0, 2000.0)},
        fixed={"sensing.beta": 2.0},
    )
    import tomllib

    import pyarrow.parquet as pq

    best = tomllib.loads((out / "best.toml").read_text())
    assert best["sensing"] == {"lipschitz": r.sensing["lipschitz"], "beta": 2.0}
    assert 20.0 <= r.sensing["lipschitz"] <= 2000.0 and "sensing.lipschitz" not in best["params"]
    tried = {t["param_sensing.lipschitz"] for t in pq.read_table(out / "trials.parquet").to_pylist()}
    assert len(tried) == 6 and 100.0 in tried  # the cases' value is the start
    from ftsmc.cli import main

    scn = tmp_path / "scn.toml"
    ftsmc.Scenario(T=0.02, dt=1e-3, control_period=2e-3, sensing=sens).save(scn)  # the tiny tune's gains, briefly
    assert (
        main(
            [
                "simulate",
                str(scn),
                "--params-file",
                str(out / "best.toml"),
                "--out",
                str(tmp_path / "run"),
                "--no-progress",
            ]
        )
        == 0
    )
    meta = ftsmc.Result.load(tmp_path / "run" / "run.npz").meta
    assert meta["sensing"]["lipschitz"] == r.sensing["lipschitz"] and meta["sensing"]["beta"] == 2.0


def test_a_candidates_estimator_parameters_reach_its_runs():
    """The scenarios a candidate runs carry its sensing.NAME values (and its gains) in the cases that
    estimate q̇ with that estimator, the cases' own elsewhere; the ids of two candidates differing only
    there differ (the sweep log would otherwise hand one candidate the other's run)."""
    sens = {"encoder_counts": 16384, "velocity": "difference", "cutoff": 50.0}
    real, plain = ftsmc.Scenario(T=0.05, dt=1e-3, control_period=2e-3, sensing=sens), ftsmc.Scenario(T=0.05, dt=1e-3)
    held = {"alpha1": 2.0, "sensing.cutoff": 50.0}
    a = tn.candidate_scenarios([real, plain], held, {"c1": 3.0, "sensing.cutoff": 17.5}, "difference")
    b = tn.candidate_scenarios([real, plain], held, {"c1": 3.0}, "difference")
    assert a[0].sensing == {**sens, "cutoff": 17.5} and b[0].sensing == sens and a[1].sensing == plain.sensing
    assert a[0].params == {"alpha1": 2.0, "c1": 3.0} == a[1].params
    from ftsmc.sweep import run_id

    assert run_id(a[0]) != run_id(b[0]) and run_id(a[1]) == run_id(b[1])
    assert a[0].run().meta["sensing"]["cutoff"] == 17.5


def test_estimator_parameters_need_cases_that_estimate_the_velocity(tmp_path):
    with pytest.raises(ParameterError, match=r"^space must name sensing.\* parameters only for search cases that"):
        tn.tune("anfnfsmc", "two_link", tmp_path / "x", budget=2, space={"sensing.lipschitz": (1.0, 10.0)}, **TINY)
    custom = {"s": {"control_period": 2e-3, "sensing": {"velocity": "difference"}}}
    with pytest.raises(
        ParameterError,
        match=r"^space must name parameters of the 'difference' estimator \(sensing.cutoff\); got 'sensing.lipschitz'",
    ):
        tn.tune(
            "anfnfsmc",
            "two_link",
            tmp_path / "x",
            budget=2,
            custom_cases=custom,
            **{**TINY, "cases": ["s"], "heldout": []},
            space={"sensing.lipschitz": (1.0, 10.0)},
        )
    assert not (tmp_path / "x").exists()


def test_a_tune_goes_to_compares_folder_for_its_reference_gains(tmp_path, monkeypatch):
    # ANFNFSMC's default (the torque-unit bound on s) is compare's "ANFNFSMC (torque, on s)"; --fix adaptation=paper
    # the paper's row; compare --gains reads each back under its own label
    monkeypatch.chdir(tmp_path)
    tiny = ["--budget", "1", "--T", "0.3", "--dt", "2e-3", "--validate-dt", "2e-3", "--cases", "nominal"]
    tiny += ["--heldout", HELD[0], "--workers", "1", "--no-progress"]
    for extra in ([], ["--fix", "adaptation=paper"]):
        main(["tune", "--arm", "two_link", "--controller", "anfnfsmc", *tiny, *extra])
    root = tmp_path / "results" / "tune"
    assert load_params_file(root / "two_link" / "anfnfsmc-torque-on-s" / "best.toml")[1]["adaptation"] == "torque"
    paper = load_params_file(root / "two_link" / "anfnfsmc-paper" / "best.toml")[1]
    assert paper["adaptation"] == "paper" and paper.get("switching_on", "sbar") == "sbar"
    assert load_params_file(root / "two_link" / "anfnfsmc-torque-on-s" / "best.toml")[1]["switching_on"] == "s"
    per_arm, missing = cmp.tuned_gains(root, ["two_link"], cmp.GAINS)
    assert per_arm["two_link"]["ANFNFSMC (torque, on s) (tuned)"][1]["switching_on"] == "s"
    assert per_arm["two_link"]["ANFNFSMC (paper) (tuned)"][1]["adaptation"] == "paper"


def test_the_tune_keeps_the_finalist_best_at_the_validation_step(tmp_path, monkeypatch):
    """The search's best few are run on the search cases at validate_dt; the one that is best there is
    the tune's, never worse there than the search's best alone (FINALISTS = 1, the same study)."""
    kw = dict(TINY, budget=12, startup=6, workers=1)
    one = tn.tune("anfnfsmc", "two_link", tmp_path / "t", **kw)
    assert one.finalists == 5 and 1 <= one.search_rank <= 5 and one.trial >= 0
    assert f"(trial {one.trial}, the search's " in (tmp_path / "t" / "report.md").read_text()
    monkeypatch.setattr(tn, "FINALISTS", 1)
    alone = tn.tune("anfnfsmc", "two_link", tmp_path / "t", **kw)  # the same folder: the study resumes, nothing runs
    assert alone.finalists == 1 and alone.search_rank == 1
    assert one.verdict.value <= alone.verdict.value


def test_compare_gains_checks_the_arm_a_tune_was_made_on(tmp_path, monkeypatch):
    """Issue 38, 2 and issue 36, 3: tune folders are keyed by the arm file's stem, so compare --gains checks
    tune.json's arm identity (a hash of the models) against the arm it runs: a tune of a Panda arm file
    named ur5.toml is refused for the real UR5, as is the same file edited; two arms of one stem are refused;
    a tune's own folder, its best.toml, or a folder holding no tune is refused, not run without gains."""
    monkeypatch.chdir(tmp_path)
    arms = tmp_path / "some" / "dir"
    arms.mkdir(parents=True)
    (arms / "two_link.toml").write_text('urdf = "two_link"\narmature = [1.0, 1.0]\n')  # not the paper's 5 kg·m²
    tiny = ["--budget", "1", "--T", "0.3", "--dt", "2e-3", "--validate-dt", "2e-3", "--cases", "nominal"]
    tiny += ["--heldout", HELD[0], "--workers", "1", "--no-progress"]
    assert main(["tune", "--arm", str(arms / "two_link.toml"), "--controller", "anfnfsmc", *tiny]) == 0
    root = tmp_path / "results" / "tune"
    made = json.loads((root / "two_link" / "anfnfsmc-torque-on-s" / "tune.json").read_text())
    assert made["arm_model"] == cmp.arm_identity(str(arms / "two_link.toml")) != cmp.arm_identity("two_link")
    with pytest.raises(ParameterError, match=r"anfnfsmc-torque-on-s must hold a tune of 'two_link' \(its model"):
        cmp.tuned_gains(root, ["two_link"], cmp.GAINS)
    per_arm, _ = cmp.tuned_gains(root, [str(arms / "two_link.toml")], cmp.GAINS)
    assert "ANFNFSMC (torque, on s) (tuned)" in per_arm[str(arms / "two_link.toml")]
    (arms / "two_link.toml").write_text('urdf = "two_link"\narmature = [2.0, 1.0]\n')  # the file edited since
    with pytest.raises(ParameterError, match=r"another arm, or this arm's files changed since"):
        cmp.tuned_gains(root, [str(arms / "two_link.toml")], cmp.GAINS)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "two_link.toml").write_text('urdf = "two_link"\n')
    with pytest.raises(ParameterError, match=r"arms must have distinct names: .* are both labelled 'two_link'"):
        cmp.compare(tmp_path / "c", arms=["two_link", str(tmp_path / "sub" / "two_link.toml")], cases=["nominal"])
    tune_folder = root / "two_link" / "anfnfsmc-torque-on-s"
    for wrong in (tune_folder, tune_folder / "best.toml"):
        with pytest.raises(ParameterError, match=r"gains must be the folder holding ARM/LAW/ tunes"):
            cmp.tuned_gains(wrong, ["two_link"], cmp.GAINS)
    assert main(["compare", "--arms", "ur5", "--cases", "nominal", "--gains", str(tmp_path / "empty"),
                 "--no-progress", "--out", str(tmp_path / "c2")]) == 2  # fmt: skip


def test_a_case_may_not_override_the_tunes_own_settings(tmp_path, capsys):
    """Issue 38, 3 and 15: a case with dt, T, robot or [params] ran the tune at other settings than its
    report said (or dropped the table); now refused, naming the file, the case and the key; an empty cases
    file is refused rather than taken for the defaults."""
    with pytest.raises(ParameterError, match=r"case 'fine' must not set dt: a case changes the plant"):
        tn.tune("anfnfsmc", "two_link", tmp_path / "t", budget=1, custom_cases={"fine": {"dt": 0.01}},
                **{**TINY, "cases": ["fine"], "heldout": []})  # fmt: skip
    assert not (tmp_path / "t").exists()
    cases = tmp_path / "cases.toml"
    base = ["tune", "--arm", "two_link", "--controller", "anfnfsmc", "--budget", "1", "--no-progress"]
    for text, message in (
        ("[cases.long]\nT = 2.0\n", r"cases.long: T is the tune's own setting"),
        ('[heldout.other]\nrobot = "ur5"\n', r"heldout.other: robot is the tune's own setting"),
        ("[cases.gains]\nparams = { alpha1 = 2.0 }\n", r"cases.gains: params is the tune's own setting"),
        ("", r"cases.toml: holds no case"),
    ):
        cases.write_text(text)
        assert main([*base, "--cases-file", str(cases), "--out", str(tmp_path / "o")]) == 2
        import re

        assert re.search(message, capsys.readouterr().err), message
    assert not (tmp_path / "o").exists()


def test_a_seed_beyond_32_bits_is_refused_before_anything_is_written(tmp_path):
    """Issue 38, 10: 2**32 crashed in numpy after tune.json, study.journal and evals/ were written; 2**32 − 1
    crashed when CMA-ES started (seeded seed + 1), on every resume."""
    for seed in (2**32 - 1, 2**32, 10**30):
        with pytest.raises(ParameterError, match=r"^seed must be an integer in \[0, 4294967294\]"):
            tn.tune("anfnfsmc", "two_link", tmp_path / "t", budget=1, seed=seed, **TINY)
    assert not (tmp_path / "t").exists()
    r = tn.tune("anfnfsmc", "two_link", tmp_path / "ok", budget=2, seed=np.int64(2**32 - 2), startup=1, **TINY)
    assert r.trials == 2


def test_a_tune_folders_journal_survives_a_cut_and_refuses_garbage_or_a_foreign_study(tmp_path):
    """Issue 38, 9 and 16: a journal cut in its last record (a kill or a full disk mid-write) is repaired
    and the tune resumes; garbage, or another law's study with tune.json gone, is refused in one line; a
    garbage or list tune.json is called unreadable, not "of other settings"."""
    out = tmp_path / "t"
    tn.tune("anfnfsmc", "two_link", out, budget=2, **TINY)
    journal = out / "study.journal"
    journal.write_bytes(journal.read_bytes()[:-25])  # the last record cut short
    r = tn.tune("anfnfsmc", "two_link", out, budget=3, **TINY)
    assert r.trials == 3 and journal.read_bytes().endswith(b"\n")
    once = tn.tune("anfnfsmc", "two_link", tmp_path / "once", budget=3, **TINY)
    assert r.params == once.params
    other = tmp_path / "other"
    tn.tune("computed_torque", "two_link", other, budget=1, **TINY)
    (other / "tune.json").unlink()
    (other / "study.journal").write_bytes(journal.read_bytes())  # an ANFNFSMC study in a computed-torque folder
    with pytest.raises(
        ftsmc.FtsmcError, match=r"study.journal: holds a study of another search space \(parameter 'alpha1'"
    ):
        tn.tune("computed_torque", "two_link", other, budget=2, **TINY)
    (other / "tune.json").unlink()
    (other / "study.journal").write_bytes(b"\xff\xfe not a journal\n")
    with pytest.raises(ftsmc.FtsmcError, match=r"study.journal: record 1 is not an Optuna journal record"):
        tn.tune("computed_torque", "two_link", other, budget=2, **TINY)
    for text in ("[1, 2]", "{not json"):
        (other / "tune.json").write_text(text)
        with pytest.raises(ftsmc.FtsmcError, match=r"tune.json is unreadable \(not a JSON table"):
            tn.tune("computed_torque", "two_link", other, budget=2, **TINY)


def test_a_stale_journal_lock_is_cleared_and_a_live_tune_is_not_joined(tmp_path, monkeypatch):
    """Issue 38, 8: SIGKILL while Optuna writes its journal leaves study.journal.lock, a dangling link when
    --out is relative: every resume waited forever. A tune holds its folder (flock, dropped by the kernel
    when the process ends), so a lock found then is stale and removed; a folder a live tune holds is refused."""
    import fcntl

    monkeypatch.chdir(tmp_path)
    tn.tune("anfnfsmc", "two_link", "out/kil", budget=1, **TINY)
    os.symlink("out/kil/study.journal", tmp_path / "out" / "kil" / "study.journal.lock")  # dangling from there
    cmd = [sys.executable, "-m", "ftsmc.cli", "tune", "--arm", "two_link", "--controller", "anfnfsmc", "--budget",
           "2", "--T", "0.6", "--dt", "2e-3", "--validate-dt", "1e-3", "--cases", ";".join(CASES), "--heldout",
           HELD[0], "--out", "out/kil", "--no-progress", "--workers", "1"]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    assert not os.path.lexists(tmp_path / "out" / "kil" / "study.journal.lock")
    with open(tmp_path / "out" / "kil" / ".tune.lock", "a+") as fh:  # a live tune holds the folder
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        with pytest.raises(ftsmc.FtsmcError, match=r"another ftsmc tune is running in out/kil"):
            tn.tune("anfnfsmc", "two_link", "out/kil", budget=3, **TINY)


TUNED = Path(__file__).parent / "data" / "tuned"


@pytest.mark.parametrize(
    "arm, best",
    [
        ("panda", TUNED / "panda_anfnfsmc.toml"),
        (str(TUNED / "two_link_limited" / "two_link_limited.urdf"), TUNED / "two_link_limited" / "best.toml"),
    ],
    ids=["panda", "two_link"],
)
def test_tuned_gains_hold_every_limit_from_other_starts_and_plants(arm, best):
    """Issue 36, done when: a tuned best.toml run with the plant's rotor inertia ×0.5 and ×2, and from a start
    0.3 rad off, stays within every limit (the two-link arm and the Panda). Each best.toml is `ftsmc tune --arm
    ARM --controller anfnfsmc --budget 300` (seed 0, 2026-12-22): the Panda as named, the paper's two-link arm
    (J = 5 kg·m² rotor inertia) with motors' limits in place of its URDF's 1e6 placeholders (400 and 250 N·m,
    1.5 rad/s: two_link_limited.urdf). Each run, at compare's step, keeps the arm's effort, velocity and
    position limits over the whole run and tracks."""
    kind, params = load_params_file(best)
    cases = ["rotor inertia × 0.5", "rotor inertia × 2", "start 0.3 rad above", "start 0.3 rad below"]
    scns = cmp.scenarios([arm], cases, {"tuned": (kind, params)}, T=3.0, dt=5e-4)
    for s in scns:
        res = s.run()
        broken = [w["message"] for w in res.warnings if w["kind"] in cmp.LIMIT_WARNINGS]
        assert not broken, (s.name, broken)
        late = res.e[res.t >= 1.5]
        assert np.sqrt(np.mean(late**2)) < 5e-3, s.name
        lim = res.meta["limits"]
        assert np.max(np.abs(res.dq) / np.array(lim["velocity"])) < 1.0
        assert np.max(np.abs(res.tau) / np.array(lim["effort"])) < 1.0


def test_a_tune_with_no_feasible_candidate_says_so_and_what_binds(tmp_path, capsys):
    """Issue 36, done when: a tune on an arm whose limits no candidate keeps (the Gen3's velocity limits) says
    plainly that no candidate did and which limit binds."""
    lines = [
        "nominal: joint_7 beyond the velocity limit (2.06× it; last at t = 0.003 s)",
        "paper's d(t): joint_7 beyond the velocity limit (7.8× it; last at t = 0.2 s)",
        "paper's d(t): joint_2 at or beyond the effort limit (|τ|/limit = 1; last at t = 0.1 s)",
        "noise: chatters, torque variation 5 N·m/s > 3 × the starting gains' 1",
    ]
    assert tn.binding(lines) == "velocity limit (2 cases), effort limit (1 case), chattering (1 case)"
    cases = tmp_path / "cases.toml"
    cases.write_text("[cases.weak]\ntorque_limit = 0.01\n")  # far below what the arm needs: every run clips
    args = ["tune", "--arm", "two_link", "--controller", "anfnfsmc", "--budget", "3", "--T", "0.4", "--dt", "2e-3",
            "--validate-dt", "2e-3", "--cases-file", str(cases), "--heldout", "none", "--out", str(tmp_path / "t"),
            "--no-progress"]  # fmt: skip
    assert main(args) == 1
    err = capsys.readouterr().err
    assert "ftsmc: warning: none of the 3 candidates kept every constraint on the search cases; binding: effort " in err
    assert "binding: effort limit (1 case); best.toml holds the closest anyway: weak: " in err


def test_the_report_says_how_sensitive_the_gains_are_to_the_model(tmp_path):
    """Issue 36: a law tuned where the plant's rotor inertia is unknown should say how sensitive it is: report.md
    holds a table of the cases whose plant is not the law's model, each against the nominal case."""
    r = tn.tune(
        "anfnfsmc",
        "two_link",
        tmp_path / "t",
        budget=2,
        startup=1,
        **{**TINY, "cases": ["nominal", "mass +15 %, 1 kg payload"], "heldout": ["friction × 2, 1 kg payload"]},
    )
    assert r.model_cases == ["mass +15 %, 1 kg payload", "friction × 2, 1 kg payload"]
    text = (tmp_path / "t" / "report.md").read_text()
    assert "Sensitivity to the model" in text
    rows = dict(zip(r.cases + r.heldout, r.rows["best"]))
    heavy = rows["mass +15 %, 1 kg payload"]["rms_error_late"]
    ratio = heavy / rows["nominal"]["rms_error_late"]
    assert f"| mass +15 %, 1 kg payload | search | {heavy:.3g} | {ratio:.3g} |" in text
    assert "| friction × 2, 1 kg payload | held out |" in text


def test_a_model_case_the_arm_cannot_have_is_left_out_and_said(tmp_path):
    """A case scaling what the description leaves at zero runs the nominal plant: on the UR5 (no rotor inertia,
    no damping) "rotor inertia × 2" was its nominal case again, tuned and reported as a robustness it never
    tested. The tune leaves such cases out and the report says which and why."""
    every = list(cmp.ROBUSTNESS_CASES + cmp.HELDOUT_ROBUSTNESS_CASES)
    assert cmp.nominal_plant_cases("ur5", every) == {
        "rotor inertia × 0.5": "the arm's description has no rotor inertia to scale",
        "rotor inertia × 2": "the arm's description has no rotor inertia to scale",
        "damping × 2": "the arm's description has no damping to scale",
        "rotor inertia × 0.3, damping × 0.5": "the arm's description has no rotor inertia or damping to scale",
    }
    assert cmp.nominal_plant_cases("panda", every) == {}  # its motors file and URDF damping
    # the paper's arm has rotor inertia (J = 5 kg·m²) but no damping; a case of one's own counts too
    custom = {"damping × 3": {"damping_scale": 3.0}, "heavier": {"payload": 1.0, "damping_scale": 2.0}}
    r = tn.tune(
        "anfnfsmc",
        "two_link",
        tmp_path / "t",
        budget=2,
        startup=1,
        custom_cases=custom,
        **{**TINY, "cases": ["nominal", "damping × 2", "rotor inertia × 2"], "heldout": ["damping × 3", "heavier"]},
    )
    assert (r.cases, r.heldout) == (["nominal", "rotor inertia × 2"], ["heavier"])
    assert r.settings["left_out"] == {
        "damping × 2": "the arm's description has no damping to scale",
        "damping × 3": "the arm's description has no damping to scale",
    }
    text = (tmp_path / "t" / "report.md").read_text()
    assert (
        "Left out, as they would run the nominal plant: damping × 2 (the arm's description has no damping to scale); "
        "damping × 3 (the arm's description has no damping to scale)." in text
    )
    with pytest.raises(ftsmc.ParameterError, match=r"cases must name at least one case that is not the arm's nominal"):
        tn.tune("anfnfsmc", "two_link", tmp_path / "u", budget=2, **{**TINY, "cases": ["damping × 2"], "heldout": []})


def test_a_tune_with_a_startup_allowance_writes_its_own_block(tmp_path, capsys):
    """`--readme` with `--allow-startup S` fills the page's tune-ARM-allow-startup-S block, leaving the
    whole-run tune's tune-ARM block as it was: the two are verdicts of different judges."""
    page = tmp_path / "page.md"
    page.write_text(
        "<!-- tune-two_link:begin -->\nkept\n<!-- tune-two_link:end -->\n"
        "<!-- tune-two_link-allow-startup-0.1:begin -->\nSTALE-BLOCK\n<!-- tune-two_link-allow-startup-0.1:end -->\n"
    )
    args = ["tune", "--arm", "two_link", "--controller", "anfnfsmc", "--budget", "2", "--T", "0.6", "--dt", "2e-3",
            "--validate-dt", "1e-3", "--cases", "nominal", "--heldout", "none", "--allow-startup", "0.1",
            "--out", str(tmp_path / "t"), "--no-progress", "--readme", str(page)]  # fmt: skip
    assert main(args) == 0
    text = page.read_text()
    assert "<!-- tune-two_link:begin -->\nkept\n<!-- tune-two_link:end -->" in text
    block = text.split("<!-- tune-two_link-allow-startup-0.1:begin -->")[1].split("allow-startup-0.1:end")[0]
    assert "STALE-BLOCK" not in block and "--allow-startup 0.1" in block and "| nominal | search |" in block
    said = "Start-up allowance (--allow-startup 0.1): the effort limit reached in a case's first 0.1 s does not"
    assert said in block and said in (tmp_path / "t" / "best.toml").read_text()  # the gains say what judged them
    page.write_text("<!-- tune-two_link:begin -->\n<!-- tune-two_link:end -->\n")
    capsys.readouterr()
    assert main(args) != 0  # checked before anything runs
    assert "has no '<!-- tune-two_link-allow-startup-0.1:begin -->'" in capsys.readouterr().err


def test_a_tune_broken_only_by_clipping_at_the_start_is_told_of_the_allowance(tmp_path, capsys):
    """Where every breach is the effort limit within the first tenth of the run, the infeasible tune names the
    start-up allowance that would accept it (it judges the velocity and position limits regardless); given
    that allowance, the same tune is feasible. A breach of any other kind gets no such note."""
    sat = dict(effort_ratio=1.0, effort_until=0.2, warnings="torque_saturated:j1")
    assert tn.judge([row(1e-4, **sat)], [row(1e-3)]).effort_only_until == pytest.approx(0.2)
    fast = dict(velocity_ratio=1.5, velocity_until=0.1, warnings="velocity_limit:j2")
    both = {**sat, "velocity_ratio": fast["velocity_ratio"], "velocity_until": fast["velocity_until"]}
    assert tn.judge([row(1e-4, **both)], [row(1e-3)]).effort_only_until is None
    assert tn.judge([row(1e-4)], [row(1e-3)]).effort_only_until is None  # feasible: nothing to allow
    cases = tmp_path / "cases.toml"
    cases.write_text("[cases.weak]\ntorque_limit = 140.0\nq0 = [-0.3, -0.3]\n")  # clips reaching the reference
    args = ["tune", "--arm", "two_link", "--controller", "anfnfsmc", "--budget", "1", "--T", "4", "--dt", "2e-3",
            "--validate-dt", "2e-3", "--cases-file", str(cases), "--heldout", "none", "--no-progress",
            "--no-reach"]  # fmt: skip  # the start steps: the transient the allowance is for
    assert main([*args, "--out", str(tmp_path / "a")]) == 1
    err = capsys.readouterr().err
    assert "binding: effort limit (1 case)" in err
    assert (
        "ftsmc: note: every breach is the effort limit, the last at t = 0.332 s: a start-up transient. "
        "--allow-startup 0.34 allows the drive to clip there" in err
    )
    assert main([*args, "--out", str(tmp_path / "b"), "--allow-startup", "0.34"]) == 0
