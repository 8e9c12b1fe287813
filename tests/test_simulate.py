import math

import numpy as np
import oracle
import pytest
from conftest import prismatic_mass

import ftsmc
from ftsmc import (
    ANFNFSMC,
    ComputedTorque,
    Constant,
    PaperExponential,
    ParameterError,
    Result,
    ResultFileError,
    ShapeError,
    SimulationDivergedError,
    simulate,
)
from ftsmc.functions import psi_eps

KP, KD = 4.0, 1.0  # underdamped: wn = 2, zeta = 0.25


def _closed_form(t, x0):
    wn, zeta = math.sqrt(KP), KD / (2 * math.sqrt(KP))
    wd = wn * math.sqrt(1 - zeta**2)
    return np.exp(-zeta * wn * t) * x0 * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))


def test_rk4_is_fourth_order_on_a_linear_system():
    robot = prismatic_mass(2.0)
    ctrl = ComputedTorque(robot, kp=KP, kd=KD)  # plant = nominal: x'' = -kp x - kd x' exactly
    errs = []
    for dt in (0.1, 0.05, 0.025):
        r = simulate(robot, ctrl, Constant([0.0]), [1.0], T=3.0, dt=dt)
        errs.append(np.max(np.abs(r.q[:, 0] - _closed_form(r.t, 1.0))))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.8) and np.all(orders < 4.3), (errs, orders)


def test_same_inputs_same_arrays(plant, nominal):
    kw = dict(T=0.3, dt=1e-3, disturbance="paper", noise_std=(1e-4, 1e-3), seed=5)
    a = simulate(plant, ANFNFSMC(nominal), PaperExponential(), [2.0, 0.5], **kw)
    b = simulate(plant, ANFNFSMC(nominal), PaperExponential(), [2.0, 0.5], **kw)
    for k in ("t", "q", "dq", "s", "tau", "xc"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    c = simulate(plant, ANFNFSMC(nominal), PaperExponential(), [2.0, 0.5], **{**kw, "seed": 6})
    assert not np.array_equal(a.q, c.q)


def test_sdot_identity_along_a_closed_loop(nominal):
    """Plant = nominal, d = 0: ṡ = −α1|e|^(γ1−1)s − ψε(ϖ)R − ϑ(â0+â1‖q‖+â2‖q̇‖²)s̄/‖s̄‖ per joint (SPEC),
    checked by central differences of the logged s before the reaching time."""
    ctrl = ANFNFSMC(nominal)
    p = ctrl.params
    dt = 1e-5
    r = simulate(nominal, ctrl, PaperExponential(), [2.0, 0.5], T=0.1, dt=dt)
    e, de, s, xc = r.e, r.de, r.s, r.xc
    T = ctrl.terms(e, de)
    R = (p.alpha2 * np.abs(s) ** p.r2 + p.c2 * np.abs(s) ** p.phi2) * np.sign(s)
    theta = T.beta / T.eta1 * T.varpi
    sbar = theta * s
    nsb = np.linalg.norm(sbar, axis=1, keepdims=True)
    rho = (
        xc[:, :1]
        + xc[:, 1:2] * np.linalg.norm(r.q, axis=1, keepdims=True)
        + xc[:, 2:3] * np.sum(r.dq**2, axis=1, keepdims=True)
    )
    expected = -p.alpha1 * np.abs(e) ** (T.gamma1 - 1) * s - psi_eps(T.varpi, p.eps) * R - theta * rho * sbar / nsb
    sdot = (s[2:] - s[:-2]) / (2 * dt)
    # finite differences are only valid where the law is smooth: away from switches of η1, γ1
    # (in *any* joint, as joints couple through M0 and s̄/‖s̄‖) and from zeros of g and s
    kink = np.zeros(len(s), bool)
    for a in (T.eta1, T.gamma1, np.sign(T.g), np.sign(s)):
        kink[1:] |= np.any(a[1:] != a[:-1], axis=1)
    near = np.convolve(kink, np.ones(9), mode="same") > 0
    smooth = ~near[1:-1]
    assert smooth.mean() > 0.99
    np.testing.assert_allclose(sdot[smooth], expected[1:-1][smooth], rtol=1e-4, atol=1e-6)
    assert np.all(np.abs(s[-1]) < np.abs(s[0]))  # and it is reaching


def test_applied_torque_is_logged_and_saturated(plant, nominal):
    r = simulate(plant, ANFNFSMC(nominal), PaperExponential(), [2.0, 0.5], T=0.2, dt=1e-3, torque_limit=[50, 20])
    assert np.max(np.abs(r.tau[:, 0])) == pytest.approx(50.0)
    assert np.max(np.abs(r.tau[:, 1])) <= 20.0
    # logged tau is what the integrator used at the sample instant: replaying the first step by hand
    ctrl = ANFNFSMC(nominal)
    tau0, _ = ctrl(0.0, np.array([2.0, 0.5]), np.zeros(2), PaperExponential()(0.0), np.zeros(3))
    np.testing.assert_allclose(r.tau[0], np.clip(tau0, [-50, -20], [50, 20]))


def test_zero_order_hold_holds_torque(plant, nominal):
    r = simulate(
        plant,
        ANFNFSMC(nominal),
        PaperExponential(),
        [2.0, 0.5],
        T=0.1,
        dt=1e-3,
        control_period=5e-3,
        disturbance="paper",
    )
    # torque piecewise constant over each control period of 5 steps
    blocks = r.tau[:-1].reshape(-1, 5, 2)
    assert np.all(blocks == blocks[:, :1, :])
    assert not np.all(blocks[1:, 0] == blocks[:-1, 0])
    # controller states advance only at the control rate (forward Euler)
    xb = r.xc[:-1].reshape(-1, 5, 3)
    assert np.all(xb == xb[:, :1, :])


def test_decimated_logging_keeps_every_kth(plant, nominal):
    full = simulate(plant, ANFNFSMC(nominal), PaperExponential(), [2.0, 0.5], T=0.1, dt=1e-3)
    dec = simulate(plant, ANFNFSMC(nominal), PaperExponential(), [2.0, 0.5], T=0.1, dt=1e-3, log_every=7)
    idx = list(range(0, 101, 7)) + [100]
    np.testing.assert_array_equal(dec.t, full.t[idx])
    np.testing.assert_array_equal(dec.q, full.q[idx])


def test_save_load_roundtrip(tmp_path, plant, nominal):
    r = simulate(plant, ANFNFSMC(nominal), PaperExponential(), [2.0, 0.5], T=0.05, dt=1e-3, disturbance="paper")
    path = r.save(tmp_path / "run.npz")
    back = Result.load(path)
    for k in ("t", "q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc"):
        np.testing.assert_array_equal(getattr(back, k), getattr(r, k))
    assert back.meta["controller"]["params"]["alpha2"] == 2.0
    assert back.meta["q0"] == [2.0, 0.5] and back.meta["disturbance"]["kind"] == "paper"
    assert [p.name for p in tmp_path.iterdir()] == ["run.npz"]  # no temp file left


def test_load_refuses_pickle_and_garbage(tmp_path):
    p = tmp_path / "evil.npz"
    np.savez(
        p,
        t=np.zeros(2),
        meta_json=np.array([{"a": 1}], dtype=object),
        **{k: np.zeros((2, 1)) for k in ("q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc")},
    )
    with pytest.raises(ResultFileError, match="pickled objects"):
        Result.load(p)
    g = tmp_path / "trunc.npz"
    g.write_bytes(b"PK\x03\x04garbage")
    with pytest.raises(ResultFileError, match="malformed or truncated"):
        Result.load(g)
    with pytest.raises(ResultFileError, match="not an ftsmc result"):
        np.savez(tmp_path / "other.npz", x=np.zeros(3))
        Result.load(tmp_path / "other.npz")


def test_input_errors(plant, nominal):
    c = ANFNFSMC(nominal)
    ref = PaperExponential()
    with pytest.raises(ShapeError, match="q0: expected 2 joint values, got 3"):
        simulate(plant, c, ref, [1, 2, 3])
    with pytest.raises(ParameterError, match="dt must be > 0; got 0"):
        simulate(plant, c, ref, [1, 2], dt=0)
    with pytest.raises(ParameterError, match="T must be > 0; got -1"):
        simulate(plant, c, ref, [1, 2], T=-1)
    with pytest.raises(ParameterError, match="control_period must be a whole multiple of dt = 0.001 s; got 0.0015"):
        simulate(plant, c, ref, [1, 2], T=0.1, dt=1e-3, control_period=1.5e-3)
    with pytest.raises(ParameterError, match="dt must divide T = 1 s into a whole number of steps; got 0.3"):
        simulate(plant, c, ref, [1, 2], T=1.0, dt=0.3)
    with pytest.raises(ShapeError, match="reference: expected 2 joints"):
        simulate(plant, c, ftsmc.Constant([0, 0, 0]), [1, 2])
    with pytest.raises(ParameterError, match="q0 must contain only finite numbers"):
        simulate(plant, c, ref, [float("nan"), 2])


def test_divergence_is_reported_with_remedy(plant, nominal):
    # I3 (q0 = [6, 5]) with a far too large step
    with pytest.raises(
        SimulationDivergedError, match=r"diverged at t = .* s: .*Remedy: use a smaller dt \(now 0.05 s\)"
    ):
        simulate(plant, ANFNFSMC(nominal), PaperExponential(), [6.0, 5.0], T=2.0, dt=0.05)


def _straightforward(plant, ctrl, ref, q0, T, dt, dist):
    """The plain way: RK4 in Python over [q, q̇, x_c], the numpy oracle law with CRBA + nonLinearEffects,
    and Robot.forward_dynamics; no compiled code, no batching, no pre-sampled references."""
    import oracle

    n = plant.nv
    y = np.concatenate([q0, np.zeros(n), ctrl.initial_state(0.0, q0, np.zeros(n), ref(0.0))])

    def f(t, y):
        q, v, xc = y[:n], y[n : 2 * n], y[2 * n :]
        tau, dxc, _ = oracle.torque(ctrl, t, q, v, ref(t), xc)
        return np.concatenate([v, plant.forward_dynamics(q, v, tau + dist(t, q, v)), dxc])

    out = [y]
    for k in range(int(round(T / dt))):
        t = k * dt
        k1 = f(t, y)
        k2 = f(t + dt / 2, y + dt / 2 * k1)
        k3 = f(t + dt / 2, y + dt / 2 * k2)
        k4 = f(t + dt, y + dt * k3)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(y)
    return np.array(out)


@pytest.mark.parametrize("kind", oracle.builtin_kinds())
def test_fast_path_equals_the_straightforward_loop(kind, plant, nominal):
    """Compiled kernels + RNEA + batched Pinocchio calls give the same trajectory as the plain loop
    to 1e-12 (relative), over the reaching phase (before the switching terms chatter, where
    rounding differences are amplified by sign changes)."""
    ctrl = ftsmc.make_controller(kind, nominal)
    dist = ftsmc.PaperDisturbance()
    q0 = np.array([2.0, 0.5])
    fast = simulate(plant, ctrl, PaperExponential(), q0, T=0.05, dt=1e-3, disturbance=dist)
    slow = _straightforward(plant, ctrl, PaperExponential(), q0, 0.05, 1e-3, dist)
    y = np.concatenate([fast.q, fast.dq, fast.xc], axis=1)
    np.testing.assert_allclose(y, slow, rtol=1e-12, atol=1e-12 * np.max(np.abs(slow)))


def test_options_and_keyword_overrides_are_not_mixed_silently():
    """An options object holds a run's options; a keyword that would change one of them beside it is an
    error naming it, not silently ignored."""
    import ftsmc

    plant, ctrl = ftsmc.paper_two_link(), ftsmc.ANFNFSMC(ftsmc.paper_two_link(True))
    opts = ftsmc.options.RunOptions(T=0.01, dt=1e-3)
    res = ftsmc.simulate(plant, ctrl, ftsmc.PaperExponential(), [1, 1], options=opts)
    assert res.t[-1] == pytest.approx(0.01) and len(res.t) == 11
    with pytest.raises(
        ftsmc.ParameterError,
        match=r"^options must be given alone .*; also given: dt, delay; pass "
        r"options=dataclasses.replace\(options, ...\)",
    ):
        ftsmc.simulate(plant, ctrl, ftsmc.PaperExponential(), [1, 1], options=opts, dt=5e-4, delay=2)


def test_encoders_quantise_what_the_law_reads_not_the_state():
    """``sensing = {encoder_counts = N}``: every joint angle the law reads is a whole number of counts
    of 2π/N rad (rounded to the nearest), its velocities are untouched, and the logged state is the
    true one; bad counts are refused naming the key."""
    import ftsmc

    plant = ftsmc.paper_two_link()
    n = 1024
    step = 2 * math.pi / n
    seen = []

    def law(t, q, dq, ref):
        seen.append((q.copy(), dq.copy()))
        return 40.0 * (ref[0] - q) - 9.0 * dq

    res = ftsmc.simulate(
        plant,
        law,
        ftsmc.Constant([0.3, -0.2]),
        [1.0, 0.5],
        T=0.05,
        dt=1e-3,
        control_period=2e-3,
        sensing={"encoder_counts": n},
    )
    qs = np.array([q for q, _ in seen])
    np.testing.assert_allclose(qs / step, np.rint(qs / step), rtol=0, atol=1e-9)
    assert np.any(np.abs(res.q[1:] / step - np.rint(res.q[1:] / step)) > 1e-3)  # the state is not quantised
    assert res.meta["sensing"] == {"encoder_counts": n}
    for bad in (3, 2.5, True, 2**41):
        with pytest.raises(
            ftsmc.ParameterError,
            match=r"^sensing.encoder_counts must be an integer in \[4, 2\^40\] "
            r"\[counts per revolution\]; got ",
        ):
            ftsmc.simulate(
                plant, law, ftsmc.Constant([0.3, -0.2]), [1.0, 0.5], T=0.01, dt=1e-3, sensing={"encoder_counts": bad}
            )
    with pytest.raises(ftsmc.ParameterError, match=r"^sensing.velocity must be one of 'measured', 'difference', "):
        ftsmc.simulate(
            plant, law, ftsmc.Constant([0.3, -0.2]), [1.0, 0.5], T=0.01, dt=1e-3, sensing={"velocity": "none"}
        )


def test_a_scenario_reads_its_sensing_table():
    import ftsmc

    scn = ftsmc.Scenario.from_toml('controller = "anfnfsmc"\nT = 0.02\ndt = 1e-3\n[sensing]\nencoder_counts = 16384\n')
    assert ftsmc.Scenario.from_toml(scn.to_toml()) == scn
    assert scn.sensing == {"encoder_counts": 16384}
    res = scn.run()
    assert res.meta["sensing"] == {"encoder_counts": 16384}
    with pytest.raises(ftsmc.ScenarioError, match=r"sensing.encoder_counts"):
        ftsmc.Scenario.from_dict({"sensing": {"encoder_counts": 0}})
