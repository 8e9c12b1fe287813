import csv
import json
import math

import pytest

import ftsmc.paper as P
from ftsmc import UnknownNameError
from ftsmc.scenarios import Scenario


def test_experiments_are_the_papers():
    ex = P.experiments()
    assert list(ex) == ["5.1", "5.2", "5.3", "5.4"]
    assert {k: s.q0 for k, s in ex["5.1"].items()} == {"I1": (1, 1), "I2": (2.5, -0.5), "I3": (6, 5), "I4": (-2, 3)}
    assert [s.reference["k"] for s in ex["5.2"].values()] == [1.25, 2, 3, 5]
    assert all(s.q0 == (1.5, 1.0) for s in ex["5.2"].values())
    assert ex["5.3"]["P2"].params == {"r1": 2.5, "phi1": 0.55, "r2": 3.0, "phi2": 0.55}
    assert ex["5.3"]["P3"].params == {"alpha1": 2.0, "c1": 2.0} and ex["5.3"]["P4"].params == {"alpha2": 8.0, "c2": 8.0}
    assert [s.controller for s in ex["5.4"].values()] == ["controller1", "controller2", "controller3", "anfnfsmc"]
    for sec in ex.values():
        for s in sec.values():
            assert s.robot == "two_link" and s.disturbance == {"kind": "paper"} and s.T == 6.0 and s.dt == 1e-4


def test_theorem_bounds_of_parameter_sets():
    b = {k: P.theorem_bounds(p) for k, p in P.PARAMETER_SETS.items()}
    assert b["P3"]["thm2_sliding"] < b["P1"]["thm2_sliding"]
    assert b["P4"]["thm2_reaching"] < min(b[k]["thm2_reaching"] for k in ("P1", "P2", "P3"))
    assert b["P1"]["thm2_total"] == pytest.approx(b["P1"]["thm2_reaching"] + b["P1"]["thm2_sliding"])


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    rep = P.reproduce(out, dt=5e-4, T=0.4, workers=1, progress=False)
    return out, rep


def test_short_reproduction_writes_everything(short_run):
    out, rep = short_run
    for n in range(1, 14):
        f = out / f"fig{n:02d}.png"
        assert f.is_file() and f.stat().st_size > 10_000, f
    with open(out / "table1.csv") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["controller", "joint", "iae", "itae", "paper_iae", "paper_itae"]
    assert {(r[0], r[1]) for r in rows[1:]} == {(c, j) for c in P.COMPARISON for j in "12"}
    claims = json.loads((out / "claims.json").read_text())
    assert len(claims) == len(rep.claims) >= 12
    assert all(set(c) >= {"id", "claim", "passed", "measured"} and isinstance(c["passed"], bool) for c in claims)
    assert [c["id"] for c in claims] == [c.id for c in rep.claims] and len({c["id"] for c in claims}) == len(claims)
    assert "claims of Section 5 passed" in (out / "claims.md").read_text()
    assert "Δ" in (out / "table1.md").read_text()
    assert (out / "bounds.csv").read_text().startswith("set,measured_reaching_s")
    assert len(list((out / "runs").glob("*.npz"))) == 16
    assert not list(out.rglob("*.tmp"))


def test_short_reproduction_measures_from_runs(short_run):
    out, rep = short_run
    oc = rep.outcomes["5.4"]["proposed"]
    # IAE over [0, 0.4] s from the run itself: |e| starts near |e(0)| = [1.45, 1.25]
    assert 0.4 * 1.0 < oc.metrics["iae"][0] < 0.4 * 1.46
    # 6 s claims cannot hold on a 0.4 s horizon: the checks fail rather than pass by default
    assert not rep.claim("5.1.errors_within_2s").passed
    with pytest.raises(KeyError, match="no claim 'nope'; claims: fig1.nfnfsm_fastest, 5.1.errors_within_2s"):
        rep.claim("nope")


def _fake(section, case, settle, reach, iae=(1.0, 1.0), itae=(1.0, 1.0), steady=(1e-3, 1e-3)):
    m = {"total_settling_time": settle, "total_reaching_time": reach, "iae": list(iae), "itae": list(itae)}
    return P.CaseOutcome(
        section,
        case,
        Scenario(),
        metrics=m,
        fine={"settling_time": [settle], "reaching_time": [reach]},
        steady_max_error=list(steady),
    )


def _claims(outcomes, tmp_path):
    rep = P.PaperReport(out=tmp_path, outcomes=outcomes)
    P.evaluate(rep, list(outcomes))
    return {c.id: c.passed for c in rep.claims}


def test_claim_logic_5_3(tmp_path):
    good = {
        "5.3": {
            "P1": _fake("5.3", "P1", 1.5, 0.4),
            "P2": _fake("5.3", "P2", 1.4, 0.4),
            "P3": _fake("5.3", "P3", 0.9, 0.6),
            "P4": _fake("5.3", "P4", 1.3, 0.2),
        }
    }
    c = _claims(good, tmp_path)
    assert c["5.3.p3_fastest_convergence"]
    assert c["5.3.p4_fastest_reaching"]
    bad = {"5.3": {**good["5.3"], "P2": _fake("5.3", "P2", 0.8, 0.1)}}
    c = _claims(bad, tmp_path)
    assert not c["5.3.p3_fastest_convergence"]
    assert not c["5.3.p4_fastest_reaching"]
    # a run that did not converge (nan) never satisfies a bound
    nan = {"5.3": {**good["5.3"], "P1": _fake("5.3", "P1", math.nan, 0.4)}}
    c = _claims(nan, tmp_path)
    assert not c["5.3.within_theorem2"]


def test_claim_logic_5_1_and_5_4(tmp_path):
    ok = {"5.1": {k: _fake("5.1", k, 1.9, 0.9) for k in P.INITIAL_STATES}}
    c = _claims(ok, tmp_path)
    assert c["5.1.errors_within_2s"]
    assert c["5.1.sliding_within_1s"]
    late = {"5.1": {**ok["5.1"], "I3": _fake("5.1", "I3", 2.01, 1.01)}}
    c = _claims(late, tmp_path)
    assert not c["5.1.errors_within_2s"]
    assert not c["5.1.sliding_within_1s"]
    t1 = P.TABLE1
    runs = {
        k: _fake("5.4", k, 2.0, 0.5, iae=(t1[(k, 1)][0], t1[(k, 2)][0]), itae=(t1[(k, 1)][1], t1[(k, 2)][1]))
        for k in P.COMPARISON
    }
    c = _claims({"5.4": runs}, tmp_path)
    assert c["5.4.table1_smallest"]
    assert c["5.4.table1_within_10pct"]
    runs["proposed"] = _fake("5.4", "proposed", 1.0, 0.5, iae=(0.6842 * 1.11, 0.6009), itae=(0.2555, 0.2208))
    c = _claims({"5.4": runs}, tmp_path)
    assert not c["5.4.table1_within_10pct"]


def test_bad_section_and_dt(tmp_path):
    with pytest.raises(UnknownNameError, match="unknown section '5.9'; choose one of: fig1, 5.1, 5.2, 5.3, 5.4"):
        P.reproduce(tmp_path, only="5.9")
    with pytest.raises(ValueError, match=r"dt must lie in \(0, 0.01\] \[s\]; got 0.5"):
        P.reproduce(tmp_path, dt=0.5)


def test_readme_section_is_regenerated(short_run, tmp_path):
    out, rep = short_run
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- paper:begin -->\nold\n<!-- paper:end -->\noutro\n")
    P.update_readme(readme, rep, "paper/fig12.png")
    text = readme.read_text()
    assert text.startswith("intro\n<!-- paper:begin -->\nReproduced by `ftsmc paper`") and text.endswith("outro\n")
    assert "| Proposed controller | 1 |" in text and "old" not in text
