import numpy as np
import pytest

import ftsmc
from ftsmc import Scenario, ScenarioError


def test_toml_roundtrip_and_run():
    s = Scenario(
        q0=(2.0, 0.5),
        T=0.05,
        dt=1e-3,
        params={"alpha2": 3.0},
        torque_limit=(500.0, 300.0),
        noise_std=(1e-4, 1e-3),
        control_period=2e-3,
        name="x",
    )
    back = Scenario.from_toml(s.to_toml())
    assert back == s
    r1, r2 = s.run(), back.run()
    np.testing.assert_array_equal(r1.q, r2.q)
    assert r1.meta["scenario"]["params"] == {"alpha2": 3.0}


def test_shipped_scenarios_load():
    from pathlib import Path

    for f in sorted((Path(__file__).parents[1] / "examples" / "scenarios").glob("*.toml")):
        s = Scenario.load(f)
        assert s.name


@pytest.mark.parametrize(
    "text,path,msg",
    [
        ("T = -1", "T", "T must be > 0; got -1"),
        ("T = 'long'", "T", "T must be a real number; got str 'long'"),
        ('q0 = [1, "a"]', r"q0\[1\]", "expected a number, got str 'a'"),
        ("q0 = 3", "q0", "expected a list of numbers, got int 3"),
        ('controller = "pid"', "controller", "expected one of anfnfsmc, computed_torque"),
        ("[params]\nphi1 = 0.3", "params.phi1", r"phi1 must lie in \(0.5, 1\)"),
        ("[params]\nalpha3 = 1", "params.alpha3", "unknown parameter of anfnfsmc"),
        ("foo = 1", "foo", "unknown key; valid keys: T, actuator, armature, armature_scale, control_period"),
        ("T = ", "", "malformed TOML"),
        ('[reference]\nkind = "x"', "reference.kind", "unknown reference kind 'x'"),
        ('[reference]\nkind = "quintic"\nstart = [0, 0]\ngoal = [1]', "reference.goal", "goal: expected 2"),
        ('robot = "ur55"', "robot", "expected one of double_pendulum"),
        ("dt = 10.0", "dt", "dt must be <= T = 6 s; got 10.0"),
        ("log_every = 0", "log_every", "log_every must be an integer >= 1; got 0"),
        (
            "torque_limit = [1, -1]",
            "torque_limit",
            r"torque_limit must contain only limits > 0 \[N·m\] \(or be \"urdf\"\)",
        ),
        ('[disturbance]\nkind = "wind"', "disturbance", "unknown disturbance kind 'wind'"),
        ("params = 3", "params", "expected a table, got int"),
    ],
)
def test_bad_scenarios_name_the_key(text, path, msg):
    with pytest.raises(ScenarioError, match=msg) as info:
        Scenario.from_toml(text)
    assert info.value.path == path.replace("\\", "")
    assert isinstance(info.value, ValueError)


def test_load_names_the_file(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("T = -1\n")
    with pytest.raises(ScenarioError, match=r"s.toml: T: T must be > 0; got -1"):
        Scenario.load(f)
    with pytest.raises(ScenarioError, match="scenario file not found"):
        Scenario.load(tmp_path / "none.toml")
    f.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ScenarioError, match="not a UTF-8 text file"):
        Scenario.load(f)


def test_a_saved_run_reruns_bit_for_bit(tmp_path):
    from ftsmc import FtsmcError, Result, simulate

    r = Scenario(T=0.2, dt=1e-3, noise_std=(1e-4, 1e-3), seed=4).run()
    back = Result.load(r.save(tmp_path / "run.npz"))
    again = Scenario.from_result(back).run()
    np.testing.assert_array_equal(again.q, r.q)
    np.testing.assert_array_equal(again.tau, r.tau)
    plain = simulate(*Scenario(T=0.05, dt=1e-3).build()[:3], [2.0, 0.5], T=0.05, dt=1e-3)
    with pytest.raises(FtsmcError, match="not from a Scenario"):
        Scenario.from_result(plain)


def test_relative_paths_in_a_scenario_file_are_its_folders(tmp_path, monkeypatch):
    """A scenario (or sweep) names its plug-ins and robot files relative to its own folder, whatever
    the current folder."""
    import shutil
    from pathlib import Path

    d = tmp_path / "study"
    d.mkdir()
    (d / "my_law.py").write_text(  # a law of its own kind (another test registers the examples' laws)
        "from dataclasses import dataclass\n"
        "from ftsmc.controllers import Controller, Params, gain\n"
        "from ftsmc.controllers._jit import JIT, njit\n\n"
        "@dataclass(frozen=True)\nclass P(Params):\n    kp: float = gain(10.0)\n\n"
        "@njit(**JIT)\ndef k(t, y, r, p, m, out):\n    n = r.shape[1]\n    for i in range(n):\n"
        "        out[i] = -p[0] * (y[i] - r[0, i])\n        out[n + i] = y[i] - r[0, i]\n\n"
        "class RelPathLaw(Controller):\n    kind = 'test_relpath_law'\n    Params = P\n    kernel = k\n"
    )
    urdf = Path(ftsmc.robots.__file__).resolve().parents[3] / "robots" / "two_link"
    shutil.copytree(urdf, d / "arm")
    (d / "scn.toml").write_text(
        'robot = "arm/two_link.urdf"\nplugins = ["my_law.py"]\ncontroller = "test_relpath_law"\nT = 0.05\ndt = 0.001\n'
    )
    monkeypatch.chdir(tmp_path)  # the file's parent, as the user ran it
    scn = ftsmc.Scenario.load("study/scn.toml")
    assert [Path(p).resolve() for p in scn.plugins] == [(d / "my_law.py").resolve()]
    assert Path(scn.robot).resolve() == (d / "arm" / "two_link.urdf").resolve()
    assert scn.run().q.shape[1] == 2
    (d / "sw.toml").write_text('[base]\nrobot = "arm/two_link.urdf"\nT = 0.05\ndt = 0.001\n[grid]\nseed = [0, 1]\n')
    from ftsmc.sweep import load_sweep

    grid, _ = load_sweep("study/sw.toml")
    assert Path(grid.base.robot).resolve() == (d / "arm" / "two_link.urdf").resolve()


def test_a_scenario_without_a_disturbance_has_none_and_says_what_it_inherited(tmp_path, capsys):
    from ftsmc.cli import main

    assert ftsmc.Scenario().disturbance == {"kind": "none"}  # as simulate(disturbance=None)
    f = tmp_path / "s.toml"
    f.write_text("T = 0.02\ndt = 0.001\n")
    assert main(["simulate", str(f), "--out", str(tmp_path / "o"), "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "leaves out robot, controller, q0, reference, disturbance: the defaults robot = two_link" in err
    assert "disturbance = none" in err
    # the CLI's default run is still the paper's 5.4, which names its d(t)
    assert main(["simulate", "--T", "0.02", "--out", str(tmp_path / "p"), "--no-progress"]) == 0
    assert ftsmc.Scenario.load(tmp_path / "p" / "scenario.toml").disturbance["kind"] == "paper"


def test_defaults_fit_the_robot_q0_and_reference_in_its_limits():
    """A scenario naming only a robot runs: a quintic about the robot's home pose, inside its
    limits, over half the horizon, and q0 0.1 rad off its start (the paper's 5.4 on its own arm)."""
    assert (Scenario().q0, Scenario().reference) == ((2.0, 0.5), {"kind": "paper_exponential", "k": 1.25})
    panda = ftsmc.load_robot("panda")
    s = Scenario(robot="panda", T=2.0)
    lim = panda.limits()
    lo, hi = np.array(lim["lower"]), np.array(lim["upper"])
    ref = s.reference
    assert ref["kind"] == "quintic" and ref["duration"] == 1.0
    assert np.allclose(ref["start"], panda.home()) and np.allclose(s.q0, np.array(ref["start"]) + 0.1)
    for v in (ref["start"], ref["goal"], s.q0):
        assert np.all(np.array(v) >= lo + 0.05 - 1e-12) and np.all(np.array(v) <= hi - 0.05 + 1e-12)
    # the neutral pose of the Panda's joint 4 (0) is outside its range [-3.07, -0.07]: the home moves it
    assert lo[3] < ref["start"][3] < hi[3]
    # fitted again where the robot or T change; kept where given
    assert len(s.replace(robot="ur5").q0) == 6 and s.replace(T=4.0).reference["duration"] == 2.0
    given = Scenario(robot="panda", q0=[0.0] * 7).replace(T=4.0)
    assert given.q0 == (0.0,) * 7
    # a given reference without q0: q0 is its start, moved 0.1 rad
    c = Scenario(robot="ur5", reference={"kind": "constant", "value": [0.2] * 6})
    assert c.q0 == pytest.approx((0.3,) * 6)
    # a saved scenario holds the values it took and reloads to the same run
    again = Scenario.from_toml(s.to_toml())
    assert (again.q0, again.reference) == (s.q0, s.reference)
    with pytest.raises(ScenarioError, match=r"q0: no default fits: the reference does not have the robot's 7 joints"):
        Scenario(robot="panda", reference={"kind": "paper_exponential", "k": 1.25})
    res = Scenario(robot="ur5", T=0.2, dt=1e-3).run()
    assert res.q.shape[1] == 6 and np.all(np.isfinite(res.q))


def test_a_sweep_of_another_arm_without_q0_takes_the_fitted_default(tmp_path):
    from ftsmc.sweep import load_sweep

    f = tmp_path / "s.toml"
    f.write_text('[base]\nrobot = "ur5"\nT = 0.1\ndt = 0.001\n[grid]\n"params.alpha1" = [1.5, 2.0]\n')
    scns = load_sweep(f)[0].scenarios()
    assert [len(s.q0) for s in scns] == [6, 6] and scns[0].reference == Scenario(robot="ur5", T=0.1).reference
    # an axis over robots fits each point to its robot
    f.write_text('[base]\nT = 0.1\ndt = 0.001\n[grid]\nrobot = ["two_link", "ur5", "panda"]\n')
    assert [len(s.q0) for s in load_sweep(f)[0].scenarios()] == [2, 6, 7]
