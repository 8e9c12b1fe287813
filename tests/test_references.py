"""Motions the arm can make (issue 42): joint waypoints planned from the run's start within the arm's limits,
and end-effector paths through inverse kinematics, each checked on the run it drives."""

import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ftsmc
from ftsmc.cli import main
from ftsmc.references import Cartesian, Waypoints, frame_errors

DATA = Path(__file__).resolve().parent / "data"
UR5_BENT = np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0])  # a pose away from the UR5's singular home


def _panda_law(robot):
    params = tomllib.loads((DATA / "tuned" / "panda_anfnfsmc.toml").read_text())["params"]
    return ftsmc.ANFNFSMC(robot, **params)


def test_waypoints_from_a_start_off_are_passed_within_the_limits_on_the_ur5():
    robot = ftsmc.load_robot("ur5")
    home = robot.home()
    q0 = home + 0.3
    pts = [home, home + [0.4, -0.3, 0.3, 0.4, -0.3, 0.3], home + [-0.3, 0.2, -0.2, -0.2, 0.3, -0.3]]
    wp = Waypoints([p.tolist() for p in pts])
    plan = wp.plan(robot, q0)
    # the reference itself: from the run's start (no step), at rest at each point, within the plan's limits
    t = np.linspace(0.0, plan.end, 4001)
    s = plan.sample(t)
    np.testing.assert_allclose(s[0, 0], q0, atol=1e-12)
    np.testing.assert_allclose(s[0, 1], 0.0, atol=1e-12)
    vel = np.array(robot.limits()["velocity"], dtype=float)
    assert np.all(np.abs(s[:, 1]) <= 0.5 * vel + 1e-9)
    assert np.all(np.abs(s[:, 2]) <= plan.limits["acceleration"] + 1e-9)
    for tp, p in zip(plan.passing_times(), pts):
        np.testing.assert_allclose(plan(tp)[0], p, atol=1e-9)
        np.testing.assert_allclose(plan(tp)[1], 0.0, atol=1e-9)
    np.testing.assert_allclose(np.gradient(s[:, 0], t, axis=0)[1:-1], s[1:-1, 1], atol=2e-3)
    # the run: the shipped gains track it with no warning, each waypoint passed within 1e-3 rad
    T = float(np.ceil(plan.end + 0.5))
    res = ftsmc.simulate(robot, ftsmc.ANFNFSMC(robot, adaptation="torque", switching_on="s"), wp, q0, T=T, dt=1e-3)
    assert res.warnings == []
    for tp, p in zip(plan.passing_times(), pts):
        assert np.abs(res.q[int(round(tp / 1e-3))] - p).max() < 1e-3
    assert np.abs(res.e[-1]).max() <= 1e-4
    assert res.meta["reference"] == wp.to_dict() and len(res.meta["reference_plan"]["passing_times"]) == 3
    # a scenario file holds it, and reruns it the same
    scn = ftsmc.Scenario(robot="ur5", reference=wp.to_dict(), q0=tuple(q0), T=T, dt=1e-3, controller="anfnfsmc",
                         params={"adaptation": "torque", "switching_on": "s"})  # fmt: skip
    again = ftsmc.Scenario.from_toml(scn.to_toml()).run()
    np.testing.assert_array_equal(again.q, res.q)


def test_bad_waypoints_are_refused_before_the_run():
    robot = ftsmc.load_robot("ur5")
    home = robot.home()
    with pytest.raises(ftsmc.ParameterError, match=r"points\[1\] must lie within joint 'shoulder_lift_joint'"):
        Waypoints([home.tolist(), (home + [0, 7.0, 0, 0, 0, 0]).tolist()]).plan(robot, home)
    with pytest.raises(ftsmc.ParameterError, match=r"points must hold 6 joint positions per row"):
        Waypoints([[0.1, 0.2]]).plan(robot, home)
    with pytest.raises(ftsmc.ParameterError, match=r"dq0 must be within the plan's velocity limit of joint"):
        Waypoints([home.tolist()]).plan(robot, home, np.full(6, 10.0))
    with pytest.raises(ftsmc.ParameterError, match=r"max_jerk must hold limits in \(0, 1e6\]"):
        Waypoints([home.tolist()], max_jerk=-1.0)
    with pytest.raises(ftsmc.ParameterError, match=r"reference must be planned from one start"):
        ftsmc.simulate_batch(robot, ftsmc.ANFNFSMC(robot), Waypoints([home.tolist()]), [home, home + 0.1], T=0.1,
                             dt=1e-3)  # fmt: skip


def _pose(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.configuration(q))
    return data.oMf[robot.end_effector_id].copy()


def _distance_to_square(p, corners):
    out = []
    for a, b in zip(corners[:-1], corners[1:]):
        u = b - a
        s = np.clip(np.dot(p - a, u) / np.dot(u, u), 0.0, 1.0)
        out.append(np.linalg.norm(a + s * u - p))
    return min(out)


def test_a_square_of_the_pandas_hand_is_followed_within_1e_4_m():
    robot = ftsmc.load_robot("panda")
    q0 = robot.home()
    sq = Cartesian(points=[[0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0], [0, 0, 0]], relative=True, speed=0.1)
    plan = sq.plan(robot, q0)
    assert plan.notes == []
    start = _pose(robot, q0)
    corners = start.translation + np.array([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0], [0, 0, 0]])
    # the IK's own error on the path, between its instants too
    t = np.linspace(0.0, plan.end, 2001)
    qd = plan.sample(t)[:, 0]
    assert max(_distance_to_square(_pose(robot, q).translation, corners) for q in qd) <= 1e-6
    T = float(np.ceil(plan.end + 0.5))
    res = ftsmc.simulate(robot, _panda_law(robot), sq, q0, T=T, dt=1e-3)
    assert not [w for w in res.warnings if "limit" in w["kind"]], res.warnings
    assert max(_distance_to_square(_pose(robot, q).translation, corners) for q in res.q[::5]) <= 1e-4
    assert np.linalg.norm(_pose(robot, res.q[-1]).translation - start.translation) <= 1e-5
    assert max(np.linalg.norm(pin.log3(start.rotation.T @ _pose(robot, q).rotation)) for q in res.q[::5]) <= 1e-4
    fe = frame_errors(res, robot)
    assert fe["frame"] == robot.end_effector and fe["position_max"] <= 1e-4 and fe["orientation_max"] <= 1e-4


def test_singular_starts_unreachable_points_and_fast_paths_are_said():
    ur5 = ftsmc.load_robot("ur5")
    with pytest.raises(ftsmc.FtsmcError, match=r"the run's start q0 is a singular pose for moving frame 'tool0'"):
        Cartesian(points=[[0.1, 0, 0]], relative=True).plan(ur5, ur5.home())
    with pytest.raises(ftsmc.FtsmcError, match=r"the path toward points\[0\]: the frame cannot reach \(0\.8688"):
        Cartesian(points=[[3.0, 0, 0]], relative=True).plan(ur5, UR5_BENT)
    fast = Cartesian(points=[[0.0, 0.3, 0.0]], relative=True, speed=3.0, acceleration=30.0).plan(ur5, UR5_BENT)
    assert fast.notes and "slowed to" in fast.notes[0]
    vel = np.array(ur5.limits()["velocity"], dtype=float)
    assert np.all(np.abs(fast.dq) <= 0.5 * vel + 1e-9)
    with pytest.raises(ftsmc.FtsmcError, match=r"it needs an arm of at least 6 joints; two_link has 2"):
        Cartesian(points=[[0.1, 0, 0]], relative=True).plan(ftsmc.load_robot("two_link"), [0.3, 0.3])


def test_an_arc_and_the_interpolation_between_the_ik_instants():
    ur5 = ftsmc.load_robot("ur5")
    start = _pose(ur5, UR5_BENT).translation
    arc = Cartesian(arc={"center": [0.05, 0.0, 0.0], "angle": np.pi}, relative=True, speed=0.1, rate=200.0)
    plan = arc.plan(ur5, UR5_BENT)
    t = np.linspace(0.0, plan.end, 3001)
    s = plan.sample(t)
    radius = [np.linalg.norm(_pose(ur5, q).translation - (start + [0.05, 0, 0])) for q in s[::10, 0]]
    np.testing.assert_allclose(radius, 0.05, atol=1e-6)  # between instants 5 ms apart too
    np.testing.assert_allclose(_pose(ur5, s[-1, 0]).translation, start + [0.1, 0, 0], atol=1e-9)
    np.testing.assert_allclose(np.gradient(s[:, 0], t, axis=0)[2:-2], s[2:-2, 1], atol=1e-3)
    np.testing.assert_allclose(np.gradient(s[:, 1], t, axis=0)[2:-2], s[2:-2, 2], atol=5e-2)


def test_the_cli_takes_waypoints_from_a_csv_and_a_goal(tmp_path, capsys):
    csv = tmp_path / "wp.csv"
    csv.write_text(
        "elbow_joint,shoulder_pan_joint,shoulder_lift_joint,wrist_1_joint,wrist_2_joint,wrist_3_joint\n"
        "0.3,0.1,-0.2,0.1,0.1,0.1\n0.0,0.0,0.0,0.0,0.0,0.0\n"
    )
    assert main(["simulate", "--robot", "ur5", "--waypoints", str(csv), "--T", "3", "--dt", "1e-3", "--out",
                 str(tmp_path / "a"), "--no-progress"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "the reference passes its waypoints at t = " in out and "no warnings" in out
    scn = ftsmc.Scenario.load(tmp_path / "a" / "scenario.toml")
    assert scn.reference["points"][0] == [0.1, -0.2, 0.3, 0.1, 0.1, 0.1]  # columns by name
    csv.write_text("elbow_joint,wrist\n0.1,0.2\n")
    assert main(["simulate", "--robot", "ur5", "--waypoints", str(csv), "--out", str(tmp_path / "b")]) == 2
    assert "header names joint 'wrist', which the robot does not have" in capsys.readouterr().err
    assert main(["simulate", "--robot", "ur5", "--goal", "0.1,0.2,0.3,0.1,0.1,0.1", "--T", "2", "--dt", "1e-3",
                 "--out", str(tmp_path / "c"), "--no-progress"]) == 0  # fmt: skip
    assert not (tmp_path / "b").exists()


def test_a_reference_that_starts_elsewhere_is_reached_without_a_step_when_asked():
    """A sinusoid starting at speed from a resting arm: its start-up transient (issue 42: 1.1e-2 rad on the UR5)
    is gone under kind = "reaching", which plans the reach first and delays the sinusoid by it."""
    ur5 = ftsmc.load_robot("ur5")
    sine = {"kind": "sinusoid", "offset": UR5_BENT.tolist(), "amplitude": [0.2] * 6, "frequency": 0.5}
    law = ftsmc.ANFNFSMC(ur5, adaptation="torque", switching_on="s")
    plain = ftsmc.simulate(ur5, law, ftsmc.reference_from_dict(sine), UR5_BENT, T=3.0, dt=1e-3)
    reached = ftsmc.simulate(ur5, law, ftsmc.reference_from_dict({"kind": "reaching", "reference": sine}), UR5_BENT,
                             T=3.0, dt=1e-3)  # fmt: skip
    assert np.abs(plain.e).max() > 1e-2 and np.abs(reached.e).max() < 1e-6
    tau = reached.meta["reference_plan"]["reach_duration"]
    k = int(round((tau + 1.0) / 1e-3))
    ref = ftsmc.reference_from_dict(sine)
    np.testing.assert_allclose(reached.qd[k], ref(reached.t[k] - tau)[0], atol=1e-12)  # then the sinusoid, delayed


def test_ftsmc_plot_of_a_cartesian_run_adds_the_frames_error_across_the_columns(tmp_path, capsys):
    ur5 = ftsmc.load_robot("ur5")
    ref = Cartesian(points=[[0.02, 0, 0]], relative=True, speed=0.1)
    res = ftsmc.simulate(ur5, ftsmc.ANFNFSMC(ur5, adaptation="torque", switching_on="s"), ref, UR5_BENT, T=0.6,
                         dt=1e-3)  # fmt: skip
    run = res.save(tmp_path / "run.npz")
    assert main(["plot", str(run), "--out", str(tmp_path / "fig.png")]) == 0
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    from ftsmc.viz.plots import plot_runs

    fig = plot_runs({"run": res}, frame_errors={"run": frame_errors(res, ur5)})
    assert len(fig.axes) == 4 * ur5.nv + 1 and "tool0 error" in fig.axes[-1].get_ylabel()


def test_the_replay_draws_a_cartesian_paths_desired_line_beside_the_ghost(tmp_path):
    from ftsmc.viz.meshcat import build_scene, desired_path

    ur5 = ftsmc.load_robot("ur5")
    ref = Cartesian(points=[[0.02, 0, 0]], relative=True, speed=0.1)
    res = ftsmc.simulate(ur5, ftsmc.ANFNFSMC(ur5, adaptation="torque", switching_on="s"), ref, UR5_BENT, T=0.6,
                         dt=1e-3)  # fmt: skip
    pts = desired_path(res, ur5)
    start = _pose(ur5, UR5_BENT).translation
    np.testing.assert_allclose(pts[0], start, atol=1e-9)
    np.testing.assert_allclose(pts[-1], start + [0.02, 0, 0], atol=1e-6)
    window, *_ = build_scene(res, ur5, fps=10, path_line=True)
    assert any(b"ftsmc_desired_path" in c for c in window.commands())
    window, *_ = build_scene(res, ur5, fps=10)
    assert not any(b"ftsmc_desired_path" in c for c in window.commands())
