"""Trust what a run says: physically impossible models refused on load, causes of failures named,
URDF limits used and checked, and every run's verdict (warnings) in data and on screen."""

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

import ftsmc
from ftsmc import PaperExponential, simulate
from ftsmc.errors import OutputError, ResourceError, RobotLoadError

INERTIA = '<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/>'


def _arm(tmp_path, mass="1.0", ixx="0.01", iyy="0.01", izz="0.01", axis="0 1 0", m2="1.0", i2="0.01"):
    """Two links on revolute joints; the first link's inertial from the arguments."""

    def link(name, m, i):
        return (
            f'<link name="{name}"><inertial><origin xyz="0.5 0 0"/><mass value="{m}"/>'
            f"{INERTIA.format(**i)}</inertial></link>"
        )

    body = (
        '<link name="base"/>'
        + link("upper", mass, dict(ixx=ixx, iyy=iyy, izz=izz))
        + link("fore", m2, dict(ixx=i2, iyy=i2, izz=i2))
    )
    joints = (
        f'<joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="{axis}"/>'
        '<limit effort="100" velocity="2" lower="-2" upper="2"/></joint>'
        '<joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="1 0 0"/>'
        '<axis xyz="0 1 0"/><limit effort="100" velocity="2" lower="-2" upper="2"/></joint>'
    )
    p = tmp_path / "arm.urdf"
    p.write_text(f'<robot name="arm">{body}{joints}</robot>')
    return p


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(mass="-1"), r"link 'upper' has mass -1.0 kg; a body that carries inertia needs a mass > 0"),
        (dict(mass="nan"), r"link 'upper' has mass value = 'nan'; expected a finite number"),
        (dict(mass="heavy"), r"link 'upper' has mass value = 'heavy'; expected a finite number"),
        (
            dict(ixx="-1"),
            r"link 'upper' has an inertia that is not positive semi-definite: principal moments \[-1.0, 0.01, 0.01\]",
        ),
        (
            dict(ixx="0.01", iyy="0.01", izz="0.05"),
            r"link 'upper' has principal moments \[0.01, 0.01, 0.05\] kg·m² that "
            r"violate the triangle inequality",
        ),
        (dict(axis="0 0 0"), r"joint 'shoulder' has axis xyz = '0 0 0'; a joint needs a non-zero axis"),
        (
            dict(m2="0", i2="0", mass="0", ixx="0", iyy="0", izz="0"),
            r"the mass matrix is singular at the neutral configuration "
            r"\(condition number inf\): joint\(s\) 'shoulder', 'elbow' move no mass",
        ),
    ],
)
def test_physically_impossible_models_are_refused_by_name(tmp_path, kw, match):
    with pytest.raises(RobotLoadError, match=match):
        ftsmc.load_robot(_arm(tmp_path, **kw))


def test_a_valid_arm_loads_and_model_level_checks(tmp_path):
    assert ftsmc.load_robot(_arm(tmp_path)).nv == 2
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRY(), pin.SE3.Identity(), "j")
    model.appendBodyToJoint(j, pin.Inertia(-2.0, np.array([0.5, 0, 0]), np.eye(3) * 0.01), pin.SE3.Identity())
    with pytest.raises(RobotLoadError, match=r"robot 'bad': the body moved by joint 'j' has mass -2.0 kg"):
        ftsmc.Robot(model, "bad")
    with pytest.raises(
        ftsmc.ParameterTypeError,
        match="name_or_urdf_path must be a robot name, a path to a .urdf file or to an arm file ARM.toml; "
        "got NoneType None",
    ):
        ftsmc.load_robot(None)


@pytest.mark.parametrize(
    "d,match",
    [
        (
            lambda t, q, v: np.full(2, np.nan),
            r"disturbance '.*<lambda>' returned d as non-finite values \[nan, nan\] at t = 0 s",
        ),
        (
            lambda t, q, v: None,
            r"disturbance '.*<lambda>' returned None for d at t = 0 s; expected an array of 2 real numbers",
        ),
        (
            lambda t, q, v: "x",
            r"disturbance '.*<lambda>' returned d as str 'x' at t = 0 s; expected an array of 2 real",
        ),
        (lambda t, q, v: np.zeros(3), r"returned d as an array of shape \(3,\) at t = 0 s; expected shape \(2,\)"),
    ],
)
def test_bad_disturbances_name_themselves(plant, nominal, d, match):
    with pytest.raises(OutputError, match=match):
        simulate(plant, ftsmc.ANFNFSMC(nominal), PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-3, disturbance=d)


def test_bad_references_name_themselves(plant, nominal):
    class Late:
        nv = 2

        def __call__(self, t):
            return (np.full(2, np.nan if t > 0.004 else 0.0), np.zeros(2), np.zeros(2))

    with pytest.raises(
        OutputError, match=r"reference 'Late' returned qd as non-finite values \[nan, nan\] at t = 0.005 s"
    ):
        simulate(plant, ftsmc.ANFNFSMC(nominal), Late(), [2.0, 0.5], T=0.01, dt=1e-3)
    with pytest.raises(OutputError, match=r"returned int 3 at t = 0 s; expected \(qd, dqd, ddqd\), three arrays"):
        simulate(plant, ftsmc.ANFNFSMC(nominal), lambda t: 3, [2.0, 0.5], T=0.01, dt=1e-3)


def test_divergence_names_a_singular_plant_not_dt():
    """A point mass on joint 1's axis (q2 = -pi/2): M11 = 0, so a torque on joint 1 is an infinite q̈1."""
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "yaw")
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3.Identity(), "pitch")
    model.appendBodyToJoint(j2, pin.Inertia(1.0, np.array([0.5, 0, 0]), np.zeros((3, 3))), pin.SE3.Identity())
    model.addBodyFrame("tip", j2, pin.SE3.Identity(), 0)
    model.gravity.linear[:] = 0.0
    robot = ftsmc.Robot(model, "on-axis", end_effector="tip")

    def push(t, q, dq, ref):  # a constant torque on joint 1, joint 2 driven onto the axis [N·m]
        return np.array([0.1, -100.0 * (q[1] + np.pi / 2) - 20.0 * dq[1]])

    with pytest.raises(
        ftsmc.SimulationDivergedError,
        match=r"the plant's mass matrix is singular or ill-conditioned "
        r"at q = .*Remedy: check the robot's inertias",
    ):
        simulate(robot, push, ftsmc.Constant([0.0, 0.0]), [0.0, -np.pi / 2], T=1.0, dt=1e-3)


def test_warnings_of_a_run_in_data(tmp_path):
    nominal = ftsmc.load_robot("ur5")
    plant = nominal.perturbed(mass_scale=1.2, payload=1.0)
    ref = ftsmc.Quintic(start=nominal.neutral(), goal=(nominal.neutral() + 0.3).tolist(), duration=1.5)
    res = simulate(plant, ftsmc.ANFNFSMC(nominal), ref, nominal.neutral() + 0.1, T=3.0, dt=1e-3)
    kinds = {(w["kind"], w["joint"]) for w in res.warnings}
    assert {
        ("not_settled", "shoulder_lift_joint"),
        ("not_settled", "wrist_1_joint"),
        ("effort_limit", "shoulder_lift_joint"),
    } <= kinds
    w = next(w for w in res.warnings if w["kind"] == "effort_limit")
    assert (
        w["limit"] == 150.0
        and w["peak"] > 150.0
        and 'this run does not clip it (torque_limit = "urdf" would)' in w["message"]
    )
    assert "raise adaptation_rate (now 1" in next(w for w in res.warnings if w["kind"] == "not_settled")["message"]
    back = ftsmc.Result.load(res.save(tmp_path / "r.npz"))
    assert back.warnings == json.loads(json.dumps(res.warnings))
    # clipped at the URDF's effort limits: no effort warning, saturation reported instead
    clip = simulate(
        plant,
        ftsmc.ANFNFSMC(nominal, adaptation_rate=10.0),
        ref,
        nominal.neutral() + 0.1,
        T=3.0,
        dt=1e-3,
        torque_limit="urdf",
    )
    assert clip.meta["torque_limit"] == [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    assert not [w for w in clip.warnings if w["kind"] in ("effort_limit", "not_settled")]
    assert any(w["kind"] == "torque_saturated" for w in clip.warnings)
    assert np.max(np.abs(clip.tau), axis=0).tolist() <= [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
    # position and velocity limits of the URDF, checked along the run
    panda = ftsmc.load_robot("panda")
    n = panda.nv
    fast = ftsmc.Sinusoid(offset=[0, 0, 0, 0.0, 0, 1.5, 0], amplitude=[0.0] * 6 + [1.0], frequency=1.0)
    r = simulate(panda, ftsmc.ComputedTorque(panda, kp=400, kd=40), fast, [0, 0, 0, 0.0, 0, 1.5, 0.0], T=1.0, dt=1e-3)
    pos = [w for w in r.warnings if w["kind"] == "position_limit"]
    vel = [w for w in r.warnings if w["kind"] == "velocity_limit"]
    assert [w["joint"] for w in pos] == ["panda_joint4"] and pos[0]["limit"] == [-3.0718, -0.0698]
    assert [w["joint"] for w in vel] == ["panda_joint7"] and vel[0]["peak"] > 2.61 == vel[0]["limit"]
    assert n == 7


def test_a_converged_paper_run_warns_only_that_it_chatters():
    """Experiment 5.4 settles within every limit; its switching term s̄/‖s̄‖ (δ = 0, the paper's)
    switches at the step rate, which the chattering measure sees (a ripple of ~20 % of the torque)."""
    res = ftsmc.Scenario(name="paper 5.4", dt=1e-3).run()
    assert {w["kind"] for w in res.warnings} == {"chattering"}
    smooth = ftsmc.Scenario(name="paper 5.4", dt=1e-3, params={"boundary_layer": 0.05}).run()
    assert smooth.warnings == []  # a boundary layer removes it


def test_torque_limit_urdf_needs_effort_limits(nominal):
    share = ftsmc.robots._erd_share()
    cont = ftsmc.load_robot(
        share / "example-robot-data/robots/double_pendulum_description/urdf/double_pendulum_continuous.urdf"
    )
    with pytest.raises(
        ftsmc.ParameterError,
        match=r"torque_limit must be 'urdf' only for a plant whose description "
        r"gives every joint an effort limit \(none for 'joint1', 'joint2'\)",
    ):
        simulate(
            cont,
            ftsmc.ComputedTorque(cont),
            ftsmc.Constant([0.1, 0.1]),
            [0.0, 0.0],
            T=0.01,
            dt=1e-3,
            torque_limit="urdf",
        )
    scn = ftsmc.Scenario(torque_limit="urdf", dt=1e-3, T=0.1)
    assert ftsmc.Scenario.from_toml(scn.to_toml()).torque_limit == "urdf"
    with pytest.raises(ftsmc.ScenarioError, match=r"torque_limit: torque_limit must be a real number; got str 'urd'"):
        ftsmc.Scenario(torque_limit="urd")


def test_work_is_sized_before_it_starts(plant, nominal):
    with pytest.raises(
        ResourceError,
        match=r"this job would keep 2.88e\+04 GB of logs \(1e\+11 logged instants x 1 "
        r"run\(s\) x 18 values\), beyond the memory budget of 2 GB: log every "
        r"k-th step \(log_every >= 14401\)",
    ):
        simulate(plant, ftsmc.ANFNFSMC(nominal), PaperExponential(), [2.0, 0.5], T=1e7, dt=1e-4)
    with pytest.raises(ftsmc.ScenarioError, match=r"log_every: this job would keep 336 GB of logs"):
        ftsmc.Scenario(T=1e6, dt=1e-3)
    with pytest.raises(ResourceError, match=r"beyond the memory budget of 1e-06 GB"):
        simulate(plant, ftsmc.ANFNFSMC(nominal), PaperExponential(), [2.0, 0.5], T=0.1, dt=1e-3, memory_budget=1e3)


def test_cli_prints_warnings_and_writes_them(tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "ftsmc.cli",
            "simulate",
            "--robot",
            "ur5",
            "--T",
            "3",
            "--mass-scale",
            "1.2",
            "--payload",
            "1",
            "--out",
            str(tmp_path),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert "not settled" in p.stdout and "nan" not in p.stdout
    lines = [x for x in p.stdout.splitlines() if x.startswith("warning [")]
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert len(lines) == len(m["warnings"]) >= 5
    assert sorted(w["joint"] for w in m["warnings"] if w["kind"] == "not_settled") == [
        "elbow_joint",
        "shoulder_lift_joint",
        "wrist_1_joint",
        "wrist_2_joint",
    ]
    assert [w["joint"] for w in m["warnings"] if w["kind"] == "effort_limit"] == [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
    ]
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "ftsmc.cli",
            "simulate",
            "--robot",
            "ur5",
            "--torque-limit",
            "urdf",
            "--param",
            "adaptation_rate=10",
            "--out",
            str(tmp_path / "b"),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert (
        json.loads((tmp_path / "b" / "scenario.toml").read_text().split("torque_limit = ")[1].split("\n")[0]) == "urdf"
    )


def test_friction_stiffer_than_the_step_is_flagged_with_its_rate(plant, nominal):
    """stiff_friction: (viscous + coulomb/smoothing) (M⁻¹(q0))_ii dt above RK4's limit, per joint, with
    the rate and the step that would resolve it; not at a step that does; judged again from a saved run."""
    from ftsmc.controllers import ANFNFSMC
    from ftsmc.verdict import RK4_STABILITY, run_warnings

    fr = {"viscous": [0.0, 0.0], "coulomb": [50.0, 0.01], "smoothing": 1e-4}
    q0 = np.array([1.0, 0.0])
    rate = np.array([50.0, 0.01]) / 1e-4 * np.diag(np.linalg.inv(plant.mass_matrix(q0)))
    r = simulate(plant, ANFNFSMC(nominal), PaperExponential(), q0, T=0.01, dt=1e-3, friction=fr)
    np.testing.assert_allclose(r.meta["friction_step"][0], rate[0] * 1e-3, rtol=1e-12)
    assert rate[0] * 1e-3 > RK4_STABILITY > rate[1] * 1e-3
    (w,) = [w for w in r.warnings if w["kind"] == "stiff_friction"]
    assert w["joint"] == plant.joint_names[0] and w["rate"] == pytest.approx(rate[0], rel=1e-12)
    assert w["message"].startswith(f"{plant.joint_names[0]}: the friction is stiffer than the step resolves: ")
    assert f"check with dt <= {RK4_STABILITY / rate[0]:.2g} s or a larger friction.smoothing" in w["message"]
    assert run_warnings(r) == r.warnings  # from the run's meta alone
    dt = 1e-6
    assert rate.max() * dt < RK4_STABILITY
    fine = simulate(plant, ANFNFSMC(nominal), PaperExponential(), q0, T=100 * dt, dt=dt, friction=fr)
    assert not [w for w in fine.warnings if w["kind"] == "stiff_friction"]


def test_a_loop_stiffer_than_the_step_is_flagged_unresolved_and_not_at_a_step_that_resolves_it():
    """unresolved_step: a stiff PD on the bare xArm7's light wrist (M77 ≈ 1.4e-4 kg·m², ω = √(K/M) ≈ 2.7e3
    rad/s) held by the motors' limits: at dt = 1e-3 the logged velocity is not the rate of the angle,
    at 1e-5 it is; a hand-made run whose velocity is the angle's derivative is not flagged, one whose
    velocity is off is, with the figures; judged again from a saved run."""
    from ftsmc.verdict import UNRESOLVED_SHARE, run_warnings

    plant = ftsmc.load_robot("xarm7_bare")
    n, eff = plant.nv, np.array(plant.limits()["effort"], dtype=float)

    def law(t, q, dq, ref):
        return np.clip(-1e3 * (q - ref[0]) - 0.5 * (dq - ref[1]), -eff, eff)

    ref = ftsmc.reference_from_dict({"kind": "sinusoid", "offset": [0.0] * n, "amplitude": [0.2] * n, "frequency": 0.4})
    coarse = simulate(plant, law, ref, [0.05] * n, T=0.1, dt=1e-3, torque_limit="urdf")
    (w,) = [w for w in coarse.warnings if w["kind"] == "unresolved_step"]
    assert w["joint"] == "joint7" and w["mismatch"] > UNRESOLVED_SHARE * w["velocity"] and w["dt"] == 1e-3
    assert "the step does not resolve the closed loop" in w["message"] and "smaller dt (now 0.001 s)" in w["message"]
    assert run_warnings(coarse) == coarse.warnings
    fine = simulate(plant, law, ref, [0.05] * n, T=0.1, dt=1e-5, torque_limit="urdf")
    assert not [w for w in fine.warnings if w["kind"] == "unresolved_step"]
    # the check itself on hand-made logs: q = sin(ωt) with q̇ its derivative, then q̇ off by a constant
    t = np.linspace(0.0, 1.0, 1001)
    good = ftsmc.Result(
        t=t,
        q=np.sin(5 * t)[:, None],
        dq=5 * np.cos(5 * t)[:, None],
        qd=np.zeros((t.size, 1)),
        dqd=np.zeros((t.size, 1)),
        e=np.sin(5 * t)[:, None],
        de=5 * np.cos(5 * t)[:, None],
        s=np.zeros((t.size, 1)),
        tau=np.zeros((t.size, 1)),
        xc=np.zeros((t.size, 0)),
        meta={"log_every": 1, "dt": 1e-3},
    )
    assert not [w for w in run_warnings(good) if w["kind"] == "unresolved_step"]
    bad = dataclasses.replace(good, dq=good.dq + 10.0)
    (w,) = [w for w in run_warnings(bad) if w["kind"] == "unresolved_step"]
    assert w["mismatch"] == pytest.approx(10.0, rel=1e-6)


def test_a_ripple_below_a_thousandth_of_the_motor_is_not_chattering():
    """Issue 36, 5: a 0.84 mN·m ripple on a 39 N·m motor (2e-5 of it) was reported as chattering: the
    threshold was relative to the joint's own late peak only. The floor is CHATTER_FLOOR of the motor limit
    where the run has motors (its torque_limit); without one, or with a URDF effort limit alone (a placeholder
    such as the two-link arm's 1e6 N·m), the relative test alone."""
    from ftsmc.verdict import CHATTER_FLOOR, run_warnings

    t = np.linspace(0.0, 1.0, 2001)
    ripple = 0.84e-3 * np.sign(np.sin(2 * np.pi * 500 * t + 0.1))  # 0.84 mN·m RMS at 500 Hz
    tau = (0.01 + ripple)[:, None]  # a joint holding 10 mN·m: the ripple is far above 2 % of that
    run = ftsmc.Result(
        t=t,
        q=np.zeros((t.size, 1)),
        dq=np.zeros((t.size, 1)),
        qd=np.zeros((t.size, 1)),
        dqd=np.zeros((t.size, 1)),
        e=np.zeros((t.size, 1)),
        de=np.zeros((t.size, 1)),
        s=np.zeros((t.size, 1)),
        tau=tau,
        xc=np.zeros((t.size, 0)),
        meta={"log_every": 1, "dt": 5e-4},
    )
    for meta in ({}, {"limits": {"effort": [39.0]}}):  # no motors: the relative test alone
        (w,) = [
            w for w in run_warnings(dataclasses.replace(run, meta={**run.meta, **meta})) if w["kind"] == "chattering"
        ]
        assert w["ripple"] == pytest.approx(0.84e-3, rel=0.05)
    quiet = dataclasses.replace(run, meta={**run.meta, "torque_limit": [39.0]})
    assert not [w for w in run_warnings(quiet) if w["kind"] == "chattering"]
    # the same ripple on a motor 1000 times smaller than 1/CHATTER_FLOOR of it is chattering again
    small = dataclasses.replace(run, meta={**run.meta, "torque_limit": [0.5e-3 / CHATTER_FLOOR]})
    assert [w for w in run_warnings(small) if w["kind"] == "chattering"]


def test_one_runs_remedies_agree_and_never_offer_what_it_uses():
    """Issue 36: one run's not_settled said to raise adaptation_rate 10× while its adaptive_runaway said to lower
    it, and suggested adaptation = "torque", which the run already used. With the torque at its limit the
    unsettled joints are told the motors are the cause; the runaway names only the variants not in use."""
    scn = ftsmc.Scenario(
        robot="panda", T=1.0, dt=1e-3, torque_limit=5.0, params={"adaptation_rate": 100.0, "adaptation": "torque"}
    )
    res = scn.run()
    kinds = {w["kind"] for w in res.warnings}
    assert {"not_settled", "adaptive_runaway", "torque_saturated"} <= kinds
    for w in res.warnings:
        if w["kind"] == "not_settled":
            assert "raise adaptation_rate" not in w["message"]
            assert (
                "the torque sat at its limit" in w["message"] and "a faster adaptation would not help" in w["message"]
            )
        if w["kind"] == "adaptive_runaway":
            assert "lower adaptation_rate" in w["message"] and 'adaptation = "torque"' not in w["message"]
            assert 'velocity_term = "off"' in w["message"]
    assert ftsmc.verdict.run_warnings(res) == res.warnings  # a saved run is judged the same way
    paper = ftsmc.Scenario(robot="panda", T=1.0, dt=1e-3, torque_limit=5.0, params={"adaptation_rate": 100.0}).run()
    (w, *_) = [w for w in paper.warnings if w["kind"] == "adaptive_runaway"]
    assert 'adaptation = "torque", a per-joint bound' in w["message"]  # not in use: offered
    # an unclipped run that does not settle keeps the adaptation hint; with q̇ estimated the estimate is named
    slow = ftsmc.Scenario(
        robot="two_link",
        T=0.2,
        dt=1e-3,
        control_period=1e-3,
        sensing={"velocity": "difference", "cutoff": 50.0},
        params={"adaptation_rate": 1.0},
    ).run()
    (w, *_) = [w for w in slow.warnings if w["kind"] == "not_settled"]
    assert "raise adaptation_rate (now 1" in w["message"]
    assert "q̇ was estimated (difference), its RMS error up to" in w["message"] and "rad/s (joint" in w["message"]


def test_a_laws_remedies_for_a_runaway_are_its_own_hook_less_what_the_run_uses():
    """Issue 44: the hint an adaptive runaway carries is the law's (``Params.runaway_remedies``), never one the
    run already uses; a law without remedies gets none."""
    from ftsmc.controllers import CONTROLLERS
    from ftsmc.verdict import _bounding_hint

    P = CONTROLLERS["anfnfsmc"].Params
    assert len(P.runaway_remedies({})) == 3
    assert P.runaway_remedies({"adaptation": "torque", "velocity_term": "off", "bound_cap": 2.0}) == []
    hint = _bounding_hint({"controller": {"kind": "anfnfsmc", "params": {"adaptation": "torque"}}})
    assert hint.startswith(', or bound the adaptive law (the ANFNFSMC\'s variants: velocity_term = "off"; bound_cap')
    assert "adaptation" not in hint
    assert _bounding_hint({"controller": {"kind": "nfnfsmc", "params": {}}}) == ""
    assert _bounding_hint({"controller": {"kind": "no such law"}}) == ""
