"""Hostile inputs: what a user is handed (a run file, a label, a scenario name) stays data."""

import json
import os
import re

import numpy as np
import pytest
from browser import Browser, chromium_path

import ftsmc
from ftsmc.viz import meshcat as mc

needs_browser = pytest.mark.skipif(
    chromium_path() is None and not os.environ.get("CI"),
    reason="chromium not installed (CI installs it and never skips)",
)

EVIL = "a</script><script>window.PWNED=1</script><!--\u2028&amp;"


@pytest.fixture(scope="module")
def two_runs(plant, nominal):
    """Two short runs of the paper's arm, the second with a hostile scenario name in its meta (as
    a ``.npz`` someone sent would hold)."""
    runs = []
    for rate in (1.0, 5.0):
        r = ftsmc.simulate(
            plant, ftsmc.ANFNFSMC(nominal, adaptation_rate=rate), ftsmc.PaperExponential(), [2.0, 0.5], T=0.5, dt=1e-3
        )
        runs.append(r)
    runs[1].meta["scenario"] = {"name": EVIL}
    return runs


def _scripts(page: str) -> list[str]:
    return re.findall(r"<script>(.*?)</script>", page, flags=re.S)


def test_hostile_labels_and_names_stay_inside_their_script_strings(two_runs):
    page = mc.recording_html(two_runs, labels=[EVIL, "b"], title=EVIL)
    assert "window.PWNED=1</script>" not in page and "<script>window.PWNED" not in page
    # every script element is one of ours: the label did not open one
    assert len(_scripts(page)) == len(_scripts(mc.recording_html(two_runs, labels=["a", "b"])))
    page2 = mc.recording_html(two_runs)  # the stored scenario name is the second run's default label
    assert "<script>window.PWNED" not in page2
    # the legend's JSON decodes to the exact label
    legend = re.search(r"api\.legend = (\[.*?\]);\n", page).group(1)
    assert json.loads(legend)[0]["text"] == EVIL


@needs_browser
def test_hostile_recording_runs_no_script_in_a_real_browser(two_runs, tmp_path):
    path = mc.record(two_runs, tmp_path / "rec.html", labels=[EVIL, "b"], title=EVIL)
    with Browser(path.as_uri()) as b:
        b.wait_for("window.ftsmc && window.ftsmc.ready === true")
        assert b.eval("typeof window.PWNED") == "undefined"
        assert "PWNED" in b.eval("document.title")
        assert EVIL.replace("\u2028", "") in b.eval(
            "document.getElementById('ftsmc-legend').textContent.replace(/\\u2028/g, '')"
        )
        assert b.eval("window.ftsmc.legend[0].text") == EVIL
        assert b.eval("window.ftsmc.runs") == 2


def test_a_compiled_laws_nan_is_named_like_a_python_laws_not_blamed_on_dt(plant, nominal):
    from dataclasses import dataclass

    from ftsmc.controllers import CONTROLLERS, Controller, Params, gain
    from ftsmc.controllers._jit import JIT, njit

    @dataclass(frozen=True)
    class _NP(Params):
        kp: float = gain(10.0)

    @njit(**JIT)
    def _nan_later(t, y, r, p, m, out):
        n = r.shape[1]
        for i in range(n):
            out[i] = -p[0] * (y[i] - r[0, i])
            out[n + i] = y[i] - r[0, i]
        if t > 0.02:
            out[1] = np.nan

    class NanLater(Controller):
        kind = "test_nan_later"
        Params = _NP
        kernel = _nan_later

    try:
        with pytest.raises(ftsmc.SimulationDivergedError) as err:
            ftsmc.simulate(plant, NanLater(nominal), ftsmc.PaperExponential(), [2.0, 0.5], T=0.1, dt=1e-3)
        msg = str(err.value)
        assert "the law 'test_nan_later' returned τ of " in msg and "= nan at t = 0.02" in msg
        assert "smaller dt" not in msg and "overflow" not in msg
    finally:
        CONTROLLERS.pop("test_nan_later")


def test_a_frame_name_shared_by_a_fixed_joint_and_its_link_resolves_to_the_link(tmp_path):
    """ROS files often name a fixed joint and its child link alike (Sawyer's right_hand): the name
    is resolved once, at load, by frame type, and a payload there works from the CLI too."""
    from pathlib import Path

    from ftsmc.cli import main

    src = (Path(ftsmc.robots.__file__).resolve().parents[3] / "robots" / "two_link" / "two_link.urdf").read_text()
    urdf = (
        src.replace('<joint name="tip_joint" type="fixed">', '<joint name="hand" type="fixed">')
        .replace('<link name="tip"/>', '<link name="hand"/>')
        .replace('link="tip"', 'link="hand"')
    )
    (tmp_path / "arm.urdf").write_text(urdf)
    robot = ftsmc.load_robot(tmp_path / "arm.urdf", end_effector="hand")
    f = robot.model.frames[robot.end_effector_id]
    assert f.name == "hand" and str(f.type).endswith("BODY")
    heavy = robot.perturbed(payload=2.0)
    assert heavy.model.inertias[2].mass == pytest.approx(robot.model.inertias[2].mass + 2.0)
    (tmp_path / "s.toml").write_text(
        'robot = "arm.urdf"\nee_frame = "hand"\npayload = 1.0\nT = 0.02\ndt = 0.001\ndisturbance = {kind = "none"}\n'
    )
    assert main(["simulate", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--no-progress"]) == 0


def _edit_meta(arrays, **entries):
    meta = json.loads(str(arrays["meta_json"]))
    meta.update(entries)
    arrays["meta_json"] = np.array(json.dumps(meta))


@pytest.mark.parametrize(
    "tamper, message",
    [
        (lambda a: a.update(t=a["t"][::-1].copy()), "the time axis t is not finite and strictly increasing"),
        (lambda a: a["t"].__setitem__(3, np.nan), "the time axis t is not finite and strictly increasing"),
        (lambda a: a.update(t=np.zeros(len(a["t"]))), "the time axis t is not finite and strictly increasing"),
        (lambda a: a.update(format_version=np.array(99)), "format_version 99; this ftsmc reads version 1"),
        (lambda a: a.update(meta_json=np.array("[1, 2]")), "meta_json is a list, not a table"),
        (lambda a: a.update(q=a["q"].astype(complex)), "array q holds complex128 values, not real numbers"),
        (
            lambda a: a.update(**{k: a[k][:0] for k in ("t", "q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc")}),
            r"expected \(N,\) with N >= 1 samples",
        ),
        (lambda a: a.update(tau=a["tau"][:, :1]), "array tau has 1 columns, q has 2"),
        # meta holding strings where the judgement reads numbers or names (issue 38, item 12: run_warnings on
        # such a run crashed deep in ftsmc.verdict)
        (lambda a: _edit_meta(a, dt="1e-3"), r"meta dt is '1e-3', expected a finite number \[s\]"),
        (lambda a: _edit_meta(a, log_every=0), "meta log_every is 0, expected an integer >= 1"),
        (
            lambda a: _edit_meta(a, torque_limit=["50", "50"]),
            r"meta torque_limit is \['50', '50'\], expected none or 2",
        ),
        (lambda a: _edit_meta(a, joint_names=["j1"]), r"meta joint_names is \['j1'\], expected 2 names"),
        (lambda a: _edit_meta(a, limits={"velocity": [1.0, "x"]}), "meta limits.velocity is"),
        (lambda a: _edit_meta(a, controller="anfnfsmc"), "meta controller is 'anfnfsmc', expected a table"),
    ],
)
def test_result_load_validates_what_it_reads(two_runs, tmp_path, tamper, message):
    good = two_runs[0].save(tmp_path / "good.npz")
    with np.load(good) as z:
        arrays = {k: z[k] for k in z.files}
    tamper(arrays)
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(ftsmc.ResultFileError, match=message):
        ftsmc.Result.load(tmp_path / "bad.npz")


def test_metrics_window_is_checked(two_runs):
    r = two_runs[0]
    for bad in (float("nan"), -1.0, 0.0, "1"):
        with pytest.raises(ftsmc.ParameterError, match=r"t_end must be a time after the run's start t0 = 0 s"):
            r.metrics(t_end=bad)
    assert r.metrics(t_end=0.25).iae != r.metrics().iae


def test_simulate_keeps_a_files_mode_and_removes_a_killed_runs_staging(tmp_path):
    import os
    import stat

    from ftsmc.cli import main

    out = tmp_path / "run"
    args = ["simulate", "--T", "0.02", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    os.chmod(out / "run.npz", 0o600)
    os.chmod(out / "metrics.json", 0o600)
    (out / ".ftsmc-staging-999999999-dead").mkdir()  # what a SIGKILL of pid 999999999 left
    (out / ".ftsmc-staging-999999999-dead" / "run.npz").write_bytes(b"partial")
    mine = out / f".ftsmc-staging-{os.getpid()}-live"  # a live process's: not touched
    mine.mkdir()
    assert main(args) == 0
    assert stat.S_IMODE((out / "run.npz").stat().st_mode) == 0o600
    assert stat.S_IMODE((out / "metrics.json").stat().st_mode) == 0o600
    assert not (out / ".ftsmc-staging-999999999-dead").exists() and mine.is_dir()


@pytest.mark.parametrize(
    "out, message",
    [
        (lambda n: np.full(n, 1 + 2j), r"returned tau as complex numbers \[\(1\+2j\), \(1\+2j\)\] at t = 0 s"),
        (lambda n: None, r"returned None for tau at t = 0 s; expected an array of 2 real numbers"),
        (lambda n: [10**400] * n, r"returned tau as list \[1000.* … at t = 0 s; expected an array of 2 real numbers"),
    ],
)
def test_a_python_laws_wrong_output_is_named(plant, out, message):
    with pytest.raises(ftsmc.errors.OutputError, match=message):
        ftsmc.simulate(plant, lambda t, q, dq, ref: out(2), ftsmc.PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-3)


def test_a_boolean_gain_is_refused_even_after_the_same_number_was_accepted():
    ftsmc.Scenario(params={"alpha1": 1})
    with pytest.raises(ftsmc.ScenarioError, match=r"params.alpha1: alpha1 must be a real number; got bool True"):
        ftsmc.Scenario(params={"alpha1": True})


def test_a_plugin_cannot_exit_the_interpreter_or_shadow_an_installed_module(tmp_path, capsys):
    import sys

    from ftsmc.cli import main
    from ftsmc.controllers import PluginError, load_plugin

    (tmp_path / "quitter.py").write_text("import sys\nsys.exit(0)\n")
    with pytest.raises(PluginError, match=r"tried to exit the interpreter while it was imported \(SystemExit\(0\)\)"):
        load_plugin(str(tmp_path / "quitter.py"))
    assert main(["simulate", "--plugin", str(tmp_path / "quitter.py"), "--out", str(tmp_path / "o")]) == 2
    assert "tried to exit the interpreter" in capsys.readouterr().err and not (tmp_path / "o").exists()
    (tmp_path / "tqdm.py").write_text("X = 1\n")
    mod = load_plugin(str(tmp_path / "tqdm.py"))
    assert mod.X == 1 and mod.__name__ != "tqdm"
    import tqdm

    assert hasattr(tqdm, "tqdm") and sys.modules["tqdm"] is not mod


def test_the_package_crawl_is_cycle_safe_and_bounded(tmp_path, monkeypatch):
    import time

    from ftsmc.robots import MAX_CRAWL, find_package

    loop = tmp_path / "ws"
    loop.mkdir()
    for i in range(10):  # 10 links back to the folder: 10^6 paths within depth 6, 1 folder
        (loop / f"l{i}").symlink_to(loop)
    (loop / "l0" / "pkgdir").mkdir()
    (loop / "pkgdir" / "package.xml").write_text("<package><name>mypkg</name></package>")
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(loop))
    t0 = time.monotonic()
    found, _ = find_package("mypkg")
    assert found is not None and found.resolve() == (loop / "pkgdir").resolve()
    assert find_package("nothere")[0] is None and time.monotonic() - t0 < 5
    assert MAX_CRAWL <= 5000


def test_a_recordings_frames_are_sized_before_any_work(two_runs):
    import dataclasses

    r = two_runs[0]
    long = dataclasses.replace(r, t=r.t * 2e7)  # a tampered time axis spanning 1e7 s
    with pytest.raises(
        ftsmc.ParameterError,
        match=r"fps must give at most 18,000 frames over the 1e\+07 s replayed \(it would take 300,000,000\): a "
        r"recording holds at most 18,000 s at 1 frame per second: replay a part of it \(span=\(start, end\)",
    ):
        mc.recording_html(long)
    # a part of it records; a still of one instant needs only the second around it
    assert "ftsmc" in mc.recording_html(long, fps=10, span=(1e6, 1e6 + 60))
    assert mc.still_span([long], 5e6, 30.0) == (5e6 - 0.5, 5e6 + 0.5)
    assert mc.still_span([r], 1.0, 30.0) is None  # a short run: the whole of it


def _contract_case(case):
    """A plug-in law class broken in one way (the issue's 11 cases, by kind)."""
    from dataclasses import dataclass

    from ftsmc.controllers import Controller, Params, gain, param
    from ftsmc.controllers._jit import JIT, njit

    @njit(**JIT)
    def k6(t, y, r, p, m, out):
        out[0] = 0.0

    @njit(**JIT)
    def k5(t, y, r, p, out):
        out[0] = 0.0

    fields = {"kp": gain(1.0)}
    if case == "bare field":
        fields = {"kp": 1.0}
    if case == "range names a missing field":
        fields = {"kp": param(2.0, "nothere", 10.0)}
    ns = {"__annotations__": {k: float for k in fields}, **fields}
    if case == "check raises ValueError":

        def check(self):
            raise ValueError("no")

        ns["check"] = check
    P = dataclass(frozen=True)(type("P", (Params,), ns))
    body = {"kind": f"test_contract_{abs(hash(case))}", "Params": P, "kernel": k5 if case == "arity" else k6}
    if case.startswith("n_states"):
        body["n_states"] = {"n_states -1": -1, "n_states 1.5": 1.5, "n_states '2'": "2"}[case]
    return type("Broken", (Controller,), body)


@pytest.mark.parametrize(
    "case, message",
    [
        ("bare field", r"Params: .*kp: declare it with ftsmc.controllers.param"),
        ("range names a missing field", r"Params.kp: its range names 'nothere', which is not a field"),
        ("check raises ValueError", r"Params: constructing it with its defaults raised ValueError: no"),
        ("n_states -1", r"n_states must be an integer >= 0 \(or a property\); got -1"),
        ("n_states 1.5", r"n_states must be an integer >= 0 \(or a property\); got 1.5"),
        ("n_states '2'", r"n_states must be an integer >= 0 \(or a property\); got '2'"),
        ("arity", r"kernel takes 5 arguments; a kernel is kernel\(t, y, r, p, m, out\)"),
    ],
)
def test_the_plugin_contract_is_checked_when_the_class_is_defined(case, message):
    from ftsmc.controllers import CONTROLLERS

    before = set(CONTROLLERS)
    with pytest.raises(TypeError, match=message):
        _contract_case(case)
    assert set(CONTROLLERS) == before  # nothing half-registered


@pytest.mark.parametrize(
    "command",
    [
        ["bench", "--quick"],
        ["paper"],
        ["compare", "--quick"],
        ["tune", "--arm", "two_link", "--controller", "anfnfsmc"],
    ],
)
def test_readme_markers_in_reverse_are_refused_before_anything_runs(tmp_path, capsys, command):
    import time

    from ftsmc.cli import main

    marker = {"bench": "bench", "paper": "paper", "compare": "compare", "tune": "tune-two_link"}[command[0]]
    readme = tmp_path / "README.md"
    readme.write_text(f"x\n<!-- {marker}:end -->\nold\n<!-- {marker}:begin -->\n")
    t0 = time.monotonic()
    assert (
        main(
            [*command, "--readme", str(readme), "--out", str(tmp_path / "o")]
            if command[0] != "bench"
            else [*command, "--readme", str(readme)]
        )
        == 2
    )
    assert time.monotonic() - t0 < 5 and not (tmp_path / "o").exists()
    assert f"has '<!-- {marker}:end -->' before '<!-- {marker}:begin -->'" in capsys.readouterr().err


def test_a_resume_log_line_of_the_wrong_type_is_redone_not_fatal(tmp_path):
    import json as _json

    from ftsmc.sweep import Grid, sweep

    grid = Grid(ftsmc.Scenario(T=0.02, dt=1e-3), {"seed": [0, 1, 2]})
    first = sweep(grid, tmp_path, workers=1, progress=False)
    log = tmp_path / "results.jsonl"
    lines = log.read_text().splitlines()
    rec = _json.loads(lines[2])
    rec["iae"] = "x"
    lines[2] = _json.dumps(rec)
    log.write_text("\n".join(lines) + "\n")
    again = sweep(grid, tmp_path, workers=1, progress=False)  # no ArrowInvalid: that run is run again
    assert [r["iae"] for r in again.rows] == [r["iae"] for r in first.rows]


def test_a_scheduler_file_that_is_not_json_is_a_one_line_error(tmp_path, capsys):
    from ftsmc.cli import main

    f = tmp_path / "sched.json"
    f.write_text("{not json")
    sw = tmp_path / "sw.toml"
    sw.write_text("[base]\nT = 0.02\ndt = 0.001\n[grid]\nseed = [0, 1]\n")
    assert main(["sweep", str(sw), "--scheduler-file", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "is not a Dask scheduler file (JSON)" in capsys.readouterr().err
    f.write_text("[1, 2]")
    assert main(["sweep", str(sw), "--scheduler-file", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "names no scheduler address" in capsys.readouterr().err


def _two_link_urdf() -> str:
    from pathlib import Path

    return (Path(ftsmc.robots.__file__).resolve().parents[3] / "robots" / "two_link" / "two_link.urdf").read_text()


_DUMMY = (
    '<joint name="{n}_joint" type="fixed"><parent link="{p}"/><child link="{n}"/>'
    '<origin xyz="0.1 0 0" rpy="0 0 0.3"/></joint>'
    '<link name="{n}"><inertial><mass value="1e-8"/><origin xyz="0 0 0"/>'
    '<inertia ixx="1e-8" iyy="1e-8" izz="1e-8" ixy="1e-8" ixz="1e-8" iyz="1e-8"/></inertial></link>'
)


def test_placeholder_links_fixed_to_a_moving_link_are_merged_before_they_are_judged(tmp_path):
    """Sawyer's dummy links (1e-8 kg, all six inertia entries 1e-8: no rigid body has them) are
    harmless once merged into their parent body, as Pinocchio merges them: the file loads."""
    import re

    real = '<inertia ixx="0.01" iyy="0.012" izz="0.008" ixy="0" ixz="0" iyz="0"/>'  # links of a real arm
    urdf = re.sub(r"<inertia [^>]*/>", real, _two_link_urdf())
    urdf = urdf.replace(
        "</robot>", _DUMMY.format(n="right_hand", p="link2") + _DUMMY.format(n="right_l1_2", p="link1") + "</robot>"
    )
    (tmp_path / "arm.urdf").write_text(urdf)
    robot = ftsmc.load_robot(tmp_path / "arm.urdf")
    assert robot.nv == 2


def test_every_body_no_rigid_body_can_be_is_reported_at_once(tmp_path):
    bad = '<inertia ixx="1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/>'  # 1 > 0.1 + 0.1
    src = _two_link_urdf()
    import re

    urdf = re.sub(r"<inertia [^>]*/>", bad, src)
    (tmp_path / "arm.urdf").write_text(urdf)
    with pytest.raises(ftsmc.RobotLoadError, match=r"2 bodies no rigid body can be: link 'link1' .*; link 'link2'"):
        ftsmc.load_robot(tmp_path / "arm.urdf")


@pytest.mark.parametrize("origin", ['xyz="nan 0 0"', 'xyz="0 0"', 'rpy="a b c"'])
def test_an_unparsable_inertial_origin_is_refused_not_dropped(tmp_path, origin):
    """urdfdom drops the whole <inertial> when it cannot parse its origin: the link would load
    massless and the run go on."""
    import re

    src = _two_link_urdf()
    urdf = re.sub(r"(<inertial>\s*)(<origin [^>]*/>)?", lambda m: m.group(1) + f"<origin {origin}/>", src, count=1)
    (tmp_path / "arm.urdf").write_text(urdf)
    with pytest.raises(ftsmc.RobotLoadError, match=r"link '.*' <inertial> has origin (xyz|rpy)"):
        ftsmc.load_robot(tmp_path / "arm.urdf")


def test_an_interrupted_paper_leaves_the_old_outputs_whole(tmp_path, monkeypatch):
    from ftsmc.paper import run as paper_run

    out = tmp_path / "paper"
    paper_run.reproduce(out, only="5.1", T=0.3, dt=1e-3, workers=1, progress=False)
    before = {p.name: p.read_bytes() for p in (out / "runs").iterdir()}
    summary = (out / "summary.json").read_text()

    def interrupted(report):
        raise KeyboardInterrupt

    monkeypatch.setattr(paper_run, "write_tables", interrupted)  # Ctrl-C while the new set is written
    with pytest.raises(KeyboardInterrupt):
        paper_run.reproduce(out, only="5.1", T=0.3, dt=5e-4, workers=1, progress=False)
    assert {p.name: p.read_bytes() for p in (out / "runs").iterdir()} == before
    assert (out / "summary.json").read_text() == summary
    assert not list(out.glob(".ftsmc-staging-*"))


def test_unclear_inputs_get_clear_errors(tmp_path, capsys):
    import re

    from ftsmc.cli import main

    with pytest.raises(ftsmc.ParameterError, match=r"value must hold one value per joint \(at least one\)"):
        ftsmc.Constant(value=[])
    assert main(["compare", "--arms", "", "--out", str(tmp_path / "c")]) == 2
    assert "--arms must name at least one robot" in capsys.readouterr().err
    src = _two_link_urdf()
    heavy = re.sub(r'<mass value="[^"]*"/>', '<mass value="1e300"/>', src, count=1)
    (tmp_path / "heavy.urdf").write_text(heavy)
    with pytest.raises(ftsmc.RobotLoadError, match=r"has mass 1e\+300 kg .* a manipulator's link has at most"):
        ftsmc.load_robot(tmp_path / "heavy.urdf")
    two = src.replace(
        "</robot>", '<joint name="again" type="fixed"><parent link="base"/><child link="link2"/></joint></robot>'
    )
    (tmp_path / "two.urdf").write_text(two)
    with pytest.raises(ftsmc.RobotLoadError, match=r"link 'link2' is the child of two joints \('joint2' and 'again'\)"):
        ftsmc.load_robot(tmp_path / "two.urdf")


def test_an_interrupted_sweep_stops_promptly_and_keeps_what_finished(tmp_path):
    """Ctrl-C on a sweep: what finished is logged, the chunks in flight are stopped after a short
    grace (not waited for: 38–44 s before), and a second Ctrl-C does not lose what was logged."""
    import os
    import signal
    import subprocess
    import sys
    import time

    f = tmp_path / "sw.toml"
    f.write_text("[base]\ndt = 1e-5\n[grid]\nseed = [0]\n[zip]\nT = [0.05, 30.0, 30.0, 30.0]\n")  # 1 quick, 3 long
    out = tmp_path / "o"
    env = {**os.environ, "FTSMC_HEADLESS": "1"}
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ftsmc.cli",
            "sweep",
            str(f),
            "--out",
            str(out),
            "--workers",
            "2",
            "--chunk-size",
            "1",
            "--no-progress",
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    log = out / "results.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (log.is_file() and log.read_text().count("\n") >= 2):
        time.sleep(0.05)
    time.sleep(0.5)  # the long runs are in flight
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    time.sleep(0.3)
    p.send_signal(signal.SIGINT)  # a second Ctrl-C during the grace
    _, err = p.communicate(timeout=60)
    took = time.monotonic() - t0
    assert p.returncode == 130, err
    assert took < 6, took
    import json as _json

    logged = [_json.loads(x) for x in log.read_text().splitlines()[1:]]
    assert len(logged) == 1 and logged[0]["status"] == "ok"  # the quick run, logged once


def test_a_killed_writers_temporary_files_are_removed_by_the_next_write(tmp_path):
    import os

    from ftsmc._io import atomic_write_text

    dead = tmp_path / ".fig12.png.999999999-abc.tmp"  # what a SIGKILL of pid 999999999 left
    dead.write_bytes(b"partial")
    live = tmp_path / f".fig12.png.{os.getpid()}-xyz.tmp"  # another write of this process, in progress
    live.write_bytes(b"mine")
    atomic_write_text(tmp_path / "fig12.png", "new")
    assert not dead.exists() and live.exists() and (tmp_path / "fig12.png").read_text() == "new"


@needs_browser
def test_a_pages_own_error_is_named_when_it_does_not_become_ready(tmp_path):
    from ftsmc.viz.render import BrowserError, Chromium

    page = tmp_path / "p.html"
    page.write_text("<script>function tint(m) { m.clone(); } tint({});</script>")
    with Chromium((200, 100), timeout=3) as b:
        with pytest.raises(
            BrowserError,
            match=r"did not become ready within 3 s; the page raised: TypeError: "
            r"m.clone is not a function",
        ):
            b.open(page.as_uri(), "window.ftsmc && window.ftsmc.ready === true", timeout=3)


def test_an_unreadable_mesh_is_left_out_and_named_not_a_traceback(tmp_path):
    (tmp_path / "zeros.stl").write_bytes(bytes(4096))
    (tmp_path / "text.dae").write_text("root:x:0:0:root:/root:/bin/bash\n")
    urdf = _two_link_urdf().replace(
        '<link name="link1">',
        '<link name="link1"><visual><geometry><mesh filename="zeros.stl"/></geometry></visual>'
        '<visual><geometry><mesh filename="text.dae"/></geometry></visual>',
        1,
    )
    (tmp_path / "arm.urdf").write_text(urdf)
    robot = ftsmc.load_robot(tmp_path / "arm.urdf")
    geom, missing = robot.visuals()
    assert {m.split(":")[0] for m in missing} == {str(tmp_path / "zeros.stl"), str(tmp_path / "text.dae")}
    assert all("unreadable" in m for m in missing)
    res = ftsmc.simulate(robot, ftsmc.ComputedTorque(robot), ftsmc.Constant([0.1, 0.1]), [0.0, 0.0], T=0.05, dt=1e-3)
    page = mc.recording_html(res, robot)
    assert "root:x:0:0" not in page  # nothing of the file is embedded


_SCRIBBLER = """
from dataclasses import dataclass

from numba import njit

from ftsmc.controllers import JIT, Controller, Params, gain


@dataclass(frozen=True)
class ScribbleParams(Params):
    kp: float = gain(40.0)
    kd: float = gain(9.0)


@njit(**JIT)
def scribble_kernel(t, y, r, p, m, out):
    n = r.shape[1]
    for i in range(n):
        out[i] = r[2, i] + p[0] * (r[0, i] - y[i]) + p[1] * (r[1, i] - y[n + i])
        out[n + i] = 0.0
    if SCRIBBLE:
        r[0, 0] = 99.0  # the law writes into its inputs: the reference, the state, its parameters
        y[0] = 5.0
        y[n] = -3.0
        p[0] = -1.0


class Scribble(Controller):
    kind = KIND
    Params = ScribbleParams
    kernel = scribble_kernel
"""


def test_a_kernel_that_writes_into_its_inputs_changes_nothing_outside_its_call(tmp_path, plant, nominal):
    """Issue 26 #3: the compiled loop hands a kernel copies of y, r and p: a law scribbling over them
    runs exactly as the same law that does not (the logged reference, the state, the parameters)."""
    from ftsmc.controllers import load_plugin

    laws = {}
    for name, scribble in (("scribbler", True), ("tidy", False)):
        f = tmp_path / f"{name}_law.py"
        f.write_text(_SCRIBBLER.replace("SCRIBBLE:", f"{scribble}:").replace("KIND", repr(f"test_{name}_law")))
        mod = load_plugin(str(f))
        laws[name] = mod.Scribble(nominal)
    ref = ftsmc.PaperExponential()
    for kw in ({}, {"control_period": 2e-3}):
        a = ftsmc.simulate(plant, laws["scribbler"], ref, [1.2, -0.4], T=0.2, dt=1e-3, **kw)
        b = ftsmc.simulate(plant, laws["tidy"], ref, [1.2, -0.4], T=0.2, dt=1e-3, **kw)
        for k in ("t", "q", "dq", "qd", "tau"):
            np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
        assert np.all(np.abs(a.qd) < 3.0)  # the reference is the reference's, never 99 rad
    assert laws["scribbler"].params.kp == 40.0 and laws["scribbler"]._p[0] == 40.0
    q = np.array([1.0, 0.5])
    laws["scribbler"](0.0, q, np.zeros(2), (np.zeros(2), np.zeros(2), np.zeros(2)), np.zeros(0))
    np.testing.assert_array_equal(q, [1.0, 0.5])  # nor the caller's arrays, called once


_OUT_OF_BOUNDS = """
from dataclasses import dataclass

from numba import njit

from ftsmc.controllers import JIT, Controller, Params, gain


@dataclass(frozen=True)
class OobParams(Params):
    kp: float = gain(40.0)


@njit(**JIT)
def oob_kernel(t, y, r, p, m, out):
    n = r.shape[1]
    for i in range(n):
        out[i] = p[0] * (r[0, i] - y[i])
    out[y.shape[0] + 100000] = 1.0  # far out of bounds


class Oob(Controller):
    kind = "test_oob_law"
    Params = OobParams
    kernel = oob_kernel
"""


def test_a_plugin_kernel_writing_out_of_bounds_is_an_error_naming_the_law_not_a_crash(tmp_path, plant, nominal):
    """Issue 26 #11: a plug-in's first call runs bounds-checked, in the process that asked for the run
    (a sweep's client too): an IndexError named as the law's, and the process lives on."""
    import subprocess
    import sys

    f = tmp_path / "oob_law.py"
    f.write_text(_OUT_OF_BOUNDS)
    code = (
        "import ftsmc\n"
        "from ftsmc.controllers import load_plugin\n"
        f"mod = load_plugin({str(f)!r})\n"
        "try:\n"
        "    ftsmc.simulate(ftsmc.paper_two_link(nominal=False), mod.Oob(ftsmc.paper_two_link(nominal=True)),\n"
        "                   ftsmc.PaperExponential(), [1.0, 0.0], T=0.01, dt=1e-3)\n"
        "except ftsmc.errors.KernelError as exc:\n"
        "    print('KernelError:', exc)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "the law 'test_oob_law' (oob_law.Oob) indexes an array out of bounds at its first call (t = 0 s)" in p.stdout
    assert "writes out of 4" in p.stdout
    sweep_file = tmp_path / "sw.toml"
    sweep_file.write_text(
        f'[base]\nrobot = "two_link"\ncontroller = "test_oob_law"\nplugins = [{str(f)!r}]\nq0 = [1.0, 0.0]\n'
        'T = 0.01\ndt = 1e-3\n[grid]\n"params.kp" = [1.0, 2.0]\n'
    )
    p = subprocess.run(
        [sys.executable, "-m", "ftsmc.cli", "sweep", str(sweep_file), "--out", str(tmp_path / "out"), "--workers", "2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 1 and "2 runs: 0 ok, 2 failed" in p.stdout, (p.stdout, p.stderr[-2000:])
    assert "KernelError: the law 'test_oob_law' (oob_law.Oob) indexes an array out of bounds" in p.stderr


def test_a_run_of_a_trillion_steps_is_refused_with_its_estimated_duration(plant, nominal, monkeypatch):
    """Issue 26 #15: a job beyond the time budget (default one day, FTSMC_TIME_BUDGET) is refused
    before it starts, with the estimate from this machine's floor and the remedy."""
    ctrl = ftsmc.ANFNFSMC(nominal)
    with pytest.raises(
        ftsmc.errors.ResourceError,
        match=r"^this job would take about .* days here \(1e\+12 RK4 steps x 1 run\(s\) at ~",
    ):
        ftsmc.simulate(plant, ctrl, ftsmc.PaperExponential(), [1.0, 0.0], T=1e9, dt=1e-3, log_every=10**9)
    monkeypatch.setenv("FTSMC_TIME_BUDGET", "0.001")
    with pytest.raises(
        ftsmc.errors.ResourceError, match=r"beyond the time budget of 0.001 s: shorten T, raise dt, or raise"
    ):
        ftsmc.simulate(plant, ctrl, ftsmc.PaperExponential(), [1.0, 0.0], T=5e4, dt=1e-3, log_every=10**6)
    monkeypatch.setenv("FTSMC_TIME_BUDGET", "soon")
    with pytest.raises(ftsmc.ParameterError, match="FTSMC_TIME_BUDGET must be a number of seconds > 0; got 'soon'"):
        ftsmc.simulate(plant, ctrl, ftsmc.PaperExponential(), [1.0, 0.0], T=5e4, dt=1e-3, log_every=10**6)


def test_the_remaining_unclear_cases_name_their_cause(tmp_path, monkeypatch, capsys):
    """Round 3, #22: a joint 1e200 m from its parent, an output folder with a file in the way, and an
    encoder's error naming the temporary file beside the user's."""
    import re

    from ftsmc.cli import main
    from ftsmc.viz import render

    far = re.sub(
        r'(<joint name="joint2".*?<origin[^>]*xyz=")[^"]*(")', r"\g<1>1e200 0 0\2", _two_link_urdf(), flags=re.S
    )
    (tmp_path / "far.urdf").write_text(far)
    with pytest.raises(
        ftsmc.RobotLoadError, match=r"joint 'joint2' has origin xyz = '1e200 0 0' m; a manipulator's joint or centre"
    ):
        ftsmc.load_robot(tmp_path / "far.urdf")
    # a sidecar's infinite rotor inertia is named (was "moves no mass")
    (tmp_path / "two_link.urdf").write_text(_two_link_urdf())
    (tmp_path / "two_link.toml").write_text("armature = [inf, 0.0]\n")
    with pytest.raises(
        ftsmc.RobotLoadError, match=r"two_link.toml: armature must be rotor inertias \[kg·m²\] in \[0, 1e6\)"
    ):
        ftsmc.load_robot(tmp_path / "two_link.urdf")
    # a file where the output folder should be: refused before the run, not after it
    (tmp_path / "taken").write_text("x")
    assert main(["simulate", "--T", "1", "--out", str(tmp_path / "taken" / "run"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"--out: cannot make the folder {tmp_path / 'taken' / 'run'}: {tmp_path / 'taken'} is a file" in err
    assert "%" not in err  # no progress bar: nothing ran
    # an encoder that fails naming its output: the message names the user's file
    fake = tmp_path / "ffmpeg"
    fake.write_text('#!/bin/sh\nfor a; do last="$a"; done\necho "$last: No space left on device" >&2\nexit 1\n')
    fake.chmod(0o755)
    monkeypatch.setattr(render, "ffmpeg_exe", lambda: str(fake))
    for frames in ([b"png"], [b"x" * 100_000] * 20):  # it exits before reading: after one frame, or mid-stream
        with pytest.raises(ftsmc.FtsmcError) as exc:  # (a broken pipe there is its error, not ours)
            render.encode(iter(frames), tmp_path / "v.mp4", 10)
        assert str(exc.value) == (
            f"ffmpeg could not write {tmp_path / 'v.mp4'}: {tmp_path / 'v.mp4'}: No space left on device"
        )
        assert not list(tmp_path.glob(".v.mp4*"))


def test_a_commit_interrupted_or_killed_halfway_is_finished_never_mixed(tmp_path):
    """Issue 38, 6 and 7: a Ctrl-C during a staged folder's renames no longer removes the files not yet
    moved (the renames finish, the interrupt comes after them); what a SIGKILL halfway left is finished by
    the next run into the folder; a staging folder whose PID now belongs to another live process is debris
    all the same (its name holds its process's start time)."""
    import signal

    from ftsmc import _io

    out = tmp_path / "out"
    out.mkdir()
    for name in ("a.txt", "b.txt", "c.txt"):
        (out / name).write_text("old")
    moved = []
    real = os.replace

    def replace_then_interrupt(src, dst):  # a Ctrl-C arrives after the first rename
        real(src, dst)
        moved.append(dst)
        if len(moved) == 1:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        with _io.staged_folder(out) as stage:
            for name in ("a.txt", "b.txt", "c.txt"):
                (stage / name).write_text("new")
            os.replace = replace_then_interrupt
        os.replace = real
    os.replace = real
    assert [(out / n).read_text() for n in ("a.txt", "b.txt", "c.txt")] == ["new"] * 3
    assert not list(out.glob(".ftsmc-staging-*"))
    # a kill halfway: the marker is there, one file moved, two not; the next run finishes the commit
    dead = out / ".ftsmc-staging-999999999-t1-x"
    dead.mkdir()
    (dead / _io.COMMITTING).touch()
    (dead / "b.txt").write_text("newer")
    (dead / "c.txt").write_text("newer")
    (out / "a.txt").write_text("newer")
    with _io.staged_folder(out):
        pass
    assert [(out / n).read_text() for n in ("a.txt", "b.txt", "c.txt")] == ["newer"] * 3 and not dead.exists()
    # a PID reused by a live process (this one) with another start time: debris, removed
    reused = out / f".ftsmc-staging-{os.getpid()}-t1-y"
    reused.mkdir()
    (reused / "a.txt").write_text("partial")
    mine = out / f".ftsmc-staging-{_io.process_token()}-z"  # this process's own: kept
    mine.mkdir()
    with _io.staged_folder(out):
        pass
    assert not reused.exists() and mine.is_dir() and (out / "a.txt").read_text() == "newer"


@pytest.mark.parametrize(
    "kw, message",
    [
        (
            dict(fixed={"alpha1": "abc"}),
            r"^fixed\.alpha1 must be a value anfnfsmc takes \(alpha1 must be a real number",
        ),
        (dict(fixed={"alpha1": True}), r"^fixed\.alpha1 must be a value anfnfsmc takes .*got bool True"),
        (dict(reference={"nope": 1}), r"^reference must name parameters of anfnfsmc \(alpha1, .*got \['nope'\]"),
        (
            dict(space={"alpha1": (1.0, 2.0)}, fixed={"alpha1": 3.0}),
            r"^space must not name a parameter that fixed holds",
        ),
        (dict(cases="nominal"), r"^cases must be a list of case names; got 'nominal'"),
        (dict(heldout="nominal"), r"^heldout must be a list of case names"),
        (dict(T="3"), r"^T must be a horizon > 0 \[s\]; got '3'"),
        (dict(T=float("nan")), r"^T must be a horizon > 0 \[s\]; got nan"),
        (dict(out=None), r"^out must be the tune's folder \(a path\); got None"),
    ],
)
def test_tune_arguments_name_what_is_wrong(tmp_path, kw, message):
    """Issue 38, 12 and 14: each bad argument of tune() named, with the value given, before anything runs."""
    import importlib

    tn = importlib.import_module("ftsmc.tune")
    kw = {"out": tmp_path / "t", **kw}
    with pytest.raises(ftsmc.ParameterError, match=message):
        tn.tune("anfnfsmc", "two_link", budget=1, **kw)
    assert not (tmp_path / "t").exists()


def test_differentiate_refuses_complex_angles():
    """Issue 38, 5: complex angles lost their imaginary part with only a numpy warning."""
    with pytest.raises(ftsmc.ParameterError, match=r"^q must be real angles \[rad\]; got 'complex numbers'"):
        ftsmc.differentiate(np.array([0.0, 1j, 2.0]), 1e-3, "difference")


@pytest.mark.parametrize("n", [2.5, "2", -1])
def test_a_python_laws_n_states_must_be_a_whole_number(n):
    """Issue 38, 19: n_states = 2.5 was truncated to 2 and '2' accepted."""

    class Law:
        n_states = n

        def __call__(self, t, q, dq, ref, x):
            return np.zeros(2), np.zeros(2)

    with pytest.raises(
        ftsmc.ParameterError, match=r"^n_states must be an integer >= 0 \(the length of the law's own state; on Law\)"
    ):
        ftsmc.simulate(ftsmc.paper_two_link(), Law(), ftsmc.PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-3)


def test_a_ctrl_c_inside_an_import_is_an_interrupt(monkeypatch, capsys):
    """Issue 38, 13: a Ctrl-C during matplotlib's import ended in 'ImportError: initialization failed'."""
    from ftsmc import cli

    def interrupted_import(args):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:
            raise ImportError("initialization failed")  # what importlib raises when an import is interrupted

    monkeypatch.setattr(cli.simulate, "run", interrupted_import)
    assert cli.main(["simulate"]) == 130
    assert capsys.readouterr().err.strip() == "ftsmc: interrupted"


def test_empty_case_lists_are_refused_and_none_means_no_held_out_case(tmp_path, capsys):
    """Issue 38, 15: --cases '', --cases ';;' and --heldout '' silently took the defaults, and a tune could
    not go without held-out cases from the command line (--heldout none now does)."""
    from ftsmc.cli import main

    base = ["tune", "--arm", "two_link", "--controller", "anfnfsmc", "--budget", "1", "--no-progress", "--T", "0.3",
            "--dt", "2e-3", "--validate-dt", "2e-3", "--workers", "1"]  # fmt: skip
    for flag, text in (("--cases", ""), ("--cases", ";;"), ("--heldout", "")):
        assert main([*base, flag, text, "--out", str(tmp_path / "x")]) == 2
        assert f"{flag} must name at least one case" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    assert main([*base, "--cases", "nominal", "--heldout", "none", "--out", str(tmp_path / "t")]) == 0
    import json

    assert json.loads((tmp_path / "t" / "tune.json").read_text())["heldout"] == []


def test_metrics_name_an_empty_mismatched_or_reversed_grid():
    """Issue 38, 12: compute_metrics on 0 samples, on t and e of different lengths, on a reversed t, and
    chattering / late_start on empty input raised numpy's own errors (or returned nonsense)."""
    from ftsmc.metrics import chattering, compute_metrics, late_start

    z = np.zeros((3, 2))
    with pytest.raises(ftsmc.ParameterError, match=r"^t must hold at least 2 sample\(s\); got '0'"):
        compute_metrics(np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)))
    with pytest.raises(ftsmc.ShapeError, match=r"^e: expected an array of shape \(3, joints\), one row per instant"):
        compute_metrics(np.arange(3.0), np.zeros((2, 2)), z, z)
    with pytest.raises(ftsmc.ParameterError, match=r"^t must be finite and increasing \[s\]"):
        compute_metrics(np.arange(3.0)[::-1], z, z, z)
    with pytest.raises(ftsmc.ParameterError, match=r"^t must hold at least 1 sample"):
        late_start([])
    with pytest.raises(ftsmc.ParameterError, match=r"^t must hold at least 1 sample"):
        chattering(np.zeros(0), np.zeros((1, 0, 2)))


def test_a_mimic_joint_locked_on_the_command_line_loads(tmp_path):
    """Issue 38, 19 (a regression): simulate --robot mimic.urdf --lock-joint j1 was refused with 'lock it
    (lock_joints=['j1'])', which is what the command did: the default scenario was built before the flag."""
    from ftsmc.cli import main

    link = '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
    lim = '<axis xyz="0 0 1"/><limit effort="10" velocity="1" lower="-1" upper="1"/>'
    urdf = tmp_path / "mimic.urdf"
    urdf.write_text(
        f'<robot name="m"><link name="base"/><link name="a">{link}</link><link name="b">{link}</link>'
        f'<link name="c">{link}</link><joint name="j0" type="revolute"><parent link="base"/><child link="a"/>{lim}'
        f'</joint><joint name="j1" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.1 0 0"/>{lim}'
        f'<mimic joint="j0"/></joint><joint name="j2" type="revolute"><parent link="b"/><child link="c"/>'
        f'<origin xyz="0.1 0 0"/>{lim}</joint></robot>'
    )
    out = tmp_path / "r"
    args = ["simulate", "--robot", str(urdf), "--T", "0.1", "--dt", "1e-3", "--out", str(out), "--no-progress"]
    assert main([*args, "--lock-joint", "j1"]) == 0
    assert ftsmc.Result.load(out / "run.npz").meta["joint_names"] == ["j0", "j2"]


def test_an_edited_plugin_gets_new_run_ids(tmp_path):
    """Issue 38, 4: run ids hashed a plug-in's path, so an edited law resumed on the old law's runs."""
    import shutil
    import time
    from pathlib import Path

    from ftsmc.sweep import run_id

    plugin = tmp_path / "law.py"
    shutil.copyfile(Path(__file__).resolve().parents[1] / "examples" / "slotine_li.py", plugin)
    # a scenario's table (a Scenario would import the copy, whose kind another test may have registered)
    scn = {**ftsmc.Scenario(T=0.01, dt=1e-3).to_dict(), "plugins": [str(plugin)], "controller": "slotine_li"}
    before = run_id(scn)
    assert run_id(scn) == before  # stable while the file is unchanged
    plugin.write_text(plugin.read_text() + "\n# edited: a gain changed\n")
    os.utime(plugin, ns=(time.time_ns(), time.time_ns() + 1_000_000))
    assert run_id(scn) != before


def test_a_joint_whose_lower_limit_is_above_its_upper_is_refused(tmp_path):
    """Issue 38, 17: lower 1 > upper -1 was taken as an unlimited joint."""
    urdf = tmp_path / "flipped.urdf"
    urdf.write_text(
        '<robot name="f"><link name="base"/><link name="a"><inertial><mass value="1"/><inertia ixx="0.01" '
        'iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link><joint name="j" type="revolute">'
        '<parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit effort="10" velocity="1" lower="1" '
        'upper="-1"/></joint></robot>'
    )
    with pytest.raises(ftsmc.RobotLoadError, match=r"joint 'j' has limit lower = 1 > upper = -1; a joint's range"):
        ftsmc.load_robot(urdf)


def test_judge_a_plugins_tune_defaults_and_a_tuned_best_toml_name_what_is_wrong(tmp_path, monkeypatch):
    """Issue 38, 12 and 18: tune.judge with fewer reference rows, a plug-in whose Params.tune_defaults is not
    a table, and compare --gains with an out-of-range best.toml (which did not name the file)."""
    import importlib
    import json as _json

    from ftsmc import compare as cmp
    from ftsmc.controllers import CONTROLLERS

    tn = importlib.import_module("ftsmc.tune")
    row = {"status": "ok", "rms_error_late": 1e-3, "worst_torque_variation": 1.0, "effort_ratio_late": 0.5}
    with pytest.raises(ftsmc.ParameterError, match=r"^reference must hold one row per case, as rows do \(2\)"):
        tn.judge([row, row], [row])
    P = CONTROLLERS["computed_torque"].Params
    monkeypatch.setattr(P, "tune_defaults", ["kp"], raising=False)
    with pytest.raises(ftsmc.ParameterError, match=r"^computed_torque.Params.tune_defaults must be a table"):
        tn.reference_params("computed_torque")
    monkeypatch.undo()
    d = tmp_path / "root" / "two_link" / "computed-torque"
    d.mkdir(parents=True)
    (d / "best.toml").write_text('controller = "computed_torque"\n[params]\nkp = -5.0\n')
    (d / "tune.json").write_text(_json.dumps({"arm": "two_link", "arm_model": cmp.arm_identity("two_link")}))
    with pytest.raises(
        ftsmc.ParameterError, match=r"computed-torque/best.toml: params must be gains computed_torque takes"
    ):
        cmp.tuned_gains(tmp_path / "root", ["two_link"], {"computed torque": ("computed_torque", {})})


def test_a_tampered_log_line_without_metrics_is_not_a_finished_run(tmp_path):
    """Issue 38, 19: a hand-made {run_id, status: ok} line in a sweep's log was taken as a finished run with
    empty metrics; now it is skipped and its run done again."""
    import json as _json

    from ftsmc.sweep import sweep

    scns = [ftsmc.Scenario(T=0.02, dt=1e-3, seed=k, name=f"r{k}") for k in range(2)]
    out = tmp_path / "s"
    first = sweep(scns, out, workers=1, progress=False)
    log = out / "results.jsonl"
    lines = log.read_text().splitlines()
    victim = _json.loads(lines[1])["run_id"]
    kept = [ln for ln in lines if not ln.startswith("{") or _json.loads(ln).get("run_id") != victim]
    log.write_text("\n".join(kept + [_json.dumps({"run_id": victim, "status": "ok"})]) + "\n")
    again = sweep(scns, out, workers=1, progress=False)
    row = {r["run_id"]: r for r in again.rows}[victim]
    assert row["status"] == "ok" and row["iae"] == {r["run_id"]: r for r in first.rows}[victim]["iae"]


def test_an_arm_files_urdf_that_links_back_to_it_is_named(tmp_path):
    """Issue 38, 17: a urdf that is a symbolic link to the arm file itself said "unknown key 'urdf'"."""
    arm = tmp_path / "arm.toml"
    arm.write_text('urdf = "self.urdf"\n')
    (tmp_path / "self.urdf").symlink_to(arm)
    with pytest.raises(
        ftsmc.RobotLoadError, match=r"arm.toml: its urdf .*self.urdf leads to .*arm.toml, not a .urdf file"
    ):
        ftsmc.load_robot(arm)


@pytest.mark.parametrize("target", ["/proc/bench.json", "/proc/x.png"])
def test_a_write_that_cannot_start_names_the_users_file_not_the_temporary(target):
    """Issue 38, 19: an error writing into a folder that takes no new files (``/proc`` here: refused even
    to root) named the temporary ``/proc/.bench.json.PID-XXXX.tmp``, never the file the user asked for."""
    from ftsmc._io import atomic_path

    with pytest.raises(OSError) as info:
        with atomic_path(target) as tmp:
            tmp.write_text("{}")
    assert info.value.filename == target, info.value
    assert ".tmp" not in str(info.value)


@pytest.mark.parametrize("masses", ["[inf, 1.0]", "[1e308, 1e308]", "[true, true]"])
def test_an_arm_files_impossible_nominal_masses_are_named(tmp_path, masses):
    """Issue 38, 11 and 17: nominal_masses = [inf, 1.0] or [1e308, 1e308] crashed in Pinocchio ("The 3d inertia
    should be symmetric"); [true, true] was taken as 1 kg."""
    (tmp_path / "a.toml").write_text(f'urdf = "two_link"\nnominal_masses = {masses}\n')
    with pytest.raises(
        ftsmc.RobotLoadError, match=r"a.toml: nominal_masses must be per-body masses \[kg\] in \(0, 1e6\]"
    ):
        ftsmc.load_robot(tmp_path / "a.toml", nominal=True)


@pytest.mark.parametrize(
    "kw, message",
    [
        (dict(fixed={"alpha1": "abc"}), r"^fixed.alpha1 must be a value anfnfsmc takes \(alpha1 must be a real number"),
        (dict(reference={"nope": 1}), r"^reference must name parameters of anfnfsmc \(alpha1, "),
        (
            dict(space={"alpha1": (1.0, 2.0)}, fixed={"alpha1": 3.0}),
            r"^space must not name a parameter that fixed holds",
        ),
        (dict(cases="nominal"), r"^cases must be a list of case names; got 'nominal'"),
        (dict(T=float("nan")), r"^T must be a horizon > 0 \[s\]; got nan"),
    ],
)
def test_a_tunes_settings_name_the_value_at_fault(tmp_path, kw, message):
    """Issue 38, 14: --fix alpha1=abc blamed the name, reference={'nope': 1} named nothing, --space and --fix of
    one parameter dropped the space, cases='nominal' iterated characters, T = nan blamed dt."""
    with pytest.raises(ftsmc.ParameterError, match=message):
        ftsmc.tune("anfnfsmc", "two_link", tmp_path / "t", budget=1, progress=False, **kw)
    assert not (tmp_path / "t").exists()
