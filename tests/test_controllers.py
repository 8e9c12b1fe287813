import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ftsmc
from ftsmc import (
    ANFNFSMC,
    CONTROLLERS,
    NFNFSMC,
    ANFNFSMCParams,
    Controller1Params,
    Controller2Params,
    Controller3Params,
    PaperExponential,
    ParameterError,
    UnknownNameError,
    make_controller,
)
from ftsmc.functions import psi_eps

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
NOMINAL = ftsmc.paper_two_link(nominal=True)
import oracle  # noqa: E402

KINDS = oracle.builtin_kinds()
REF = PaperExponential(1.25)


def _call(ctrl, t, q, dq, xc=None):
    ref = REF(t)
    if xc is None:
        xc = ctrl.initial_state(0.0, q, dq, REF(0.0))
    tau, dxc = ctrl(t, np.asarray(q, float), np.asarray(dq, float), ref, xc)
    return tau, dxc


finite = st.floats(-20, 20, allow_nan=False).map(lambda x: 0.0 if abs(x) < 1e-3 else x)
vec2 = st.tuples(finite, finite).map(np.array)


@pytest.mark.parametrize("kind", KINDS)
@settings(max_examples=60, deadline=None)
@given(q=vec2, dq=vec2, t=st.floats(0, 6), xc_scale=st.floats(0, 10))
def test_finite_torques_on_random_states(kind, q, dq, t, xc_scale):
    ctrl = make_controller(kind, NOMINAL)
    xc = ctrl.initial_state(0.0, q, dq, REF(0.0)) + xc_scale * (np.arange(ctrl.n_states) % 3 == 0)
    tau, dxc = _call(ctrl, t, q, dq, xc)
    assert tau.shape == (2,) and np.all(np.isfinite(tau))
    assert dxc.shape == (ctrl.n_states,) and np.all(np.isfinite(dxc))


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("case", ["e=0,de!=0", "e=0,de=0", "g=0", "e=+-1"])
def test_finite_torques_at_singular_points(kind, case):
    ctrl = make_controller(kind, NOMINAL)
    t = 0.7
    qd, dqd, _ = REF(t)
    if case == "e=0,de!=0":
        q, dq = qd.copy(), dqd + np.array([0.3, -2.0])
    elif case == "e=0,de=0":
        q, dq = qd.copy(), dqd.copy()
    elif case == "g=0":  # g = alpha1 sig(e)^gamma1 + de = 0 with e != 0
        e = np.array([0.4, -0.2])
        q, dq = qd + e, dqd - np.abs(e) * np.sign(e)
    else:
        q, dq = qd + np.array([1.0, -1.0]), dqd.copy()
    for xc_fill in (0.0, 3.0):
        xc = ctrl.initial_state(0.0, q, dq, REF(0.0))
        xc[: min(3, ctrl.n_states)] += xc_fill
        tau, dxc = ctrl(t, q, dq, REF(t), xc)
        assert np.all(np.isfinite(tau)) and np.all(np.isfinite(dxc)), (case, tau, dxc)


def test_anfnfsmc_at_rest_on_reference_gives_feedforward():
    ctrl = ANFNFSMC(NOMINAL)
    t = 1.0
    qd, dqd, ddqd = REF(t)
    tau, dxc = ctrl(t, qd, dqd, REF(t), np.zeros(3))
    np.testing.assert_allclose(tau, NOMINAL.inverse_dynamics(qd, dqd, ddqd), atol=1e-12)
    np.testing.assert_array_equal(dxc, np.zeros(3))


def test_anfnfsmc_single_system_identity():
    """For the double integrator (M0 = I, no C, G) the law gives ṡ = −α1|e|^(γ1−1) s − ψε(ϖ) R exactly,
    checked by differentiating s along x2' = u with a complex-free central difference."""
    p = ANFNFSMCParams()
    surf = p.surface
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(200):
        x1, x2 = rng.normal(0, 2, 2)
        T = surf.terms(x1, x2)
        R = p.alpha2 * abs(T.s) ** p.r2 * np.sign(T.s) + p.c2 * abs(T.s) ** p.phi2 * np.sign(T.s)
        epow = abs(x1) ** (T.gamma1 - 1)
        k = T.eta1 / T.beta
        ratio = ftsmc.psi_ratio(T.varpi, p.eps)
        u = -(
            k * abs(T.g) ** (2 - 1 / T.eta1) * np.sign(T.g)
            + p.alpha1 * T.gamma1 * epow * x2
            + p.alpha1 * T.eta1 * epow * T.g
            + k * ratio * R
        )
        h = 1e-7
        sp = surf.value(x1 + h * x2, x2 + h * u)
        sm = surf.value(x1 - h * x2, x2 - h * u)
        if (
            surf.terms(x1 + h * x2, x2 + h * u).eta1 != T.eta1
            or surf.terms(x1 - h * x2, x2 - h * u).eta1 != T.eta1
            or abs(abs(x1) - 1) < 1e-5
        ):
            continue
        sdot = (sp - sm) / (2 * h)
        expected = -p.alpha1 * epow * T.s - psi_eps(T.varpi, p.eps) * R
        assert sdot == pytest.approx(expected, rel=1e-5, abs=1e-6)
        checked += 1
    assert checked > 150


@pytest.mark.parametrize(
    "params,match",
    [
        (dict(phi1=0.5), r"phi1 must lie in \(0.5, 1\) so that sig\(g\)\^\(2-1/phi1\) stays bounded at g = 0; got 0.5"),
        (dict(phi1=1.0), r"phi1 must lie in \(0.5, 1\).*got 1.0"),
        (dict(r1=0.9), r"r1 must lie in \(1, 10\]; got 0.9"),
        (dict(r1=11.0), r"r1 must lie in \(1, 10\]; got 11.0"),
        (dict(alpha2=2e6), r"alpha2 must lie in \(0, 1e\+06\]; got 2000000.0"),
        (dict(r2=1.0), r"r2 must lie in \(1, 10\]; got 1.0"),
        (dict(phi2=0.0), r"phi2 must lie in \(0, 1\); got 0.0"),
        (dict(eps=1.0), r"eps must lie in \[1e-09, 1\) so that pi/\(2 eps\) stays finite; got 1.0"),
        (dict(alpha1=0.0), r"alpha1 must lie in \(0, 1e\+06\]; got 0.0"),
        (dict(c2=-2), r"c2 must lie in \(0, 1e\+06\]; got -2"),
        (dict(alpha2=float("nan")), r"alpha2 must be finite; got nan"),
        (dict(boundary_layer=-1), r"boundary_layer must lie in \[0, 1e\+06\]; got -1"),
    ],
)
def test_anfnfsmc_params_rejected(params, match):
    with pytest.raises(ParameterError, match=match):
        ANFNFSMCParams(**params)


def test_param_types_and_baseline_ranges():
    with pytest.raises(TypeError, match="alpha1 must be a real number; got str '1'"):
        ANFNFSMCParams(alpha1="1")
    with pytest.raises(ValueError, match=r"kappa2 must lie in \(1, 2\); got 2.5"):
        Controller1Params(kappa2=2.5)
    with pytest.raises(ValueError, match=r"kappa1 must lie in \(1.66667, 10\] \(kappa1 > kappa2\); got 1.2"):
        Controller1Params(kappa1=1.2)
    with pytest.raises(ValueError, match=r"nu must lie in \(0, 1e\+06\]; got 0"):
        Controller2Params(nu=0)
    with pytest.raises(ValueError, match=r"varphi2 must lie in \(1, 2\); got 0.5"):
        Controller3Params(varphi2=0.5)
    with pytest.raises(ValueError, match=r"b0 must lie in \[0, 1e\+06\]; got -1"):
        NFNFSMC(NOMINAL, b0=-1)


def test_params_are_immutable_and_defaults_are_the_papers():
    p = ANFNFSMCParams()
    with pytest.raises(AttributeError):
        p.alpha1 = 3.0
    assert (p.alpha1, p.c1, p.r1, p.phi1, p.alpha2, p.c2, p.r2, p.phi2) == (1, 1, 2, 0.6, 2, 2, 2.5, 0.6)
    assert Controller1Params().a0 == 12 and Controller2Params().omega0 == 20 and Controller3Params().xi == 1


def test_make_controller_errors():
    with pytest.raises(UnknownNameError, match="unknown controller 'pid'; choose one of: anfnfsmc, computed_torque"):
        make_controller("pid", NOMINAL)
    with pytest.raises(UnknownNameError, match="unknown parameter of anfnfsmc 'alpha3'"):
        make_controller("anfnfsmc", NOMINAL, alpha3=1)
    c = make_controller("anfnfsmc", NOMINAL, alpha2=8, c2=8)
    assert c.params.alpha2 == 8 and c.params.c2 == 8


def test_controller2_initial_state_makes_s_zero():
    c = make_controller("controller2", NOMINAL)
    q0, dq0 = np.array([2.0, 0.5]), np.zeros(2)
    xc = c.initial_state(0.0, q0, dq0, REF(0.0))
    np.testing.assert_allclose(c.sliding_variable(0.0, q0, dq0, REF(0.0), xc), 0.0, atol=1e-15)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_controllers_any_nv(name):
    robot = ftsmc.load_robot(name)
    n = robot.nv
    ref = ftsmc.Sinusoid(offset=[0.2] * n, amplitude=[0.3] * n, frequency=0.5)
    q = robot.neutral() + 0.1
    for kind in KINDS:
        c = make_controller(kind, robot)
        xc = c.initial_state(0.0, q, np.zeros(n), ref(0.0))
        tau, dxc = c(0.3, q, np.zeros(n), ref(0.3), xc)
        assert tau.shape == (n,) and np.all(np.isfinite(tau)) and dxc.shape == (c.n_states,)


# ------------------------------------------------------------------ cross-checks of the fast path


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("robot_name", ["two_link", "panda"])
def test_kernels_match_the_numpy_oracle(kind, robot_name):
    robot = NOMINAL if robot_name == "two_link" else ftsmc.load_robot("panda")
    n = robot.nv
    ctrl = make_controller(kind, robot)
    rng = np.random.default_rng(11)
    ref = ftsmc.Sinusoid(offset=[0.3] * n, amplitude=[0.5] * n, frequency=0.7)
    for _ in range(200):
        q = rng.normal(0, 1.5, n)
        dq = rng.normal(0, 2.0, n)
        t = float(rng.uniform(0, 6))
        xc = ctrl.initial_state(0.0, q, dq, ref(0.0)) + np.abs(rng.normal(0, 2, ctrl.n_states))
        tau, dxc = ctrl(t, q, dq, ref(t), xc)
        tau_o, dxc_o, s_o = oracle.torque(ctrl, t, q, dq, ref(t), xc)
        scale = max(1.0, np.max(np.abs(tau_o)))
        np.testing.assert_allclose(tau, tau_o, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(dxc, dxc_o, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(ctrl.sliding_variable(t, q, dq, ref(t), xc), s_o, rtol=1e-12, atol=1e-12)
        # and the two torque paths agree: one RNEA vs CRBA + nonLinearEffects
        a_cmd, _, _ = ctrl.command(t, q, dq, ref(t), xc)
        np.testing.assert_allclose(
            ctrl.torque(q, dq, a_cmd, "rnea"), ctrl.torque(q, dq, a_cmd, "crba"), rtol=0, atol=1e-12 * scale
        )


def test_compiled_kernel_equals_its_python_source():
    from ftsmc.controllers import anfnfsmc as K

    rng = np.random.default_rng(5)
    p = ANFNFSMC(NOMINAL)._p
    for _ in range(100):
        y = np.concatenate([rng.normal(0, 2, 4), np.abs(rng.normal(0, 1, 3))])
        r = rng.normal(0, 1, (3, 2))
        a, b = np.empty(7), np.empty(7)
        K.anfnfsmc_kernel(0.1, y, r, p, np.empty(0), a)
        K.anfnfsmc_kernel.py_func(0.1, y, r, p, np.empty(0), b)
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-13)


def test_every_registered_law_has_an_oracle():
    """Every law ftsmc ships and the example plug-in (modules ftsmc.* and examples/slotine_li.py) has one."""
    ftsmc.controllers.load_plugin(str(ROOT / "examples" / "slotine_li.py"))
    ours = [k for k, c in CONTROLLERS.items() if c.__module__.startswith("ftsmc.") or c.__module__ == "slotine_li"]
    missing = [k for k in ours if k not in oracle.KINDS]
    assert not missing, f"laws without an oracle cross-check in tests/oracle.py: {missing}"


@pytest.mark.parametrize("robot_name", ["two_link", "panda"])
def test_per_joint_adaptation_matches_its_oracle(robot_name):
    robot = NOMINAL if robot_name == "two_link" else ftsmc.load_robot("panda")
    n = robot.nv
    ctrl = ANFNFSMC(robot, adaptation="per_joint", adaptation_rate=3.0, boundary_layer=0.01)
    assert ctrl.n_states == 3 * n and ctrl.state_names()[:4] == ["a0_hat_1", "a1_hat_1", "a2_hat_1", "a0_hat_2"]
    rng = np.random.default_rng(2)
    ref = ftsmc.Sinusoid(offset=[0.3] * n, amplitude=[0.5] * n, frequency=0.7)
    for _ in range(100):
        q, dq, t = rng.normal(0, 1.5, n), rng.normal(0, 2.0, n), float(rng.uniform(0, 6))
        xc = np.abs(rng.normal(0, 2, 3 * n))
        tau, dxc = ctrl(t, q, dq, ref(t), xc)
        tau_o, dxc_o, _ = oracle.torque(ctrl, t, q, dq, ref(t), xc)
        scale = max(1.0, np.max(np.abs(tau_o)))
        np.testing.assert_allclose(tau, tau_o, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(dxc, dxc_o, rtol=1e-12, atol=1e-12)
    with pytest.raises(
        ftsmc.ParameterError, match=r"adaptation must be one of 'paper', 'per_joint', 'torque'; got 'joint'"
    ):
        ANFNFSMCParams(adaptation="joint")
    r = ftsmc.simulate(
        ftsmc.paper_two_link(),
        ANFNFSMC(NOMINAL, adaptation="per_joint"),
        PaperExponential(),
        [2.0, 0.5],
        T=6.0,
        dt=1e-3,
        disturbance="paper",
    )
    # it converges on the paper's experiment too (its switching chatters, as the paper's law's does)
    assert r.xc.shape[1] == 6 and {w["kind"] for w in r.warnings} <= {"chattering"}


def test_the_adaptive_bound_starts_where_asked():
    c = ftsmc.ANFNFSMC(NOMINAL, a0_init=1.5, a2_init=0.25)
    np.testing.assert_array_equal(c.initial_state(0.0, np.zeros(2), np.zeros(2), None), [1.5, 0.0, 0.25])
    per = ftsmc.ANFNFSMC(NOMINAL, a1_init=2.0, adaptation="per_joint")
    np.testing.assert_array_equal(per.initial_state(0.0, np.zeros(2), np.zeros(2), None), [0, 2, 0, 0, 2, 0])
    res = ftsmc.Scenario(T=0.01, dt=1e-3, params={"a0_init": 1.5}).run()
    assert res.xc[0].tolist() == [1.5, 0.0, 0.0] and res.xc[-1][0] > 1.5
    with pytest.raises(ftsmc.ScenarioError, match=r"params.a0_init: a0_init must lie in \[0, 1e\+06\]; got -1"):
        ftsmc.Scenario(params={"a0_init": -1})


@pytest.mark.parametrize("kind", KINDS)
def test_the_lean_step_is_the_checked_call_to_the_bit(kind):
    robot = ftsmc.load_robot("panda")
    ctrl = make_controller(kind, robot)
    rng = np.random.default_rng(5)
    ref = ftsmc.Sinusoid(offset=[0.3] * 7, amplitude=[0.5] * 7, frequency=0.7)
    for _ in range(20):
        q, dq, t = rng.normal(0, 1, 7), rng.normal(0, 1, 7), float(rng.uniform(0, 3))
        xc = np.abs(rng.normal(0, 1, ctrl.n_states))
        tau, dxc = ctrl(t, q, dq, ref(t), xc)
        out = ctrl.step(t, np.concatenate([q, dq, xc]), np.ascontiguousarray(np.stack(ref(t))))
        np.testing.assert_array_equal(out[:7], tau)
        np.testing.assert_array_equal(out[14:], dxc)
    with pytest.raises(ftsmc.ShapeError, match=r"y, r: expected float64 arrays of shapes \(\d+,\) and \(3, 7\), got"):
        ctrl.step(0.0, np.zeros(3), np.zeros((3, 7)))
    with pytest.raises(TypeError, match="overrides step"):
        type("Mine", (type(ctrl),), {"step": lambda self, *a: None})
