"""A user's own arm as robot descriptions are laid out: ROS packages found without package_dirs,
continuous joints end to end, meshes only for viewing, and replays of a moved description."""

import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ftsmc
from ftsmc.robots import find_package, missing_meshes
from ftsmc.viz import meshcat as mc


def _stl(path: Path, size: float = 0.05) -> None:
    """A binary STL tetrahedron."""
    v = np.array([[0, 0, 0], [size, 0, 0], [0, size, 0], [0, 0, size]], dtype=np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(b"ftsmc test mesh".ljust(80, b" ") + struct.pack("<I", len(faces)))
        for f in faces:
            fh.write(struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v[i]) for i in f) + b"\0\0")


_INERTIAL = (
    '<inertial><origin xyz="0 0 {z}"/><mass value="{m}"/><inertia ixx="{i}" iyy="{i}" izz="{i}" '
    'ixy="0" ixz="0" iyz="0"/></inertial>'
)


def _link(name, mesh=None, m=1.0, z=0.15):
    vis = f'<visual><geometry><mesh filename="{mesh}"/></geometry></visual>' if mesh else ""
    return f'<link name="{name}">{_INERTIAL.format(z=z, m=m, i=0.02 * m)}{vis}</link>'


def _joint(name, jtype, parent, child, axis="0 0 1", z=0.3, extra=""):
    lim = '<limit effort="50" velocity="3" lower="-2.8" upper="2.8"/>' if jtype in ("revolute", "prismatic") else ""
    return (
        f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0 {z}"/><axis xyz="{axis}"/>{lim}{extra}</joint>'
    )


def make_ros_tree(root: Path) -> Path:
    """A workspace as a user checks it out: ``ws/src/my_arm_description-main`` (folder name not the
    package name) with package.xml, meshes/*.STL, the URDF 5 levels deep, and a sibling package
    ``my_gripper`` whose mesh the URDF also uses. Joints: continuous, revolute, continuous,
    revolute, then a fixed camera frame. Returns the URDF path."""
    src = root / "ws" / "src"
    arm = src / "my_arm_description-main"
    (arm / "package.xml").parent.mkdir(parents=True)
    (arm / "package.xml").write_text(
        "<package format='2'><name>my_arm_description</name><version>1.0.0</version></package>"
    )
    grip = src / "my_gripper"
    grip.mkdir()
    (grip / "package.xml").write_text("<package><name>my_gripper</name></package>")
    for i in range(5):
        _stl(arm / "meshes" / f"link{i}.STL")
    _stl(grip / "meshes" / "finger.stl")
    urdf = arm / "robots" / "arm" / "v1" / "urdf" / "generated" / "my_arm.urdf"
    urdf.parent.mkdir(parents=True)
    links = [_link("base_link", "package://my_arm_description/meshes/link0.STL", z=0.0)]
    links += [_link(f"link{i}", f"package://my_arm_description/meshes/link{i}.STL") for i in range(1, 4)]
    links += [_link("tool_link", "package://my_gripper/meshes/finger.stl", m=0.3, z=0.05), '<link name="camera_link"/>']
    joints = [
        _joint("j1", "continuous", "base_link", "link1", z=0.1),
        _joint("j2", "revolute", "link1", "link2", axis="0 1 0"),
        _joint("j3", "continuous", "link2", "link3", axis="0 1 0"),
        _joint("j4", "revolute", "link3", "tool_link", axis="0 0 1"),
        _joint("camera_joint", "fixed", "tool_link", "camera_link", z=0.05),
    ]
    urdf.write_text(f'<?xml version="1.0"?><robot name="my_arm">{"".join(links)}{"".join(joints)}</robot>')
    return urdf


@pytest.fixture
def ros_arm(tmp_path):
    return make_ros_tree(tmp_path)


def test_ros_package_tree_loads_simulates_and_records(ros_arm, tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    robot = ftsmc.load_robot(ros_arm)  # no package_dirs
    assert (robot.nq, robot.nv) == (6, 4) and robot.continuous_joints == ["j1", "j3"]
    assert robot.end_effector == "tool_link"  # the last joint's child link, not the camera frame
    assert missing_meshes(ros_arm) == []
    folder, _ = find_package("my_arm_description", ros_arm)
    assert folder.name == "my_arm_description-main"  # found by package.xml's <name>
    assert find_package("my_gripper", ros_arm)[0].name == "my_gripper"  # a sibling package
    plant = robot.perturbed(mass_scale=1.2, payload=0.5)
    ref = ftsmc.Sinusoid(offset=[3.5, 0.2, -0.3, 0.1], amplitude=[0.3] * 4, frequency=0.5)
    res = ftsmc.simulate(plant, ftsmc.ANFNFSMC(robot, adaptation_rate=10.0), ref, [3.7, 0.3, -0.2, 0.0], T=1.0, dt=1e-3)
    assert res.q.shape == (1001, 4) and np.abs(res.e[-1]).max() < 0.05
    assert res.q[:, 0].min() > 3.0  # angles stay unwrapped, in rad
    geom, missing = robot.visuals()
    assert missing == [] and geom.ngeoms == 5
    window = mc.build_scene(res, robot, fps=10)[0]
    assert sum(1 for p in window.objects if "ftsmc" in p) >= 5


def test_continuous_joints_equal_revolute_ones(tmp_path):
    """The same arm with its continuous joints declared revolute: bitwise the same run."""
    share = ftsmc.robots._erd_share()
    cont = share / "example-robot-data/robots/double_pendulum_description/urdf/double_pendulum_continuous.urdf"
    text = cont.read_text()
    rev = re.sub(
        r'(<joint[^>]*)type="continuous"([^>]*>)',
        r'\1type="revolute"\2<limit lower="-100" upper="100" effort="100" velocity="100"/>',
        text,
    )
    (tmp_path / "rev.urdf").write_text(rev)
    a, b = ftsmc.load_robot(cont), ftsmc.load_robot(tmp_path / "rev.urdf")
    assert (a.nq, a.nv, b.nq, b.nv) == (4, 2, 2, 2)
    ref = ftsmc.Sinusoid(offset=[3.3, 0.5], amplitude=[0.3, 0.3], frequency=0.5)  # beyond pi: unwrapped angles
    for kind in ("anfnfsmc", "controller2", "controller3"):  # Controller 1 with the paper's bound diverges here
        ra = ftsmc.simulate(a.perturbed(1.1), ftsmc.make_controller(kind, a), ref, [3.5, 0.3], T=0.5, dt=1e-3)
        rb = ftsmc.simulate(b.perturbed(1.1), ftsmc.make_controller(kind, b), ref, [3.5, 0.3], T=0.5, dt=1e-3)
        np.testing.assert_allclose(ra.q, rb.q, rtol=0, atol=1e-12)
    # the mapping is Pinocchio's integrate from the neutral configuration
    th = np.array([3.5, -2.0])
    np.testing.assert_allclose(a.configuration(th), pin.integrate(a.model, pin.neutral(a.model), th), atol=1e-15)
    np.testing.assert_allclose(a.angles(a.configuration(th)), [3.5 - 2 * np.pi, -2.0], atol=1e-12)


def test_erd_kinova_by_path_with_continuous_joints(tmp_path):
    path = ftsmc.robots._erd_share() / "example-robot-data/robots/kinova_description/robots/kinova.urdf"
    robot = ftsmc.load_robot(path)
    assert (robot.nq, robot.nv) == (9, 6) and len(robot.continuous_joints) == 3
    n = robot.nv
    res = ftsmc.simulate(
        robot.perturbed(1.1, 0.3),
        ftsmc.ANFNFSMC(robot, adaptation_rate=10.0),
        ftsmc.Sinusoid(offset=[0.5] * n, amplitude=[0.3] * n, frequency=0.5),
        np.full(n, 0.6),
        T=0.5,
        dt=1e-3,
    )
    assert np.all(np.isfinite(res.q)) and res.meta["joint_names"] == robot.joint_names
    assert mc.robot_of(res).nq == 9


def test_package_search_order_and_errors(ros_arm, tmp_path, monkeypatch):
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    lone = elsewhere / "lone.urdf"
    lone.write_text(ros_arm.read_text())
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    miss = missing_meshes(lone)
    assert len(miss) == 5
    assert re.match(
        r"package://my_arm_description/meshes/link0.STL: package 'my_arm_description' not found "
        r"\(searched: .*elsewhere, ",
        miss[0],
    )
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws" / "src"))
    assert missing_meshes(lone) == []
    # explicit package_dirs come first: a second copy of the package there wins
    copy = tmp_path / "override" / "my_arm_description"
    _stl(copy / "meshes" / "link0.STL")
    assert find_package("my_arm_description", lone, [tmp_path / "override"])[0] == copy
    # ament: PREFIX/share/NAME
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    prefix = tmp_path / "install"
    _stl(prefix / "share" / "my_gripper" / "meshes" / "finger.stl")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    assert find_package("my_gripper", lone)[0] == prefix / "share" / "my_gripper"


def test_missing_meshes_never_block_simulation(ros_arm):
    for stl in (ros_arm.parents[5] / "meshes").glob("link[12].STL"):
        stl.unlink()
    robot = ftsmc.load_robot(ros_arm)
    res = ftsmc.simulate(robot, ftsmc.ComputedTorque(robot), ftsmc.Constant([0.1] * 4), [0.0] * 4, T=0.1, dt=1e-3)
    geom, missing = robot.visuals()
    assert geom.ngeoms == 3 and len(missing) == 2 and "link1.STL does not exist" in missing[0]
    with pytest.warns(ftsmc.MissingMeshWarning, match=r"2 mesh\(es\) of .* not found, drawing the rest: .*link1.STL"):
        assert len(mc.build_scene(res, robot, fps=10)[0].objects) > 0
    with pytest.warns(ftsmc.MissingMeshWarning) as seen:  # in Python (the notebooks) as on the CLI
        mc.Replay(res, robot=robot, fps=10)
    assert seen[0].filename == __file__  # pointing at the caller's line


def _joint_urdf(tmp_path, joints_xml, links=("a", "b", "c")):
    body = "".join(_link(n) for n in links) + joints_xml
    p = tmp_path / "x.urdf"
    p.write_text(f'<robot name="x">{body}</robot>')
    return p


def test_floating_planar_and_mimic_joints_are_refused_by_name(tmp_path):
    p = _joint_urdf(tmp_path, _joint("free", "floating", "a", "b") + _joint("j", "revolute", "b", "c"))
    with pytest.raises(ftsmc.RobotLoadError, match=r"joint 'free' is of type 'floating'; ftsmc simulates fixed-base"):
        ftsmc.load_robot(p)
    p = _joint_urdf(
        tmp_path,
        _joint("j1", "revolute", "a", "b")
        + _joint("j2", "revolute", "b", "c", extra='<mimic joint="j1" multiplier="1"/>'),
    )
    with pytest.raises(
        ftsmc.RobotLoadError,
        match=r"joint 'j2' mimics joint 'j1'; mimic joints are not supported: "
        r"lock it \(lock_joints = \['j2'\]\)",
    ):
        ftsmc.load_robot(p)
    assert ftsmc.load_robot(p, lock_joints=["j2"]).nv == 1
    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    with pytest.raises(ftsmc.RobotLoadError, match=r"joint 'base' is a JointModelFreeFlyer \(nq = 7, nv = 6\)"):
        ftsmc.Robot(model, "ff")


def test_lock_joints_at_an_angle(ros_arm):
    full = ftsmc.load_robot(ros_arm)
    locked = ftsmc.load_robot(ros_arm, lock_joints={"j1": 0.7, "j2": -0.4})
    assert locked.joint_names == ["j3", "j4"] and locked.source["locked_joints"] == {"j1": 0.7, "j2": -0.4}
    # gravity on j3, j4 of the reduced arm = that of the full arm at j1 = 0.7, j2 = -0.4
    np.testing.assert_allclose(locked.gravity([0.3, 0.2]), full.gravity([0.7, -0.4, 0.3, 0.2])[2:], atol=1e-12)
    with pytest.raises(ftsmc.UnknownNameError, match=r"unknown joint 'j9'; choose one of: j1, j2, j3, j4"):
        ftsmc.load_robot(ros_arm, lock_joints=["j9"])


def test_scenario_and_cli_robot_keys_and_replay_of_a_moved_description(ros_arm, tmp_path):
    scn = ftsmc.Scenario(
        robot=str(ros_arm),
        q0=[0.1, 0.2],
        lock_joints={"j1": 0.5, "j3": 0.0},
        ee_frame="link2",
        reference={"kind": "constant", "value": [0.2, 0.1]},
        disturbance={"kind": "none"},
        payload=0.5,
        T=0.2,
        dt=1e-3,
    )
    back = ftsmc.Scenario.from_toml(scn.to_toml())
    assert back == scn and back.robots()[0].end_effector == "link2"
    with pytest.raises(ftsmc.ScenarioError, match=r"lock_joints.j1: expected a finite angle \[rad\], got 'x'"):
        scn.replace(lock_joints={"j1": "x"})
    with pytest.raises(ftsmc.ScenarioError, match=r"package_dirs\[0\]: expected an existing folder"):
        scn.replace(package_dirs=[str(tmp_path / "nope")])
    env = {**os.environ, "MPLBACKEND": "Agg"}
    env.pop("ROS_PACKAGE_PATH", None)

    def run(*args):
        return subprocess.run(
            [sys.executable, "-m", "ftsmc.cli", *args], capture_output=True, text=True, env=env, timeout=300
        )

    out = tmp_path / "run"
    p = run(
        "simulate",
        "--robot",
        str(ros_arm),
        "--lock-joint",
        "j2=0.3",
        "--ee-frame",
        "link3",
        "--payload",
        "0.2",
        "--T",
        "0.3",
        "--out",
        str(out),
        "--no-progress",
    )
    assert p.returncode == 0, p.stderr
    res = ftsmc.Result.load(out / "run.npz")
    assert res.nv == 3 and res.meta["joint_names"] == ["j1", "j3", "j4"]
    assert run("replay", str(out / "run.npz"), "--html", str(tmp_path / "a.html")).returncode == 0
    moved = tmp_path / "moved"
    (tmp_path / "ws").rename(moved)
    p = run("replay", str(out / "run.npz"), "--html", str(tmp_path / "b.html"))
    assert p.returncode == 2 and "is gone (moved or renamed); point to it with --robot PATH" in p.stderr
    new_urdf = moved / ros_arm.relative_to(tmp_path / "ws")
    p = run("replay", str(out / "run.npz"), "--html", str(tmp_path / "b.html"), "--robot", str(new_urdf))
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "b.html").stat().st_size > 100_000 and "warning" not in p.stderr
    p = run("replay", str(out / "run.npz"), "--html", str(tmp_path / "c.html"), "--robot", "ur5")
    assert (
        p.returncode == 2
        and "ur5 has no joint 'j2', which the run locked; the run's joints are ['j1', 'j3', 'j4']" in p.stderr
    )
    p = run(
        "replay",
        str(out / "run.npz"),
        "--html",
        str(tmp_path / "c.html"),
        "--robot",
        "ur5",
        "--lock-joint",
        "wrist_3_joint",
    )
    assert p.returncode == 2 and "has 5 joints but the run has 3" in p.stderr


def test_a_robot_folder_with_its_sidecar(ros_arm):
    """NAME.toml beside NAME.urdf: what URDF cannot hold, the same convention as robots/two_link/."""
    side = ros_arm.with_suffix(".toml")
    side.write_text(
        'armature = [0.1, 0.2, 0.3]\ngravity = 3.7\nend_effector = "link3"\nlock_joints = {j4 = 0.5}\n'
        'nominal_masses = [0.8, 0.8, 0.8]\n[closed_form]\nnote = "mine"\n'
    )
    plant, nominal = ftsmc.load_robot(ros_arm), ftsmc.load_robot(ros_arm, nominal=True)
    assert plant.joint_names == ["j1", "j2", "j3"] and plant.end_effector == "link3"
    np.testing.assert_array_equal(plant.model.armature, [0.1, 0.2, 0.3])
    assert plant.model.gravity.linear[2] == -3.7
    assert nominal.name == "my_arm (nominal)" and nominal.total_mass() == pytest.approx(2.4)
    assert plant.total_mass() == pytest.approx(3.3)  # links 1-3 and the tool (welded beyond the locked j4)
    scn = ftsmc.Scenario(
        robot=str(ros_arm),
        q0=[0.0, 0.1, 0.2],
        reference={"kind": "constant", "value": [0, 0, 0]},
        disturbance={"kind": "none"},
        T=0.1,
        dt=1e-3,
    )
    p, n = scn.robots()
    assert n.total_mass() == pytest.approx(2.4) and p.total_mass() == pytest.approx(3.3)
    side.write_text("armatur = [0.1]\n")
    with pytest.raises(
        ftsmc.RobotLoadError,
        match=r"my_arm.toml: unknown key 'armatur'; valid keys: armature, "
        r"closed_form, damping, end_effector, friction, gravity, identified, joint_stiffness, lock_joints, mjcf, "
        r"nominal_masses",
    ):
        ftsmc.load_robot(ros_arm)
    side.write_text("armature = [0.1]\n")
    with pytest.raises(ftsmc.RobotLoadError, match=r"my_arm.toml: armature has 1 values for 4 joints"):
        ftsmc.load_robot(ros_arm)


def test_an_arm_file_adds_what_a_description_it_cannot_write_beside_lacks(ros_arm, tmp_path):
    """ARM.toml names a URDF (relative to itself) or a robot and holds sidecar keys: its keys replace
    the URDF's own sidecar's one by one; the robot is named after the file, rebuilt from its source,
    and a scenario and compare's arm label take the file as they take a URDF."""
    ros_arm.with_suffix(".toml").write_text("gravity = 3.7\narmature = [1.0, 1.0, 1.0, 1.0]\n")
    folder = tmp_path / "arms"
    folder.mkdir()
    arm = folder / "heavy_rotors.toml"
    arm.write_text(f'urdf = "{os.path.relpath(ros_arm, folder)}"\narmature = [0.5, 0.25, 0.125, 0.0625]\n')
    bare = ftsmc.load_robot(ros_arm)
    robot = ftsmc.load_robot(arm)
    assert robot.name == "heavy_rotors" and robot.source["arm_file"] == str(arm.resolve())
    np.testing.assert_array_equal(robot.model.armature, [0.5, 0.25, 0.125, 0.0625])  # the file's
    assert robot.model.gravity.linear[2] == -3.7  # the sidecar's key the file does not replace
    q = np.array([0.3, -0.2, 0.4, 0.1])
    np.testing.assert_allclose(
        np.diag(robot.mass_matrix(q)) - np.diag(bare.mass_matrix(q)), [-0.5, -0.75, -0.875, -0.9375], atol=1e-12
    )
    rebuilt = ftsmc.robots.robot_from_source(robot.source)
    np.testing.assert_array_equal(rebuilt.model.armature, robot.model.armature)
    # a named robot: its own locked joints and tool frame, the rotor inertia on M's diagonal
    named = tmp_path / "ur5_rotors.toml"
    named.write_text('urdf = "ur5"\narmature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n')
    ur5, ur5r = ftsmc.load_robot("ur5"), ftsmc.load_robot(named)
    assert ur5r.end_effector == ur5.end_effector and ur5r.joint_names == ur5.joint_names
    h = ur5.home()
    np.testing.assert_allclose(ur5r.mass_matrix(h) - ur5.mass_matrix(h), 0.1 * np.eye(6), atol=1e-12)
    panda = tmp_path / "panda_rotors.toml"
    panda.write_text('urdf = "panda"\narmature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n')
    assert ftsmc.load_robot(panda).joint_names == ftsmc.load_robot("panda").joint_names  # fingers locked
    scn = ftsmc.Scenario(robot=str(named), reference={"kind": "constant", "value": list(h)}, T=0.01, dt=1e-3)
    plant, nominal = scn.robots()
    np.testing.assert_array_equal(plant.model.armature, [0.1] * 6)
    np.testing.assert_array_equal(nominal.model.armature, [0.1] * 6)
    assert ftsmc.compare.arm_label(str(named)) == "ur5_rotors"
    (case,) = ftsmc.compare.scenarios([str(named)], ["nominal"], {"ANFNFSMC": ("anfnfsmc", {})})
    assert case.name == "ur5_rotors | nominal | ANFNFSMC" and case.torque_limit == "urdf"
    np.testing.assert_array_equal(case.robots()[0].model.armature, [0.1] * 6)
    # what is wrong with the file, named with the file
    keys = (
        "armature, closed_form, damping, end_effector, friction, gravity, identified, joint_stiffness, lock_joints, "
        "mjcf, nominal_masses, srdf, urdf"
    )
    for text, message in (
        (
            "armature = [0.1]\n",
            r"ur5_rotors.toml: an arm file needs urdf = a robot name \(.*\) or a path to a .urdf file$",
        ),
        ('urdf = "nowhere.urdf"\n', r"ur5_rotors.toml: its URDF .*nowhere.urdf is not found"),
        ('urdf = "ur5.xml"\n', r"ur5_rotors.toml: urdf must name a robot or a .urdf file; got 'ur5.xml'"),
        ('urdf = "ur5"\nrotors = 1\n', rf"ur5_rotors.toml: unknown key 'rotors'; valid keys: {keys}$"),
        ('urdf = "ur5"\narmature = [0.1, 0.1]\n', r"ur5_rotors.toml: armature has 2 values for 6 joints"),
        ('urdf = "ur5"\narmature = [-0.1, 0, 0, 0, 0, 0]\n', r"ur5_rotors.toml: armature must be rotor inertias"),
        ("urdf = [\n", r"malformed robot extras .*ur5_rotors.toml"),
    ):
        named.write_text(text)
        with pytest.raises(ftsmc.RobotLoadError, match=message):
            ftsmc.load_robot(named)
    with pytest.raises(ftsmc.RobotLoadError, match=r"arm file not found: .*absent.toml"):
        ftsmc.load_robot(tmp_path / "absent.toml")
    # the one the docs use: the xArm7 with MuJoCo Menagerie's rotor inertia
    xarm = ftsmc.load_robot(Path(__file__).parents[1] / "examples" / "arms" / "xarm7_rotor_inertia.toml")
    assert xarm.joint_names == ftsmc.load_robot("xarm7").joint_names
    np.testing.assert_array_equal(xarm.model.armature, [0.1] * 7)
