"""The plant is the description (URDF damping and friction, rotor inertia from an SRDF, a sidecar, an arm
file or ftsmc's motors file of a named arm), and MuJoCo as a second plant: the two engines agree on the
same plant, and a user's MJCF runs with its servos replaced by torque motors."""

import shutil
from pathlib import Path

import numpy as np
import pytest
import reference_loop

import ftsmc
from ftsmc.errors import ParameterError, RobotLoadError
from ftsmc.options import ENGINES, RunOptions
from ftsmc.robots.loading import _named

mujoco = pytest.importorskip("mujoco")

DATA = Path(__file__).resolve().parent / "data" / "mjcf_arm"


def _on_reference(*args, **kw):
    old = ENGINES["pinocchio"]
    ENGINES["pinocchio"] = reference_loop.ENGINE
    try:
        return ftsmc.simulate(*args, **kw)
    finally:
        ENGINES["pinocchio"] = old


def _run(name, engine="pinocchio", T=1.0, dt=1e-3, **kw):
    plant, nominal = ftsmc.load_robot(name), ftsmc.load_robot(name, nominal=True)
    ref = ftsmc.Quintic(start=plant.home(), goal=plant.within_limits(plant.home() + 0.2), duration=0.6 * T)
    ctrl = ftsmc.ANFNFSMC(nominal, adaptation_rate=10.0)
    return ftsmc.simulate(plant, ctrl, ref, q0=plant.home() + 0.05, T=T, dt=dt, engine=engine, **kw)


# -- the seam ---------------------------------------------------------------------------------------
def test_an_engine_registered_under_a_new_name_runs_with_no_other_change(monkeypatch):
    """Issue 44: an engine is one object with ``run(batch, progress, threads, on_diverged)``, registered under a
    name; registering one (here the tests' reference loop as "reference") is all it takes for a run to name it,
    and the run on it is the compiled loop's to the bit. A name not registered is refused naming those that are."""
    from ftsmc.options import register_engine

    monkeypatch.setitem(ENGINES, "reference", None)  # the registry is restored after the test
    assert register_engine("reference", reference_loop.ENGINE) is reference_loop.ENGINE
    a, b = _run("ur5", engine="reference", T=0.05), _run("ur5", T=0.05)
    for field in ("q", "dq", "tau", "xc", "s"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert a.meta["engine"] == "reference"
    with pytest.raises(
        ftsmc.ParameterError, match="engine must be one of 'pinocchio', 'mujoco', 'flexible', 'reference'"
    ):
        _run("ur5", engine="bogus", T=0.05)


def test_an_engines_options_are_checked_by_the_engine_registered_under_its_name(monkeypatch, tmp_path, capsys):
    """Issue 44: options.py spells no engine's name: ``RunOptions.<name>`` is checked by the engine registered
    under ``name`` (its ``check_options``), given only with that engine, and the plant line's words after the
    engine's name are the engine's ``describe``."""
    from ftsmc.cli import main
    from ftsmc.plants.flexible import FlexibleEngine

    seen = []

    class Strict(FlexibleEngine):
        @staticmethod
        def check_options(table):
            seen.append(dict(table))
            raise ParameterError("flexible.joint_stiffness", "be what this engine accepts", table["joint_stiffness"])

    monkeypatch.setitem(ENGINES, "flexible", Strict())
    with pytest.raises(ParameterError, match=r"flexible.joint_stiffness must be what this engine accepts; got 5"):
        RunOptions(engine="flexible", flexible={"joint_stiffness": 5})
    assert seen == [{"joint_stiffness": 5}]
    with pytest.raises(ParameterError, match=r'flexible must be given only with engine = "flexible"'):
        RunOptions(engine="pinocchio", flexible={"joint_stiffness": 5})
    assert len(seen) == 1  # refused before the engine's check
    monkeypatch.undo()
    args = ["simulate", "--robot", "ur5", "--T", "0.02", "--no-progress", "--out", str(tmp_path / "run")]
    assert main([*args, "--engine", "mujoco", "--integrator", "implicitfast"]) == 0
    assert "plant: mujoco (implicitfast)" in capsys.readouterr().out


# -- the description acts on the plant -------------------------------------------------------------
def test_a_urdfs_damping_and_friction_act_on_the_plant_and_the_run_says_so():
    """xarm7.urdf declares damping 10/10/5/5/5/2/2 and friction 1: the plant shows them, the loop applies
    −D q̇ − F tanh(q̇/ε) (the reference loop, written plainly, gives the same run to the bit), and the
    run's meta names each and its source; the bare arm is the rigid bodies alone."""
    robot = ftsmc.load_robot("xarm7")
    np.testing.assert_array_equal(robot.damping, [10, 10, 5, 5, 5, 2, 2])
    np.testing.assert_array_equal(robot.coulomb_friction, np.ones(7))
    assert "damping 2–10 N·m·s/rad" in repr(robot) and "friction 1 N·m" in repr(robot)
    # ε makes the smoothed friction stop the joint near rest with the time constant FRICTION_TIME_CONSTANT
    Mii = np.diag(robot.mass_matrix(robot.home()))
    np.testing.assert_allclose(robot.coulomb_friction / robot.friction_smoothing() / Mii, 1 / 0.02, rtol=1e-12)
    nominal = ftsmc.load_robot("xarm7")
    ref = ftsmc.Quintic(start=robot.home(), goal=robot.home() + 0.1, duration=0.1)
    args = (robot, ftsmc.ANFNFSMC(nominal), ref)
    kw = dict(q0=robot.home() + 0.02, T=0.2, dt=1e-3, friction={"viscous": 0.3, "coulomb": 0.2, "smoothing": 0.05})
    a, b = _on_reference(*args, **kw), ftsmc.simulate(*args, **kw)
    for field in ("q", "dq", "tau", "xc"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    jd = b.meta["joint_dynamics"]
    assert jd["damping"] == [10, 10, 5, 5, 5, 2, 2] and jd["friction"] == [1.0] * 7
    assert jd["sources"]["damping"].endswith("xarm7.urdf <dynamics damping>")
    assert jd["sources"]["armature"].endswith("motors/xarm7.toml")
    bare = ftsmc.load_robot("xarm7_bare")
    assert not np.any(bare.damping) and not np.any(bare.coulomb_friction) and not np.any(bare.armature)
    c = ftsmc.simulate(bare, ftsmc.ANFNFSMC(ftsmc.load_robot("xarm7_bare")), ref, **{**kw, "dt": 1e-4, "T": 0.05})
    assert c.meta["joint_dynamics"]["sources"] == {}


def test_named_arms_carry_their_motors_and_the_bare_arm_does_not():
    """panda and xarm7 carry MuJoCo Menagerie's 0.1 kg·m² per joint on M's diagonal; NAME_bare is the URDF
    alone, as ftsmc ran it before; the UR5 is as its URDF ships."""
    rng = np.random.default_rng(0)
    for name in ("panda", "xarm7"):
        full, bare = ftsmc.load_robot(name), ftsmc.load_robot(name + "_bare")
        for _ in range(3):
            q = full.within_limits(rng.uniform(-1, 1, full.nv))
            np.testing.assert_allclose(full.mass_matrix(q) - bare.mass_matrix(q), 0.1 * np.eye(7), atol=1e-12)
        rebuilt = ftsmc.robots.robot_from_source(full.source)
        np.testing.assert_array_equal(rebuilt.armature, full.armature)
        assert ftsmc.robots.robot_from_source(bare.source).armature.sum() == 0
    assert not np.any(ftsmc.load_robot("ur5").armature)
    assert "panda_bare" in ftsmc.robot_names() and "xarm7_bare" in ftsmc.robot_names()


def _panda_copy(tmp_path):
    urdf = _named("panda")[0]
    folder = tmp_path / "panda_description"
    (folder / "urdf").mkdir(parents=True)
    (folder / "srdf").mkdir()
    dest = folder / "urdf" / "panda.urdf"
    shutil.copyfile(urdf, dest)
    return dest, folder / "srdf" / "panda.srdf"


def test_a_panda_from_an_srdf_with_rotor_params_gets_them_summed_with_a_sidecar(tmp_path):
    """Pinocchio's convention: armature = rotor inertia × gear ratio² from the SRDF's <rotor_params>
    (found as ../srdf/NAME.srdf, as example-robot-data lays descriptions out); a sidecar's armature adds to
    it, by joint name; an SRDF naming a joint the URDF lacks is refused with the file and the joint."""
    urdf, srdf = _panda_copy(tmp_path)
    joints = "".join(f'<joint name="panda_joint{k}" mass="{1e-5 * k}" gear_ratio="100"/>' for k in range(1, 8))
    srdf.write_text(f'<?xml version="1.0"?><robot name="panda"><rotor_params>{joints}</rotor_params></robot>')
    robot = ftsmc.load_robot(urdf, lock_joints=["panda_finger_joint1", "panda_finger_joint2"])
    np.testing.assert_allclose(robot.armature, [0.1 * k for k in range(1, 8)], rtol=1e-12)
    assert robot.source["joint_dynamics"]["armature"] == f"{srdf} <rotor_params>"
    urdf.with_suffix(".toml").write_text(
        'lock_joints = ["panda_finger_joint1", "panda_finger_joint2"]\narmature = { panda_joint7 = 0.05 }\n'
    )
    summed = ftsmc.load_robot(urdf)
    np.testing.assert_allclose(summed.armature, [0.1 * k for k in range(1, 7)] + [0.75], rtol=1e-12)
    assert summed.source["joint_dynamics"]["armature"] == f"{srdf} <rotor_params> + {urdf.with_suffix('.toml')}"
    srdf.write_text(
        '<robot name="panda"><rotor_params><joint name="elbow" mass="1" gear_ratio="2"/></rotor_params></robot>'
    )
    with pytest.raises(
        RobotLoadError, match=r"panda\.srdf: <rotor_params> names joint 'elbow', which the URDF does not have"
    ):
        ftsmc.load_robot(urdf)
    srdf.write_text(
        '<robot name="panda"><rotor_params><joint name="panda_joint1" mass="1" gear_ratio="0"/></rotor_params></robot>'
    )
    with pytest.raises(
        RobotLoadError, match=r"joint 'panda_joint1': gear_ratio must be a gear ratio in \(0, 1e6\); got '0'"
    ):
        ftsmc.load_robot(urdf)


def test_an_arm_files_armature_counts_the_urdfs_joints_when_one_is_locked(tmp_path):
    """Issue 36, defect 2: seven values for the xArm7 with joint7 locked are the URDF's seven joints (the
    locked one's dropped), not an error; a table names joints; a count that fits neither is refused."""
    arm = tmp_path / "x.toml"
    arm.write_text('urdf = "xarm7"\narmature = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]\n')
    robot = ftsmc.load_robot(arm, lock_joints=["joint7"])
    np.testing.assert_allclose(robot.armature, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    arm.write_text('urdf = "xarm7"\narmature = [0.1, 0.2, 0.3]\n')
    with pytest.raises(RobotLoadError, match=r"x\.toml: armature has 3 values for 7 joints; give 7"):
        ftsmc.load_robot(arm)
    arm.write_text('urdf = "xarm7"\narmature = { joint9 = 0.1 }\n')
    with pytest.raises(RobotLoadError, match=r"armature names joint 'joint9', which the URDF does not have"):
        ftsmc.load_robot(arm)
    arm.write_text('urdf = "xarm7"\narmature = [1e300, 0, 0, 0, 0, 0, 0]\n')
    with pytest.raises(RobotLoadError, match=r"armature must be rotor inertias \[kg·m²\] in \[0, 1e6\)"):
        ftsmc.load_robot(arm)


def test_stiff_damping_on_a_light_joint_is_refused_with_the_step_that_resolves_it(tmp_path):
    """The xArm7's wrist without its rotor inertia: 2 N·m·s/rad on 1.4e-4 kg·m² is beyond RK4's stability
    at 1 ms; the run is refused, naming the joint and the dt, and runs at that dt."""
    arm = tmp_path / "no_rotors.toml"
    arm.write_text('urdf = "xarm7"\narmature = [0, 0, 0, 0, 0, 0, 0]\n')
    robot = ftsmc.load_robot(arm)
    ref = ftsmc.Quintic(start=robot.home(), goal=robot.home() + 0.1, duration=0.05)
    ctrl = ftsmc.make_controller("computed_torque", robot)
    msg = (
        r"dt must be <= 0\.000189 s for RK4 to step through the plant's joint damping: joint7 has 2 N·m·s/rad "
        r"\(and 1 N·m of friction\) on an inertia of 0\.00014 kg·m² \(rotor 0\), a decay rate of 1\.47e\+04 1/s"
    )
    with pytest.raises(ParameterError, match=msg):
        ftsmc.simulate(robot, ctrl, ref, q0=robot.home(), T=0.1, dt=1e-3)
    res = ftsmc.simulate(robot, ctrl, ref, q0=robot.home(), T=0.1, dt=1e-4)
    assert np.all(np.isfinite(res.q)) and np.abs(res.dq).max() < 10.0


def test_model_error_fields_act_on_the_plant_only():
    """armature_scale, armature, damping_scale, friction_scale (issue 36): the plant's, not the law's."""
    scn = ftsmc.Scenario(robot="xarm7", armature_scale=2.0, damping_scale=[0.5] * 7, friction_scale=0.0, T=0.1, dt=1e-3)
    plant, nominal = scn.robots()
    np.testing.assert_allclose(plant.armature, 0.2)
    np.testing.assert_allclose(plant.damping, [5, 5, 2.5, 2.5, 2.5, 1, 1])
    assert not np.any(plant.coulomb_friction)
    np.testing.assert_allclose(nominal.armature, 0.1)
    np.testing.assert_allclose(nominal.damping, [10, 10, 5, 5, 5, 2, 2])
    fixed, _ = ftsmc.Scenario(robot="panda", armature=[0.2] * 7, armature_scale=0.5, T=0.1, dt=1e-3).robots()
    np.testing.assert_allclose(fixed.armature, 0.1)
    with pytest.raises(ftsmc.errors.ScenarioError, match=r"damping_scale: damping_scale must be >= 0; got -1.0"):
        ftsmc.Scenario(robot="xarm7", damping_scale=-1.0)
    with pytest.raises(ftsmc.errors.ScenarioError, match=r"armature_scale"):
        ftsmc.Scenario(robot="xarm7", armature_scale=[1.0, 2.0]).robots()


# -- MuJoCo as the plant -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["ur5", "panda", "xarm7"])
@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_mujoco_and_ftsmcs_plant_agree_on_the_same_arm(name, mode):
    """The same scenario on both engines (armature, damping and the smoothed Coulomb friction on both;
    the law in every RK4 stage, or sampled at 1 kHz with its torque held): ≤ 1e-8 rad over 1 s."""
    kw = {} if mode == "continuous" else dict(control_period=2e-3)
    a = _run(name, dt=1e-3, **kw)
    b = _run(name, engine="mujoco", dt=1e-3, **kw)
    assert np.abs(a.q - b.q).max() <= 1e-8
    assert np.abs(a.xc - b.xc).max() <= 1e-5 * np.abs(a.xc).max()  # the adaptive gains: |s| integrated
    assert b.meta["engine"] == "mujoco" and a.meta["joint_dynamics"] == b.meta["joint_dynamics"]
    assert np.all(np.isfinite(b.tau))


def test_mujoco_mass_matrix_is_pinocchios_with_the_armature():
    from ftsmc.plants.mujoco import spec_from_robot

    robot = ftsmc.load_robot("panda")
    m = spec_from_robot(robot, robot.damping, None).compile()
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, robot.nv)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(M, robot.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(d.qfrc_bias, robot.nonlinear_effects(q, np.zeros(robot.nv)), atol=1e-10)


LOOP_OPTIONS = {
    "noise": dict(control_period=1e-3, noise_std=(1e-5, 1e-4), seed=3),
    "delay": dict(control_period=1e-3, delay=2),
    "encoders and a velocity estimate": dict(
        control_period=1e-3, sensing={"encoder_counts": 65536, "velocity": "fixed_time", "lipschitz": 100.0}
    ),
    "motors": dict(control_period=1e-3, actuator={"bandwidth": 60.0, "slew_rate": 5000.0}),
    "motor lag, every stage": dict(actuator={"bandwidth": 80.0}),
    "torque limit and a disturbance": dict(
        torque_limit="urdf", disturbance={"kind": "step", "amplitude": 3.0, "t0": 0.2, "duration": 0.02}
    ),
}


@pytest.mark.parametrize("case", sorted(LOOP_OPTIONS))
def test_the_loops_sensing_and_motors_hold_on_mujoco_too(case):
    """Noise, delay, encoders, estimated velocities, motor models and torque limits are stages of ftsmc's
    one loop: the same on both plants (the Panda, 0.5 s), to 1e-8 rad."""
    a = _run("panda", T=0.5, **LOOP_OPTIONS[case])
    b = _run("panda", engine="mujoco", T=0.5, **LOOP_OPTIONS[case])
    assert np.abs(a.q - b.q).max() <= 1e-8
    assert (a.dq_est is None) == (b.dq_est is None)


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_the_compiled_mujoco_step_equals_a_plain_python_loop_over_mujoco(mode):
    """The MuJoCo plant (ftsmc's compiled loop calling mj_step through MuJoCo's C API) against a second
    implementation written plainly over MuJoCo's Python bindings (tests/mujoco_oracle.py), with a law
    with states, a disturbance and the description's friction: the same run to 1e-10 relative."""
    import mujoco_oracle

    kw = dict(disturbance={"kind": "sinusoid", "amplitude": 1.0, "frequency": 2.0})
    if mode == "sampled":
        kw["control_period"] = 2e-3
    b = _run("xarm7", engine="mujoco", T=0.3, **kw)
    old = ENGINES["mujoco"]
    ENGINES["mujoco"] = mujoco_oracle.ENGINE
    try:
        a = _run("xarm7", engine="mujoco", T=0.3, **kw)
    finally:
        ENGINES["mujoco"] = old
    for field in ("q", "dq", "xc", "tau", "s"):
        np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=1e-10, atol=1e-12, err_msg=field)


def test_mujoco_refuses_what_it_would_silently_change():
    with pytest.raises(ParameterError, match=r"mujoco\.integrator must be one of rk4, implicitfast"):
        _run("ur5", engine="mujoco", T=0.01, mujoco={"integrator": "verlet"})
    with pytest.raises(ParameterError, match=r'mujoco must be given only with engine = "mujoco"'):
        _run("ur5", T=0.01, mujoco={"integrator": "rk4"})


def test_a_run_mujoco_finds_unstable_ends_as_diverged(tmp_path, monkeypatch):
    """A torque beyond MuJoCo's bound (which MuJoCo would zero, with a warning) is a divergence, not a run
    that silently went on without its torque."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the working folder
    robot = ftsmc.load_robot("ur5")
    law = lambda t, q, dq, ref: np.full(robot.nv, 1e12)  # noqa: E731
    ref = ftsmc.Constant(robot.home())
    with pytest.raises(ftsmc.SimulationDivergedError):
        ftsmc.simulate(robot, law, ref, q0=robot.home(), T=0.01, dt=1e-3, engine="mujoco")


def test_implicitfast_runs_and_stays_close_to_rk4():
    a = _run("panda", engine="mujoco", dt=1e-3)
    b = _run("panda", engine="mujoco", dt=1e-3, mujoco={"integrator": "implicitfast"})
    assert b.meta["mujoco"] == {"integrator": "implicitfast"}
    assert np.abs(a.q - b.q).max() < 1e-3


# -- a user's MJCF -------------------------------------------------------------------------------------
def test_a_users_mjcf_runs_with_its_joints_matched_and_its_servos_replaced():
    """A hand-written MJCF of arm.urdf (joints without the URDF's "arm_" prefix, a gripper finger the URDF
    lacks, position servos with force ranges): matched by name, the finger locked, one torque motor per
    joint with its servo's force range; the run on it equals the run on ftsmc's plant of arm.urdf (the same
    bodies, armature and damping) to 1e-8 rad, torque-limited as the servos' force ranges are."""
    from ftsmc.options import RunOptions
    from ftsmc.plants.mujoco import JobModel

    robot = ftsmc.load_robot(DATA / "arm.urdf")
    options = RunOptions(T=0.5, dt=1e-3, engine="mujoco", mujoco={"mjcf": str(DATA / "arm.xml")})
    P = JobModel(robot, options, None, 0)
    assert P.source["joints"] == ["shoulder_pan", "shoulder_lift", "elbow"] and P.source["locked"] == ["finger"]
    m = P.model
    assert m.nu == 3 and m.nv == 3
    np.testing.assert_array_equal(m.actuator_forcerange, [[-40, 40], [-40, 40], [-20, 20]])
    np.testing.assert_array_equal(m.actuator_gainprm[:, 0], [1, 1, 1])
    np.testing.assert_array_equal(m.actuator_biastype, [0, 0, 0])  # no servo's position feedback left
    ref = ftsmc.Quintic(start=robot.home(), goal=robot.home() + 0.3, duration=0.3)
    ctrl = ftsmc.ANFNFSMC(robot, adaptation_rate=10.0)
    kw = dict(q0=robot.home() + 0.1, T=0.5, dt=1e-3, torque_limit=[40, 40, 20])
    a = ftsmc.simulate(robot, ctrl, ref, **kw)
    b = ftsmc.simulate(robot, ctrl, ref, engine="mujoco", mujoco={"mjcf": str(DATA / "arm.xml")}, **kw)
    assert np.abs(a.q - b.q).max() <= 1e-8
    assert np.abs(b.e[-1]).max() < np.abs(b.e[0]).max()  # it tracks


def test_a_mismatched_mjcf_is_refused_with_both_joint_lists(tmp_path):
    other = tmp_path / "other.xml"
    other.write_text(
        '<mujoco><worldbody><body><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/><joint name="a" axis="0 0 1"/>'
        '<body pos="1 0 0"><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/><joint name="b" axis="0 1 0"/>'
        "</body></body></worldbody></mujoco>"
    )
    robot = ftsmc.load_robot(DATA / "arm.urdf")
    ref = ftsmc.Quintic(start=robot.home(), goal=robot.home() + 0.3, duration=0.3)
    with pytest.raises(
        RobotLoadError,
        match=r"other\.xml: its 2 joints \(a, b\) cannot stand for the robot's 3 \(arm_shoulder_pan, "
        r"arm_shoulder_lift, arm_elbow\): no joint pairs by name, and there are fewer of them",
    ):
        ftsmc.simulate(
            robot,
            ftsmc.ANFNFSMC(robot),
            ref,
            q0=robot.home(),
            T=0.01,
            dt=1e-3,
            engine="mujoco",
            mujoco={"mjcf": str(other)},
        )


def test_compare_and_tune_run_their_validation_on_mujoco(tmp_path):
    """compare --engine mujoco runs every case on MuJoCo's plant (its runs say so); a tune searches on
    ftsmc's plant and validates its finalists, the reference gains and the held-out cases on MuJoCo's."""
    import importlib

    from ftsmc import compare as cmp

    rows = cmp.compare(tmp_path / "c", arms=["ur5"], cases=["nominal", "delay 2 ms"],
                       controllers={"ct": ("computed_torque", {})}, T=0.2, dt=1e-3, progress=False, workers=1,
                       engine="mujoco")  # fmt: skip
    assert [r["status"] for r in rows] == ["ok", "ok"]
    (scn,) = cmp.scenarios(["ur5"], ["nominal"], {"ct": ("computed_torque", {})}, engine="mujoco")
    assert scn.engine == "mujoco" and scn.run().meta["engine"] == "mujoco"
    tn = importlib.import_module("ftsmc.tune")
    r = tn.tune("computed_torque", "two_link", tmp_path / "t", budget=2, T=0.3, dt=2e-3, validate_dt=1e-3,
                cases=["nominal"], heldout=["sinusoid 8 %, 2.5 Hz"], progress=False, workers=1,
                validate_engine="mujoco")  # fmt: skip
    assert r.settings["validate_engine"] == "mujoco"
    assert "validated at dt = 0.001 s on mujoco" in tn.report(r)


def test_an_mjcf_plant_takes_the_runs_friction_and_refuses_a_model_error_it_would_not_hold():
    """The MJCF is the plant: a run's friction option acts on it (its viscous part added to the MJCF's own
    damping, its Coulomb part as a generalised force); a scenario's mass_scale or payload would not act on
    it, and is refused rather than silently dropped."""
    robot = ftsmc.load_robot(DATA / "arm.urdf")
    ref = ftsmc.Quintic(start=robot.home(), goal=robot.home() + 0.3, duration=0.3)
    kw = dict(q0=robot.home() + 0.1, T=0.3, dt=1e-3, torque_limit=[40, 40, 20])
    fr = {"viscous": 0.3, "coulomb": 0.2, "smoothing": 0.05}
    a = ftsmc.simulate(robot, ftsmc.ANFNFSMC(robot), ref, friction=fr, **kw)
    b = ftsmc.simulate(robot, ftsmc.ANFNFSMC(robot), ref, friction=fr, engine="mujoco",
                       mujoco={"mjcf": str(DATA / "arm.xml")}, **kw)  # fmt: skip
    assert np.abs(a.q - b.q).max() <= 1e-8
    heavy = robot.perturbed(payload=1.0)
    with pytest.raises(ParameterError, match=r"^mujoco\.mjcf must not be combined with model error of the plant"):
        ftsmc.simulate(heavy, ftsmc.ANFNFSMC(robot), ref, engine="mujoco", mujoco={"mjcf": str(DATA / "arm.xml")}, **kw)


@pytest.mark.parametrize("case", ["nominal", "ZOH 1 kHz"])
@pytest.mark.parametrize("law", ["ANFNFSMC (torque, on s)", "computed torque"])
def test_compares_own_cases_agree_on_both_engines(case, law):
    """Issue 35's bar on compare's nominal case itself (its sinusoid from the home pose, URDF torque limits),
    continuous and sampled at 1 kHz: UR5, Panda, xArm7 over 1 s, ≤ 1e-8 rad (measured: ≤ 1e-15). With the
    paper's gain rule, whose switching term chatters on the UR5 and the Panda, the continuous runs part by up
    to 5.5e-8 rad (roundoff amplified by the switching; docs/engines.md)."""
    from ftsmc import compare as cmp

    for arm in ("ur5", "panda", "xarm7"):
        (s,) = cmp.scenarios([arm], [case], {law: cmp.GAINS[law]}, T=1.0, dt=5e-4)
        a, b = s.run(), s.replace(engine="mujoco").run()
        assert np.abs(a.q - b.q).max() <= 1e-8, arm


def test_mujocos_profiler_is_off_for_a_run_and_restored_after():
    """The mujoco package turns MuJoCo's profiler on by installing ``mjcb_time``, which MuJoCo then calls twice per
    pipeline stage; ftsmc's run sets it to none (a Python law called in the run sees none there) and puts the
    package's back when the run ends, as it does ``mjcb_control``."""
    import ctypes

    from ftsmc.plants.mujoco import _c_api

    _, control, timer = _c_api()
    before = ctypes.c_void_p.from_address(timer).value, ctypes.c_void_p.from_address(control).value
    seen = []

    def law(t, q, dq, ref):
        seen.append(ctypes.c_void_p.from_address(timer).value)
        return np.zeros(len(q))

    plant = ftsmc.load_robot("ur5")
    ftsmc.simulate(plant, law, lambda t: (plant.home(), np.zeros(6), np.zeros(6)), plant.home(), T=0.01, dt=1e-3,
                   engine="mujoco")  # fmt: skip
    assert seen and set(seen) == {None}
    assert (ctypes.c_void_p.from_address(timer).value, ctypes.c_void_p.from_address(control).value) == before
    assert before[0] is not None  # the package's timer was installed (else this test would not test the restore)
