"""Knowing the arm: every file's joint numbers, and ftsmc identify / excite (issue 45).

Values are recovered from runs of ftsmc's own plant and of MuJoCo with known rotor inertia, damping and
friction that the identifying side never reads; the logs are as an arm's sensors write them (20-bit
encoders, torque noise, no velocity column); bad logs are pinned by their messages, with nothing written."""

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

import ftsmc
from ftsmc.cli import main
from ftsmc.errors import RobotLoadError
from ftsmc.identification import Log, LogError, excite, identify, measured, read_log
from ftsmc.references import Fourier

DATA = Path(__file__).resolve().parent / "data"
ARM = DATA / "mjcf_arm" / "arm.urdf"
#: the known values of the 3-joint arm's plant (no file the identifying side reads holds them)
TRUE = {
    "armature": np.array([0.06, 0.05, 0.02]),
    "damping": np.array([0.4, 0.3, 0.15]),
    "friction": np.array([0.3, 0.25, 0.1]),
}
BARS = {"armature": 0.02, "damping": 0.02, "friction": 0.03}  # the issue's: 2 %, 2 %, 3 %


def _bare_arm(tmp_path: Path) -> ftsmc.Robot:
    """The 3-joint arm's links alone (its folder's sidecar gives rotor inertias: a copy without it)."""
    urdf = tmp_path / "bare" / "arm.urdf"
    urdf.parent.mkdir(exist_ok=True)
    shutil.copy(ARM, urdf)
    return ftsmc.load_robot(urdf)


def _plant_file(tmp_path: Path) -> Path:
    """An arm file holding the true values (the plant's: the identifying side never reads it)."""
    names = ["arm_shoulder_pan", "arm_shoulder_lift", "arm_elbow"]
    table = lambda v: "{" + ", ".join(f"{n} = {x}" for n, x in zip(names, v)) + "}"  # noqa: E731
    f = tmp_path / "secret.toml"
    f.write_text(
        f'urdf = "{tmp_path / "bare" / "arm.urdf"}"\n'
        f"armature = {table(TRUE['armature'])}\ndamping = {table(TRUE['damping'])}\n"
        f"friction = {table(TRUE['friction'])}\n"
    )
    return f


@pytest.fixture(scope="module")
def arm_log(tmp_path_factory):
    """A 20 s, 1 kHz log of the 3-joint arm on ftsmc's own plant under an excitation ftsmc excite designed."""
    tmp = tmp_path_factory.mktemp("ident")
    nominal = _bare_arm(tmp)
    plant = ftsmc.load_robot(_plant_file(tmp))
    ex = excite(nominal, 20.0, seed=0)
    res = ftsmc.simulate(
        plant, ftsmc.ComputedTorque(nominal, kp=2500.0, kd=100.0), ex.reference, ex.q0, T=20.0, dt=1e-3
    )
    return tmp, nominal, plant, ex, res, measured(res, encoder_counts=2**20, torque_noise=0.02, seed=3)


def _check_recovered(ident, true=TRUE, bars=BARS):
    for key, bar in bars.items():
        est, half = ident.estimate[key], ident.interval[key]
        err = np.abs(est - true[key]) / true[key]
        assert np.all(err <= bar), f"{key}: relative errors {err} above {bar}"
        assert np.all(np.abs(est - true[key]) <= half), f"{key}: {true[key]} outside {est} ± {half}"


def test_the_plants_known_values_are_recovered_within_their_intervals(arm_log):
    tmp, nominal, plant, ex, res, log = arm_log
    np.testing.assert_allclose(plant.damping, TRUE["damping"])  # the arm file's absolute damping and friction
    np.testing.assert_allclose(plant.coulomb_friction, TRUE["friction"])
    assert log.v is None and np.all(
        np.abs(log.q / (2 * math.pi / 2**20) - np.round(log.q / (2 * math.pi / 2**20))) < 1e-6
    )
    ident = identify(nominal, [log])
    _check_recovered(ident)
    assert not ident.warnings
    assert np.all(ident.condition < 20) and np.all(ident.residual_rms < 0.1)
    # the identified arm predicts a held-out log of another excitation as well as its own
    ex2 = excite(nominal, 20.0, seed=5)
    res2 = ftsmc.simulate(
        plant, ftsmc.ComputedTorque(nominal, kp=2500.0, kd=100.0), ex2.reference, ex2.q0, T=20.0, dt=1e-3
    )
    val = ident.validate(measured(res2, torque_noise=0.02, seed=4))
    assert max(val["relative"]) < 0.05


def test_a_joint_the_log_does_not_excite_is_named_with_the_motion_that_would(arm_log):
    tmp, nominal, plant, ex, res, log = arm_log
    slow = Log(log.t[:4000], log.q[:4000], log.tau[:4000], log.joint_names, name="slow.npz")
    ident = identify(nominal, [slow], velocity_threshold=0.3)
    assert ident.warnings and all("is not excited" in w and "would measure it" in w for w in ident.warnings)


def test_excitation_starts_at_rest_and_keeps_the_limits(arm_log):
    tmp, nominal, plant, ex, res, log = arm_log
    s = ex.reference.sample(np.array([0.0, 10.0]))  # one period: 1 / 0.1 Hz
    np.testing.assert_allclose(s[:, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(s[0, 0], s[1, 0], atol=1e-12)
    np.testing.assert_allclose(ex.q0, nominal.home(), atol=1e-12)
    assert np.all(ex.usage["velocity"] <= 0.8 + 1e-9) and np.all(ex.usage["effort"] <= 0.8 + 1e-9)
    lim = nominal.limits()
    q = ex.reference.sample(np.linspace(0, 20, 2001))[:, 0]
    for j, (lo, hi) in enumerate(zip(lim["lower"], lim["upper"])):
        assert lo + 0.1 - 1e-9 <= q[:, j].min() and q[:, j].max() <= hi - 0.1 + 1e-9
    # (the design keeps them; a run on a plant the law's model lacks three rotor inertias of can overshoot them:
    # on this arm, whose rotors outweigh its links, joint 1 tracks 25 % over its designed peak speed)


def test_fourier_derivatives_are_the_series_own():
    f = Fourier(0.3, [0.1, -0.2], [[0.5, -0.2, -0.3], [0.1, 0.1, -0.2]], [[0.2, 0.1, -0.4 / 3], [0.0, 0.3, -0.2]])
    t = np.linspace(0.0, 4.0, 40001)
    s = f.sample(t)
    np.testing.assert_allclose(np.gradient(s[:, 0], t, axis=0)[1:-1], s[1:-1, 1], atol=1e-6)
    np.testing.assert_allclose(np.gradient(s[:, 1], t, axis=0)[1:-1], s[1:-1, 2], atol=1e-5)
    qd, dqd, ddqd = f(1.234)
    np.testing.assert_allclose(np.stack([qd, dqd, ddqd]), f.sample(np.array([1.234]))[0])
    assert ftsmc.reference_from_dict(f.to_dict()) == f
    with pytest.raises(ftsmc.ParameterError, match=r"b must be 2 rows \(one per joint\)"):
        Fourier(0.3, [0.1, -0.2], [[0.5], [0.1]], [[0.2]])


@pytest.mark.parametrize("fmt", ["csv", "parquet", "npz", "sqlite3", "mcap"])
def test_every_log_format_gives_the_same_log(arm_log, tmp_path, fmt):
    tmp, nominal, plant, ex, res, log = arm_log
    n = 3000
    names = log.joint_names
    if fmt in ("csv", "parquet"):
        cols = {"t": log.t[:n]}
        for j, name in enumerate(names):
            cols[f"tau.{name}"] = log.tau[:n, j]
            cols[f"q.{name}"] = log.q[:n, j]
        path = tmp_path / f"log.{fmt}"
        if fmt == "csv":
            path.write_text(
                ",".join(cols) + "\n" + "\n".join(",".join(repr(float(c[k])) for c in cols.values()) for k in range(n))
            )
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            pq.write_table(pa.table(cols), path)
    elif fmt == "npz":
        path = Log(log.t[:n], log.q[:n], log.tau[:n], names).save(tmp_path / "log.npz")
    else:
        path = tmp_path / f"bag_{fmt}"
        _write_bag(path, log, n, fmt)
    got = read_log(path)
    order = [got.joint_names.index(j) for j in names]
    np.testing.assert_allclose(got.t - got.t[0], log.t[:n] - log.t[0], atol=1e-9)
    np.testing.assert_array_equal(got.q[:, order], log.q[:n])
    np.testing.assert_array_equal(got.tau[:, order], log.tau[:n])
    assert got.sha256 and len(got.sha256) == 64
    if fmt in ("sqlite3", "mcap"):  # a gripper joint the arm does not have is left out, and said
        assert "arm_finger" in got.joint_names
        with pytest.raises(LogError, match=r"joint 'arm_finger' is not a joint of arm"):
            identify(nominal, [got])


def _write_bag(path: Path, log: Log, n: int, storage: str) -> None:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JS, Header, Time = (
        ts.types[k] for k in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header", "builtin_interfaces/msg/Time")
    )
    kw = {"storage_plugin": StoragePlugin.MCAP} if storage == "mcap" else {}
    with Writer(path, version=8, **kw) as w:
        conn = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        names = log.joint_names[::-1] + ["arm_finger"]  # another order, and a joint the arm lacks
        for k in range(n):
            ns = int(round((1000.0 + log.t[k]) * 1e9))
            msg = JS(
                header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""),
                name=names,
                position=np.r_[log.q[k][::-1], 0.01],
                velocity=np.array([], dtype=float),
                effort=np.r_[log.tau[k][::-1], 0.0],
            )
            w.write(conn, ns, ts.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def test_the_same_log_as_a_bag_gives_the_same_estimate_and_locked_joints_are_left_out(arm_log, tmp_path):
    tmp, nominal, plant, ex, res, log = arm_log
    locking = ftsmc.load_robot(tmp / "bare" / "arm.urdf")
    bag = tmp_path / "bag"
    _write_bag(bag, log, log.t.shape[0], "sqlite3")
    # the arm's URDF has no finger: an arm file that locks a joint it has stands for a gripper left out
    a = identify(nominal, [log])
    got = read_log(bag)
    got = Log(got.t, got.q[:, :3], got.tau[:, :3], got.joint_names[:3], name="bag")
    b = identify(locking, [got])
    for k in a.estimate:
        np.testing.assert_allclose(a.estimate[k], b.estimate[k], rtol=1e-9, atol=1e-12)


def test_a_run_npz_is_a_log_with_its_exact_velocity(arm_log, tmp_path):
    tmp, nominal, plant, ex, res, log = arm_log
    res.save(tmp_path / "run.npz")
    got = read_log(tmp_path / "run.npz")
    assert got.v is not None and got.joint_names == nominal.joint_names
    np.testing.assert_array_equal(got.tau, res.tau)
    _check_recovered(identify(nominal, [got]))


def test_a_panda_in_mujoco_with_values_no_ftsmc_file_holds_is_recovered(tmp_path):
    """The issue's bar: a 30 s, 1 kHz log of a Panda in MuJoCo (RK4, 20-bit encoders, 0.05 N·m torque noise,
    no velocity column) with armature, damping and frictionloss only its MJCF holds."""
    pytest.importorskip("mujoco")
    from ftsmc.plants.mujoco import spec_from_robot

    nominal = ftsmc.load_robot("panda_bare")
    true = {
        "armature": np.array([0.30, 0.25, 0.20, 0.18, 0.12, 0.10, 0.08]),
        "damping": np.array([1.5, 1.2, 1.0, 0.8, 0.5, 0.4, 0.3]),
        "friction": np.array([0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2]),
    }
    spec = spec_from_robot(nominal.perturbed(armature=true["armature"]), true["damping"], true["friction"])
    spec.compile()
    secret = tmp_path / "secret.xml"
    secret.write_text(spec.to_xml())
    ex = excite(nominal, 30.0, seed=0)
    res = ftsmc.simulate(
        nominal, ftsmc.ComputedTorque(nominal, kp=2500.0, kd=100.0), ex.reference, ex.q0, T=30.0, dt=1e-3,
        engine="mujoco", mujoco={"mjcf": str(secret), "integrator": "rk4"},
    )  # fmt: skip
    log = measured(res, encoder_counts=2**20, torque_noise=0.05, seed=1)
    ident = identify(nominal, [log])
    _check_recovered(ident, true)
    # the MJCF beside the URDF, named by an arm file, gives the plant those numbers, each said where from
    arm = tmp_path / "panda_mj.toml"
    arm.write_text(f'urdf = "panda_bare"\nmjcf = "{secret.name}"\n')
    robot = ftsmc.load_robot(arm)
    np.testing.assert_allclose(robot.armature, true["armature"])
    np.testing.assert_allclose(robot.damping, true["damping"])
    np.testing.assert_allclose(robot.coulomb_friction, true["friction"])
    assert robot.source["joint_dynamics_by_joint"]["friction"]["panda_joint3"] == f"{secret} <joint frictionloss>"


def test_identify_writes_an_arm_file_every_command_takes(arm_log, tmp_path, capsys):
    tmp, nominal, plant, ex, res, log = arm_log
    path = log.save(tmp_path / "log.npz")
    out = tmp_path / "ident"
    assert main(["identify", "--arm", str(tmp / "bare" / "arm.urdf"), "--log", str(path), "--out", str(out),
                 "--validate", str(path)]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "identified arm from 1 log(s)" in text and "held-out log.npz" in text
    assert sorted(p.name for p in out.iterdir()) == ["arm.toml", "fit.png", "identified.json", "report.md"]
    arm_toml = (out / "arm.toml").read_text()
    assert read_log(path).sha256 in arm_toml and "log.npz" in arm_toml
    robot = ftsmc.load_robot(out / "arm.toml")
    data = json.loads((out / "identified.json").read_text())
    np.testing.assert_allclose(robot.armature, data["estimate"]["armature"])
    np.testing.assert_allclose(robot.damping, data["estimate"]["damping"])
    np.testing.assert_allclose(robot.coulomb_friction, data["estimate"]["friction"])
    assert robot.joint_dynamics()["sources"]["armature"] == f"{out / 'arm.toml'} [identified]"
    assert "| arm_elbow |" in (out / "report.md").read_text()
    # every command takes it: a short simulate on it
    assert main(["simulate", "--robot", str(out / "arm.toml"), "--T", "0.05", "--dt", "1e-3", "--out",
                 str(tmp_path / "sim"), "--no-progress"]) == 0  # fmt: skip


def test_excite_writes_a_scenario_simulate_runs_and_a_trajectory_csv(tmp_path, capsys):
    out = tmp_path / "ex"
    assert main(["excite", "--arm", str(ARM), "--T", "10", "--rate", "100", "--out", str(out)]) == 0
    scn = ftsmc.Scenario.load(out / "excitation.toml")
    assert scn.reference["kind"] == "fourier" and scn.T == 10.0
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert rows.shape == (1001, 1 + 3 * 3)
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:2] == ["t", "q.arm_shoulder_pan"] and header[-1] == "a.arm_elbow"
    run = tmp_path / "run"
    assert main(["simulate", str(out / "excitation.toml"), "--T", "2", "--out", str(run), "--no-progress",
                 "--log-encoder-counts", "1048576", "--log-torque-noise", "0.01"]) == 0  # fmt: skip
    log = read_log(run / "log.npz")
    assert log.v is None and log.q.shape == (2001, 3)


# -- bad logs: each a clear error naming the column or joint, nothing written to --out -------------
def _bad_logs(log: Log, tmp: Path) -> list[tuple[str, Path, str]]:
    n = 4000
    t, q, tau, names = log.t[:n].copy(), log.q[:n].copy(), log.tau[:n].copy(), list(log.joint_names)
    cases = []

    def npz(name: str, **arrays) -> Path:
        p = tmp / f"{name}.npz"
        np.savez(p, **{"t": t, "q": q, "tau": tau, "joint_names": np.array(names), **arrays})
        return p

    cases.append(("unknown joint", npz("unknown", joint_names=np.array(names[:2] + ["wrist"])),
                  r"joint 'wrist' is not a joint of arm; its joints: arm_shoulder_pan"))  # fmt: skip
    cases.append(("missing joint", npz("missing", q=q[:, :2], tau=tau[:, :2], joint_names=np.array(names[:2])),
                  r"it has no column for joint 'arm_elbow' of arm"))  # fmt: skip
    bad = q.copy()
    bad[1234, 1] = np.nan
    cases.append(
        ("nan", npz("nan", q=bad), r"column q\.arm_shoulder_lift holds a non-finite value \(nan\) at row 1234")
    )
    bad = tau.copy()
    bad[77, 2] = np.inf
    cases.append(("inf", npz("inf", tau=bad), r"column tau\.arm_elbow holds a non-finite value \(inf\) at row 77"))
    tt = t.copy()
    tt[500] = tt[499]
    cases.append(("duplicated", npz("dup", t=tt), r"the time stamp at row 500 .* is duplicated"))
    tt = t.copy()
    tt[600], tt[601] = tt[601], tt[600]
    cases.append(("backwards", npz("back", t=tt), r"the time stamp at row 601 .* goes back in time"))
    cases.append(("short", npz("short", t=t[:30], q=q[:30], tau=tau[:30]), r"30 samples .* are too short for the"))
    still = q.copy()
    still[:, 0] = 0.25
    cases.append(("still", npz("still", q=still), r"joint 'arm_shoulder_pan' does not move \(it spans 0 rad\)"))
    cases.append(("lengths", npz("len", tau=tau[:-5]), r"tau has shape \(3995, 3\); expected \(4000, 3\)"))
    csv = tmp / "nocol.csv"
    csv.write_text(
        "t,q.arm_shoulder_pan,q.arm_shoulder_lift,q.arm_elbow,tau.arm_shoulder_pan,tau.arm_elbow\n0,0,0,0,0,0\n1,0,0,0,0,0\n"
    )
    cases.append(
        (
            "csv column",
            csv,
            r"nocol\.csv: no column tau\.arm_shoulder_lift \(torque \[N·m\]\) for joint 'arm_shoulder_lift'",
        )
    )
    pickled = tmp / "pickled.npz"
    np.savez(pickled, t=t, q=q, tau=tau, joint_names=np.array([{"a": 1}], dtype=object))
    cases.append(("pickle", pickled, r"pickled\.npz holds pickled objects; ftsmc never loads pickle"))
    cases.append(("format", tmp / "log.txt", r"unknown log format '\.txt'"))
    (tmp / "log.txt").write_text("t q tau\n")
    return cases


def test_bad_logs_are_refused_naming_the_column_or_joint_and_nothing_is_written(arm_log, tmp_path, capsys):
    tmp, nominal, plant, ex, res, log = arm_log
    for what, path, message in _bad_logs(log, tmp_path):
        out = tmp_path / f"out_{what.replace(' ', '_')}"
        code = main(["identify", "--arm", str(tmp / "bare" / "arm.urdf"), "--log", str(path), "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2, what
        assert err.startswith("ftsmc: error: ") and len(err.strip().splitlines()) == 1, (what, err)
        import re

        assert re.search(message, err), (what, err)
        assert not out.exists(), what


# -- every file's numbers ----------------------------------------------------------------------------
def _drake_urdf(tmp_path: Path, rotor: str = "0.0001", gear: str | None = "160") -> Path:
    """The 3-joint arm with Drake's transmission blocks on two joints (as Drake's iiwa14 URDFs carry them)."""
    text = ARM.read_text()
    gear_el = "" if gear is None else f'<drake:gear_ratio value="{gear}"/>'
    trans = (
        f'<transmission name="t1"><type>transmission_interface/SimpleTransmission</type>'
        f'<joint name="arm_shoulder_pan"><hardwareInterface>PositionJointInterface</hardwareInterface></joint>'
        f'<actuator name="m1"><drake:rotor_inertia value="{rotor}"/>{gear_el}</actuator></transmission>'
        '<transmission name="t3"><joint name="arm_elbow"/><actuator name="m3">'
        '<drake:rotor_inertia value="0.0002"/><drake:gear_ratio value="50"/></actuator></transmission>'
    )
    text = text.replace("<robot ", '<robot xmlns:drake="http://drake.mit.edu" ', 1).replace(
        "</robot>", trans + "</robot>"
    )
    out = tmp_path / "drake" / "arm.urdf"
    out.parent.mkdir(exist_ok=True)
    out.write_text(text)
    return out


def test_drake_transmissions_give_the_rotor_inertia_and_tune_says_so(tmp_path):
    urdf = _drake_urdf(tmp_path)
    robot = ftsmc.load_robot(urdf)
    np.testing.assert_allclose(robot.armature, [0.0001 * 160**2, 0.0, 0.0002 * 50**2])
    by = robot.source["joint_dynamics_by_joint"]["armature"]
    assert by == {
        "arm_shoulder_pan": f"{urdf} <transmission> drake:rotor_inertia",
        "arm_elbow": f"{urdf} <transmission> drake:rotor_inertia",
    }
    from ftsmc.compare import nominal_plant_cases

    # "no rotor inertia" only when no source has one: this arm's rotor inertia cases are not left out
    assert "rotor inertia × 2" not in nominal_plant_cases(str(urdf), ["rotor inertia × 2"])
    bare = _bare_arm(tmp_path)
    assert nominal_plant_cases(str(bare.source["urdf"]), ["rotor inertia × 2"]) == {
        "rotor inertia × 2": "the arm's description has no rotor inertia to scale"
    }
    # gear ratio 1 where Drake's default applies; bad values named
    assert ftsmc.load_robot(_drake_urdf(tmp_path, gear=None)).armature[0] == pytest.approx(0.0001)
    with pytest.raises(
        RobotLoadError,
        match=r"<transmission> of joint 'arm_shoulder_pan': drake:gear_ratio value must be a gear ratio in "
        r"\(0, 1e6\); got '-3'",
    ):
        ftsmc.load_robot(_drake_urdf(tmp_path, gear="-3"))
    with pytest.raises(
        RobotLoadError, match=r"drake:rotor_inertia value must be a rotor inertia in \[0, 1e6\) \[kg·m²\]; got 'x'"
    ):
        ftsmc.load_robot(_drake_urdf(tmp_path, rotor="x"))


def test_one_rule_for_which_source_wins(tmp_path):
    """URDF < Drake transmission < SRDF rotor params < MJCF < the arm file's damping/friction (armature adds)
    < [identified]; each joint's number says where it came from."""
    urdf = _drake_urdf(tmp_path)
    srdf = urdf.with_suffix(".srdf")
    srdf.write_text(
        '<robot name="arm"><rotor_params><joint name="arm_elbow" mass="0.001" gear_ratio="10"/></rotor_params></robot>'
    )
    arm = tmp_path / "drake" / "mine.toml"
    arm.write_text(
        'urdf = "arm.urdf"\narmature = {arm_shoulder_lift = 0.01}\ndamping = [0.1, 0.2, 0.3]\n'
        "friction = {arm_elbow = 0.05}\n[identified]\ndamping = {arm_shoulder_pan = 0.7}\n"
    )
    robot = ftsmc.load_robot(arm)
    np.testing.assert_allclose(robot.armature, [2.56, 0.01, 0.1])  # transmission; arm file; SRDF over transmission
    np.testing.assert_allclose(robot.damping, [0.7, 0.2, 0.3])  # identified over the arm file's
    by = robot.source["joint_dynamics_by_joint"]
    assert by["armature"]["arm_elbow"] == f"{srdf} <rotor_params>"
    assert by["damping"]["arm_shoulder_pan"] == f"{arm} [identified]" and by["damping"]["arm_elbow"] == str(arm)
    assert robot.coulomb_friction[2] == 0.05 and by["friction"] == {"arm_elbow": str(arm)}
    arm.write_text('urdf = "arm.urdf"\ndamping = {wrist = 0.1}\n')
    with pytest.raises(RobotLoadError, match=r"mine\.toml: damping names joint 'wrist', which the URDF does not have"):
        ftsmc.load_robot(arm)
    arm.write_text('urdf = "arm.urdf"\nfriction = [0.1, -0.2, 0.3]\n')
    with pytest.raises(RobotLoadError, match=r"friction must be Coulomb joint friction \[N·m\] in \[0, 1e6\)"):
        ftsmc.load_robot(arm)


def test_a_payload_is_fitted_with_the_joints_and_its_arm_file_carries_it(arm_log, tmp_path, capsys):
    """A 1 kg point mass 5 cm along x of the arm's tool frame, unknown to the identifying side: its mass and
    centre come out within their intervals, the joints' values still within the bars, and the arm file's
    [identified.payload] gives the loaded robot the payload's mass."""
    tmp, nominal, plant, ex, res, log = arm_log
    frame = nominal.end_effector
    model = plant.model.copy()
    f = model.frames[nominal.end_effector_id]
    import pinocchio as pin

    model.inertias[f.parentJoint] = model.inertias[f.parentJoint] + f.placement.act(
        pin.Inertia(1.0, np.array([0.05, 0.0, 0.0]), np.zeros((3, 3)))
    )
    loaded = ftsmc.Robot(model, "loaded", dict(plant.source), plant.end_effector)
    run = ftsmc.simulate(
        loaded, ftsmc.ComputedTorque(nominal, kp=2500.0, kd=100.0), ex.reference, ex.q0, T=20.0, dt=1e-3
    )
    path = measured(run, torque_noise=0.02, seed=8).save(tmp_path / "loaded.npz")
    out = tmp_path / "ident"
    assert main(["identify", "--arm", str(tmp / "bare" / "arm.urdf"), "--log", str(path), "--out", str(out),
                 "--fit", "payload"]) == 0  # fmt: skip
    assert f"payload at {frame}: " in capsys.readouterr().out
    data = json.loads((out / "identified.json").read_text())
    pl = data["payload"]
    assert abs(pl["mass"] - 1.0) <= max(pl["mass_interval95"], 0.0) + 0.005 and abs(pl["mass"] - 1.0) < 0.02
    assert np.all(np.abs(np.array(pl["com"]) - [0.05, 0.0, 0.0]) < 0.005)
    for key, bar in BARS.items():
        est = np.array(data["estimate"][key])
        assert np.all(np.abs(est - TRUE[key]) / TRUE[key] <= bar), key
    robot = ftsmc.load_robot(out / "arm.toml")
    assert robot.total_mass() == pytest.approx(nominal.total_mass() + pl["mass"])
    assert robot.joint_dynamics()["sources"]["payload"] == f"{out / 'arm.toml'} [identified.payload]"
    # no payload where the frame carries none: the mass comes out ≈ 0 or is refused, never invented
    code = main(["identify", "--arm", str(tmp / "bare" / "arm.urdf"), "--log", str(log.save(tmp_path / "plain.npz")),
                 "--out", str(tmp_path / "none"), "--fit", "payload"])  # fmt: skip
    if code == 0:
        m = json.loads((tmp_path / "none" / "identified.json").read_text())["payload"]
        assert m["mass"] < 0.01
    else:
        assert "the logs do not show one there" in capsys.readouterr().err
    assert (
        main(["identify", "--arm", str(ARM), "--log", str(path), "--out", str(tmp_path / "x"), "--frame", frame]) == 2
    )
    assert "--frame names the payload's frame: give it with --fit payload" in capsys.readouterr().err
