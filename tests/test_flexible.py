"""The flexible-joint plant (engine "flexible", Spong's model): the compiled plant agrees with a plain Python oracle,
tends to the rigid plant as the joints stiffen, starts in equilibrium, logs its motor side, and refuses what it
cannot run (a step too long for its oscillation, a joint without a rotor inertia, options given to the wrong
engine), naming the parameter."""

import math

import flexible_oracle
import numpy as np
import pytest

import ftsmc
from ftsmc.options import ENGINES

ROTOR = (0.05, 0.03)  # kg·m²: light rotors, in place of the paper's arm's own (armature 5 kg·m² a joint)
#: Section 5's run (its reference, disturbance and law), started on the reference, over 1 s
PAPER = ftsmc.Scenario(
    robot="two_link", controller="anfnfsmc", q0=(0.55, 1.75), T=1.0, dt=1e-4,
    reference={"kind": "paper_exponential", "k": 1.25}, disturbance={"kind": "paper"},
)  # fmt: skip


def _flexible(flexible, **changes):
    """The paper's run on the flexible plant (the rotor inertia the arm's own armature unless given)."""
    return PAPER.replace(engine="flexible", flexible=flexible, **changes).run()


@pytest.mark.parametrize(
    "flexible, changes",
    [
        ({"joint_stiffness": 1e4, "damping": 30.0}, {}),
        ({"joint_stiffness": (3e3, 5e3), "rotor_inertia": ROTOR, "measure": "motor"}, {}),
        (
            {"joint_stiffness": 5e3, "motor_damping": 0.2, "measure": "motor"},
            dict(control_period=1e-3, torque_limit=80.0, friction={"viscous": 0.3, "coulomb": 0.5, "smoothing": 0.05}),
        ),
    ],
    ids=["link-sensed", "motor-sensed", "held-limited-friction"],
)
def test_the_compiled_flexible_plant_agrees_with_the_python_oracle(monkeypatch, flexible, changes):
    """Issue 44's bar: on the paper's two-link arm over 1 s, the compiled plant's link and motor angles are the
    oracle's to ≤ 1e-8 rad — a law in every stage or held, the link or the motor side measured, limits and friction."""
    compiled = _flexible(flexible, **changes)
    monkeypatch.setitem(ENGINES, "flexible", flexible_oracle.ENGINE)
    oracle = _flexible(flexible, **changes)
    assert compiled.motor_q is not None and compiled.motor_q.shape == compiled.q.shape
    for field in ("q", "motor_q"):
        assert np.max(np.abs(getattr(compiled, field) - getattr(oracle, field))) <= 1e-8, field
    np.testing.assert_allclose(compiled.tau, oracle.tau, rtol=0, atol=1e-6)
    # the transmissions twist: the motor side is not the link side (a test of the model, not of a rigid copy)
    assert np.max(np.abs(compiled.motor_q - compiled.q)) > 1e-4


def test_stiff_joints_tend_to_the_rigid_plant_with_the_same_armature():
    """Issue 44's bar: K = 1e6 N·m/rad is within 5e-4 rad of the rigid plant whose joints carry the same rotor
    inertia (the paper's arm: 5 kg·m² a joint, on the motor side here) — with the law measuring the motor side, or
    the link side through damped transmissions (ζ = D / (2 √(K B)) = 0.05); the gap closes as K grows. Undamped,
    link-side feedback on an elastic joint is unstable at every K (no s³ term in the closed loop's characteristic
    polynomial, Routh): its gap stays (the next test)."""
    rigid = PAPER.run()
    gaps: dict[str, dict[float, float]] = {"motor": {}, "damped": {}}
    for K in (1e4, 1e5, 1e6):
        for how, extra in (("motor", {"measure": "motor"}), ("damped", {"damping": 2 * 0.05 * math.sqrt(K * 5.0)})):
            gaps[how][K] = float(np.max(np.abs(_flexible({"joint_stiffness": K, **extra}).q - rigid.q)))
    for how, gap in gaps.items():
        assert gap[1e6] <= 5e-4 and gap[1e4] > gap[1e5] > gap[1e6], (how, gaps)


def test_link_side_feedback_on_undamped_joints_is_unstable_and_the_motor_side_is_not():
    """Section 5.1's start (2, 0.5) with K = 1e6: read at the link through undamped transmissions, the law's run
    diverges (within 0.5 s); read at the motor (collocated), the same law tracks as on the rigid arm."""
    start = dict(q0=(2.0, 0.5), T=0.5)
    with pytest.raises(ftsmc.SimulationDivergedError):
        _flexible({"joint_stiffness": 1e6}, **start)
    motor, rigid = _flexible({"joint_stiffness": 1e6, "measure": "motor"}, **start), PAPER.replace(**start).run()
    assert np.max(np.abs(motor.q - rigid.q)) < 5e-3


def test_a_run_starts_at_rest_in_equilibrium_and_the_motor_side_is_saved():
    """θ(0) = q0 + K⁻¹ g(q0): a law holding the motors at the gravity torque keeps the arm at rest (no spring
    transient), the twist g/K stays, and the motor side survives Result.save / load."""
    plant = ftsmc.load_robot("two_link")
    q0 = np.array([0.4, 0.3])
    K = np.array([5e3, 2e3])
    g0 = plant.gravity(q0)

    def hold(t, q, dq, ref):
        return g0.copy()

    res = ftsmc.simulate(
        plant, hold, lambda t: (q0, np.zeros(2), np.zeros(2)), q0=q0, T=0.2, dt=1e-4,
        engine="flexible", flexible={"joint_stiffness": tuple(K), "rotor_inertia": ROTOR},
    )  # fmt: skip
    assert np.max(np.abs(res.q - q0)) < 1e-12 and np.max(np.abs(res.dq)) < 1e-10
    np.testing.assert_allclose(res.motor_q[0], q0 + g0 / K, rtol=0, atol=1e-15)
    np.testing.assert_allclose(res.motor_q[-1], q0 + g0 / K, rtol=0, atol=1e-12)
    assert res.meta["engine"] == "flexible" and res.meta["flexible"]["joint_stiffness"] == tuple(K)


def test_the_motor_side_round_trips_through_a_result_file(tmp_path):
    res = _flexible({"joint_stiffness": 2e3, "measure": "motor"}, T=0.05)
    back = ftsmc.Result.load(res.save(tmp_path / "run.npz"))
    np.testing.assert_array_equal(back.motor_q, res.motor_q)
    np.testing.assert_array_equal(back.motor_dq, res.motor_dq)
    rigid = PAPER.replace(T=0.05).run()
    assert rigid.motor_q is None and ftsmc.Result.load(rigid.save(tmp_path / "rigid.npz")).motor_q is None


def test_a_step_too_long_for_the_transmissions_is_refused_with_the_step_that_takes_it():
    """K = 1e8 N·m/rad on B = 0.03 kg·m² oscillates near √(K/B) ≈ 5.8e4 rad/s: RK4 at dt = 1e-4 cannot step it (its
    stability limit on the imaginary axis is |λ dt| = 2√2); the step the error names runs."""
    stiff = {
        "joint_stiffness": 1e8,
        "rotor_inertia": ROTOR,
        "damping": tuple(2 * 0.25 * np.sqrt(1e8 * np.array(ROTOR))),
    }
    with pytest.raises(ftsmc.ParameterError) as exc:
        _flexible(stiff, T=0.01)
    msg = str(exc.value)
    assert msg.startswith("dt must be <= ") and "for RK4 to step through the flexible joints" in msg
    assert "(joint2, stiffness 1e+08 N·m/rad, rotor inertia 0.03 kg·m²)" in msg and msg.endswith("got 0.0001")
    step = float(msg.split("<= ")[1].split(" s")[0])
    assert 0.5 * 2 * math.sqrt(2) / math.sqrt(1e8 / 0.03) < step < 1.2 * 2 * math.sqrt(2) / math.sqrt(1e8 / 0.03)
    res = _flexible(stiff, T=0.01, dt=0.01 / math.ceil(0.01 / step))  # a step within it runs
    assert np.all(np.isfinite(res.motor_q))


def _simulate(T=1.0, dt=1e-4, engine="flexible", plant=None, **kw):
    plant, nominal = ftsmc.load_robot("two_link").perturbed(**(plant or {})), ftsmc.load_robot("two_link", nominal=True)
    ref = ftsmc.Quintic(start=np.zeros(2), goal=np.array([0.6, -0.4]), duration=0.6 * T)
    ctrl = ftsmc.make_controller("anfnfsmc", nominal)
    return ftsmc.simulate(plant, ctrl, ref, q0=np.array([0.1, -0.1]), T=T, dt=dt, engine=engine, **kw)


NO_ROTOR = dict(armature=(0.0, 0.0))
BAD = [
    (dict(engine="flexible"), "flexible.joint_stiffness must be given .* the arm file's joint_stiffness; got None"),
    (dict(engine="pinocchio", flexible={"joint_stiffness": 1e3}), 'flexible must be given only with engine = "f'),
    (dict(flexible={"damping": 1.0}), "flexible.joint_stiffness must be given"),
    (dict(flexible={"joint_stiffness": 0.0}), r"flexible.joint_stiffness must contain only values in \(0, 1e\+10\]"),
    (dict(flexible={"joint_stiffness": -5.0}), "got -5.0"),
    (dict(flexible={"joint_stiffness": 1e3, "measure": "shaft"}), 'flexible.measure must be "link" or "motor"'),
    (dict(flexible={"joint_stiffness": 1e3, "stiffness": 1}), r"flexible.stiffness must not be given \(keys: "),
    (dict(flexible={"joint_stiffness": (1e3,) * 3}), r"have 1 value or one per joint \(2\)"),
    (dict(flexible={"joint_stiffness": 1e3}, plant=NO_ROTOR), r"flexible.rotor_inertia must be given .*'joint1', 'j"),
]


@pytest.mark.parametrize("kw, message", BAD)
def test_bad_flexible_options_are_refused_naming_the_parameter(kw, message):
    with pytest.raises(ftsmc.ParameterError, match=message):
        _simulate(T=0.01, **kw)


def test_an_arm_files_joint_stiffness_is_the_flexible_plants_default(tmp_path):
    """``joint_stiffness`` in an arm file (one number, one per joint or a table by joint) is the flexible plant's
    stiffness when the run gives none, the run's own replacing it; a bad value is refused naming the file."""
    arm = tmp_path / "soft.toml"
    arm.write_text('urdf = "two_link"\njoint_stiffness = { joint1 = 2e4, joint2 = 3e4 }\n')
    robot = ftsmc.load_robot(arm)
    np.testing.assert_array_equal(robot.joint_stiffness, [2e4, 3e4])
    by_file = PAPER.replace(robot=str(arm), engine="flexible", flexible={"measure": "motor"}, T=0.2).run()
    by_run = _flexible({"joint_stiffness": (2e4, 3e4), "measure": "motor"}, T=0.2)
    np.testing.assert_array_equal(by_file.motor_q, by_run.motor_q)
    assert ftsmc.load_robot("two_link").joint_stiffness is None
    arm.write_text('urdf = "two_link"\njoint_stiffness = -1\n')
    with pytest.raises(
        ftsmc.RobotLoadError, match=r"soft.toml: joint_stiffness must be the joints' transmission stiffness"
    ):
        ftsmc.load_robot(arm)


def test_the_cli_runs_the_flexible_plant_and_says_so(tmp_path, capsys):
    """``--joint-stiffness`` asks for the flexible plant (``--engine flexible`` implied), ``--measure`` what the law
    reads; the plant line says both; the flags on another engine, or a stiffness that is not a number, are refused."""
    from ftsmc.cli import main

    out = tmp_path / "run"
    args = ["simulate", "--robot", "two_link", "--T", "0.05", "--no-progress", "--out", str(out)]
    assert main([*args, "--joint-stiffness", "1e6,2e6", "--measure", "motor"]) == 0
    assert "plant: flexible (stiffness 1e+06–2e+06 N·m/rad, the law reads the motor side)" in capsys.readouterr().out
    res = ftsmc.Result.load(out / "run.npz")
    assert res.meta["flexible"] == {"joint_stiffness": [1e6, 2e6], "measure": "motor"} and res.motor_q is not None
    assert main([*args[:-1], str(tmp_path / "b"), "--engine", "pinocchio", "--measure", "motor"]) == 2
    assert (
        "--joint-stiffness, --transmission-damping and --measure apply to --engine flexible" in capsys.readouterr().err
    )
    assert main([*args[:-1], str(tmp_path / "c"), "--joint-stiffness", "stiff"]) == 2
    assert "--joint-stiffness must be one number or one per joint" in capsys.readouterr().err
