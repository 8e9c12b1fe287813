"""The ANFNFSMC's bound variants (not in the paper): bound_cap, velocity_term = "off", the
per-joint bound in torque units (adaptation = "torque") and the switching term's integral
(integral_rate), each checked against its definition at one instant, and in a closed loop against
the reference loop; the integral removes the offset a constant disturbance leaves."""

import numpy as np
import pytest

import ftsmc
from ftsmc.controllers.anfnfsmc import ANFNFSMC


@pytest.fixture(scope="module")
def panda():
    return ftsmc.load_robot("panda")


def _at(robot):
    rng = np.random.default_rng(3)
    n = robot.nv
    q = robot.neutral() + 0.1 * rng.standard_normal(n)
    dq = 0.5 * rng.standard_normal(n)
    ref = (q + 0.05 * rng.standard_normal(n), dq + 0.2 * rng.standard_normal(n), rng.standard_normal(n))
    return q, dq, ref


def test_the_torque_bound_is_a_torque_per_joint_capped_at_each_motor(panda):
    """τ(x_c) − τ(0) = −[min(ρ_i, cap·τmax_i) s̄_i/(|s̄_i| + δ)]_i in N·m, ρ_i = â0_i + â1_i‖q‖ + â2_i‖q̇‖²,
    |s̄_i| read off â0_i' = λ|s̄_i|, s̄_i of the sign of s_i."""
    n, lam, delta, share = panda.nv, 10.0, 1e-3, 0.5
    ctrl = ANFNFSMC(panda, adaptation="torque", adaptation_rate=lam, boundary_layer=delta, torque_cap=share)
    assert ctrl.model_terms == ("M",) and ctrl.n_states == 3 * n
    q, dq, ref = _at(panda)
    xc = np.abs(np.random.default_rng(4).standard_normal(3 * n)) * np.array([5.0, 1.0, 0.5] * n)
    xc[:3] = [500.0, 0.0, 0.0]  # joint 1's bound beyond its motor: capped
    tau, dxc, s = ctrl.outputs(0.1, q, dq, ref, xc)
    tau0, _, _ = ctrl.outputs(0.1, q, dq, ref, np.zeros(3 * n))
    asb = dxc[0::3] / lam
    sbar = asb * np.sign(s)
    rho = xc[0::3] + xc[1::3] * np.linalg.norm(q) + xc[2::3] * np.dot(dq, dq)
    effort = np.array(panda.limits()["effort"], dtype=float)
    rho = np.minimum(rho, share * effort)
    assert rho[0] == share * effort[0]
    np.testing.assert_allclose(tau - tau0, -rho * sbar / (asb + delta), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(dxc[1::3], lam * asb * np.linalg.norm(q), rtol=1e-12)


def test_the_integral_is_added_to_the_torque_and_integrates_the_switching_torque(panda):
    """adaptation = "torque", κ > 0: x_c = [bounds, v]; τ(v) − τ(0) = −v [N·m]; v' = κ τ_sw, with
    τ_sw = ρ_i s̄_i/(|s̄_i| + δ) as above; held at ±torque_cap·τmax_i when pushed further, free when
    pulled back."""
    n, lam, delta, share, kap = panda.nv, 10.0, 1e-3, 0.5, 40.0
    ctrl = ANFNFSMC(
        panda, adaptation="torque", adaptation_rate=lam, boundary_layer=delta, torque_cap=share, integral_rate=kap
    )
    assert ctrl.n_states == 4 * n and ctrl.state_names()[3 * n :] == [f"v_{i + 1}" for i in range(n)]
    assert ctrl.state_units()[3 * n :] == ["N·m"] * n
    np.testing.assert_array_equal(ctrl.initial_state(0.0, panda.neutral(), np.zeros(n), None)[3 * n :], 0.0)
    q, dq, ref = _at(panda)
    bounds = np.abs(np.random.default_rng(4).standard_normal(3 * n)) * np.array([5.0, 1.0, 0.5] * n)
    effort = np.array(panda.limits()["effort"], dtype=float)
    v = np.random.default_rng(5).uniform(-1.0, 1.0, n) * 0.3 * share * effort
    tau_v, dxc, s = ctrl.outputs(0.1, q, dq, ref, np.concatenate([bounds, v]))
    tau_0, dxc0, _ = ctrl.outputs(0.1, q, dq, ref, np.concatenate([bounds, np.zeros(n)]))
    np.testing.assert_allclose(tau_v - tau_0, -v, rtol=1e-9, atol=1e-9)
    asb = dxc[0 : 3 * n : 3] / lam
    rho = np.minimum(bounds[0::3] + bounds[1::3] * np.linalg.norm(q) + bounds[2::3] * np.dot(dq, dq), share * effort)
    tau_sw = rho * asb * np.sign(s) / (asb + delta)
    np.testing.assert_allclose(dxc[3 * n :], kap * tau_sw, rtol=1e-12)
    np.testing.assert_array_equal(dxc0[3 * n :], dxc[3 * n :])  # v' does not depend on v
    at_limit = share * effort * np.sign(tau_sw)  # every v_i at its limit, on the side τ_sw pushes to
    _, held, _ = ctrl.outputs(0.1, q, dq, ref, np.concatenate([bounds, at_limit]))
    np.testing.assert_array_equal(held[3 * n :], 0.0)
    _, back, _ = ctrl.outputs(0.1, q, dq, ref, np.concatenate([bounds, -at_limit]))
    np.testing.assert_allclose(back[3 * n :], kap * tau_sw, rtol=1e-12)


def test_the_integral_of_the_papers_switching_term_is_an_acceleration(plant, nominal):
    """adaptation = "paper", κ > 0: x_c = [â0, â1, â2, v]; τ(v) − τ(0) = −M0 v; v' = κ ρ s̄/(‖s̄‖ + δ),
    held at ±bound_cap."""
    q, dq, ref = np.array([1.0, -0.3]), np.array([2.0, -1.5]), (np.array([0.8, 0.1]), np.array([0.5, 0.2]), np.zeros(2))
    kap, delta = 7.0, 0.05
    ctrl = ANFNFSMC(nominal, integral_rate=kap, boundary_layer=delta, bound_cap=30.0)
    assert ctrl.n_states == 5 and ctrl.state_units()[3:] == ["rad/s²"] * 2
    a = np.array([2.0, 1.0, 0.5])
    v = np.array([3.0, -2.0])
    tau_v, dxc, _ = ctrl.outputs(0.0, q, dq, ref, np.concatenate([a, v]))
    tau_0, _, _ = ctrl.outputs(0.0, q, dq, ref, np.concatenate([a, np.zeros(2)]))
    M0 = nominal.mass_matrix(q)
    np.testing.assert_allclose(tau_v - tau_0, -M0 @ v, rtol=1e-9)
    paper = ANFNFSMC(nominal, boundary_layer=delta, bound_cap=30.0)
    u_sw = np.linalg.solve(M0, paper.outputs(0.0, q, dq, ref, np.zeros(3))[0] - paper.outputs(0.0, q, dq, ref, a)[0])
    np.testing.assert_allclose(dxc[3:], kap * u_sw, rtol=1e-7, atol=1e-9)
    _, held, _ = ctrl.outputs(0.0, q, dq, ref, np.concatenate([a, 30.0 * np.sign(dxc[3:])]))
    np.testing.assert_array_equal(held[3:], 0.0)


def test_the_integral_removes_the_offset_of_a_constant_disturbance(plant, nominal):
    """A constant torque the law does not know: with a boundary layer the bound alone leaves an offset
    (its switching term is continuous); the integral takes it out."""
    kw = dict(T=6.0, dt=1e-3, disturbance={"kind": "step", "amplitude": [8.0, -5.0], "t0": 0.0, "duration": 10.0})
    ref = ftsmc.PaperExponential()
    gains = dict(adaptation="torque", adaptation_rate=5.0, boundary_layer=0.5, torque_cap=1.0)
    late = {}
    for kap in (0.0, 5.0):
        r = ftsmc.simulate(plant, ANFNFSMC(nominal, integral_rate=kap, **gains), ref, [1.0, 0.0], **kw)
        k = r.t >= 4.0
        late[kap] = float(np.sqrt((r.e[k] ** 2).mean()))
    assert late[0.0] > 1e-3  # the offset
    assert late[5.0] < late[0.0] / 100


def test_the_cap_bounds_the_switching_gain_and_the_velocity_term_can_be_off(plant, nominal):
    q, dq, ref = np.array([1.0, -0.3]), np.array([2.0, -1.5]), (np.array([0.8, 0.1]), np.array([0.5, 0.2]), np.zeros(2))
    big = np.array([100.0, 50.0, 20.0])
    capped = ANFNFSMC(nominal, bound_cap=40.0)
    paper = ANFNFSMC(nominal)
    # ρ = 100 + 50‖q‖ + 20‖q̇‖² > 40: the capped law asks what the paper's asks at ρ = 40 exactly
    np.testing.assert_allclose(
        capped.outputs(0.0, q, dq, ref, big)[0],
        paper.outputs(0.0, q, dq, ref, np.array([40.0, 0.0, 0.0]))[0],
        rtol=1e-12,
    )
    off = ANFNFSMC(nominal, velocity_term="off")
    tau_a, dxc, _ = off.outputs(0.0, q, dq, ref, big)
    tau_b, _, _ = off.outputs(0.0, q, dq, ref, np.array([100.0, 50.0, 0.0]))
    np.testing.assert_array_equal(tau_a, tau_b)  # â2 does not enter
    assert dxc[2] == 0.0 and dxc[0] > 0  # nor is it adapted


def test_a_batch_refuses_mixed_adaptation_modes(plant, nominal):
    a, b = ANFNFSMC(nominal), ANFNFSMC(nominal, adaptation="torque")
    with pytest.raises(ftsmc.ParameterError, match="controllers must"):
        ftsmc.simulate_batch(plant, [a, b], ftsmc.PaperExponential(), [[1.0, 0.0], [1.0, 0.0]], T=0.01, dt=1e-3)


@pytest.mark.parametrize(
    "params",
    [
        {"adaptation": "torque", "adaptation_rate": 10.0, "boundary_layer": 1e-3, "torque_cap": 0.3},
        {"velocity_term": "off", "bound_cap": 5.0, "adaptation_rate": 10.0},
        {"adaptation": "torque", "adaptation_rate": 10.0, "boundary_layer": 1e-2, "integral_rate": 50.0},
        {"integral_rate": 20.0, "bound_cap": 5.0, "adaptation_rate": 10.0, "boundary_layer": 1e-2},
        {
            "adaptation": "torque",
            "switching_on": "s",
            "adaptation_rate": 10.0,
            "boundary_layer": 1e-2,
            "integral_rate": 50.0,
        },
        {"switching_on": "s", "adaptation_rate": 10.0, "boundary_layer": 1e-2},
    ],
    ids=["torque", "capped_no_velocity_term", "torque_integral", "paper_integral", "torque_on_s", "paper_on_s"],
)
def test_the_variants_on_the_loop_equal_the_reference_loop(params, panda):
    import reference_loop
    from test_compiled import _same, on_reference

    ctrl = ANFNFSMC(panda, **params)
    q0 = panda.neutral() + 0.05
    ref = ftsmc.reference_from_dict(
        {"kind": "sinusoid", "offset": panda.neutral().tolist(), "amplitude": [0.2] * 7, "frequency": [0.4] * 7}
    )
    kw = dict(
        T=0.06,
        dt=1e-3,
        torque_limit="urdf",
        disturbance={"kind": "step", "amplitude": 20.0, "t0": 0.02, "duration": 0.01},
    )
    a = on_reference(ftsmc.simulate, panda, ctrl, ref, q0, **kw)
    b = ftsmc.simulate(panda, ctrl, ref, q0, **kw)
    _same(a, b)
    assert reference_loop is not None and np.all(np.isfinite(b.q))


def test_the_switching_term_on_s_reads_the_sliding_variable_per_joint(panda):
    """switching_on = "s", adaptation = "torque": τ(x_c) − τ(0) = −[min(ρ_i, cap·τmax_i) s_i/(|s_i| + δ)]_i,
    â0_i' = λ|s_i|; with δ = 0 the term is the one on s̄ (the same sign, each of magnitude ρ_i)."""
    n, lam, delta, share = panda.nv, 10.0, 0.05, 0.5
    q, dq, ref = _at(panda)
    xc = np.abs(np.random.default_rng(4).standard_normal(3 * n)) * np.array([5.0, 1.0, 0.5] * n)
    effort = np.array(panda.limits()["effort"], dtype=float)
    rho = np.minimum(xc[0::3] + xc[1::3] * np.linalg.norm(q) + xc[2::3] * np.dot(dq, dq), share * effort)
    kw = dict(adaptation="torque", adaptation_rate=lam, torque_cap=share)
    on_s = ANFNFSMC(panda, switching_on="s", boundary_layer=delta, **kw)
    tau, dxc, s = on_s.outputs(0.1, q, dq, ref, xc)
    tau0, _, s0 = on_s.outputs(0.1, q, dq, ref, np.zeros(3 * n))
    np.testing.assert_array_equal(s, s0)
    np.testing.assert_allclose(dxc[0::3], lam * np.abs(s), rtol=1e-15)
    np.testing.assert_allclose(tau - tau0, -rho * s / (np.abs(s) + delta), rtol=1e-9, atol=1e-9)
    on_sbar = ANFNFSMC(panda, boundary_layer=delta, **kw)
    tau_b, dxc_b, _ = on_sbar.outputs(0.1, q, dq, ref, xc)
    assert np.all(dxc_b[0::3] < dxc[0::3])  # |s̄_i| = ϑ_i |s_i| < |s_i| here: the layer's gain on s̄ is smaller
    hard = [ANFNFSMC(panda, switching_on=v, boundary_layer=0.0, **kw) for v in ("s", "sbar")]
    np.testing.assert_allclose(
        hard[0].outputs(0.1, q, dq, ref, xc)[0], hard[1].outputs(0.1, q, dq, ref, xc)[0], rtol=1e-12
    )


def test_the_papers_switching_term_on_s_is_an_acceleration_over_the_norm_of_s(plant, nominal):
    """adaptation = "paper", switching_on = "s": τ(â) − τ(0) = −M0 ρ s/(‖s‖ + δ), â' = λ‖s‖(1, ‖q‖, ‖q̇‖²)."""
    q, dq, ref = np.array([1.0, -0.3]), np.array([2.0, -1.5]), (np.array([0.8, 0.1]), np.array([0.5, 0.2]), np.zeros(2))
    lam, delta = 3.0, 0.02
    ctrl = ANFNFSMC(nominal, switching_on="s", adaptation_rate=lam, boundary_layer=delta)
    a = np.array([2.0, 1.0, 0.5])
    tau, dxc, s = ctrl.outputs(0.0, q, dq, ref, a)
    tau0, _, _ = ctrl.outputs(0.0, q, dq, ref, np.zeros(3))
    rho = a[0] + a[1] * np.linalg.norm(q) + a[2] * np.dot(dq, dq)
    ns = np.linalg.norm(s)
    np.testing.assert_allclose(tau - tau0, -nominal.mass_matrix(q) @ (rho * s / (ns + delta)), rtol=1e-9)
    np.testing.assert_allclose(dxc, lam * ns * np.array([1.0, np.linalg.norm(q), np.dot(dq, dq)]), rtol=1e-12)


def test_a_layer_on_s_leaves_a_smaller_offset_than_one_on_sbar(plant, nominal):
    """A constant torque the law does not know and no integral: inside the boundary layer the switching
    torque on s̄ = ϑ∘s is weaker (ϑ shrinks with g), so the offset it leaves is larger than on s."""
    kw = dict(T=6.0, dt=1e-3, disturbance={"kind": "step", "amplitude": [8.0, -5.0], "t0": 0.0, "duration": 10.0})
    gains = dict(adaptation="torque", adaptation_rate=1e-9, a0_init=20.0, boundary_layer=0.01)  # ρ_i = 20 N·m
    late = {}
    for on in ("sbar", "s"):
        r = ftsmc.simulate(
            plant, ANFNFSMC(nominal, switching_on=on, **gains), ftsmc.PaperExponential(), [1.0, 0.0], **kw
        )
        k = r.t >= 4.0
        late[on] = float(np.sqrt((r.e[k] ** 2).mean()))
    assert late["s"] < late["sbar"] / 2.5  # 8.0e-4 against 2.6e-3 rad
