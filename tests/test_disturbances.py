"""The disturbance and uncertainty vocabulary: per-joint sinusoids, steps and pulses, band-limited
random torque, the plant's joint friction and a measurement delay, each checked against its
definition or a second implementation."""

import numpy as np
import pytest

import ftsmc
from ftsmc import ParameterError, Scenario, ScenarioError
from ftsmc.disturbances import as_disturbance
from ftsmc.sweep import Grid, sweep


def test_sinusoid_step_pulse_and_sum_are_their_formulas():
    t = np.linspace(0.0, 3.0, 301)
    d = as_disturbance(
        {"kind": "sinusoid", "amplitude": [2.0, 0.5], "frequency": [1.0, 3.0], "phase": [0.0, 1.0], "offset": 0.25}
    )
    expect = 0.25 + np.array([2.0, 0.5]) * np.sin(2 * np.pi * np.array([1.0, 3.0]) * t[:, None] + [0.0, 1.0])
    np.testing.assert_allclose(d.sample(t, 2), expect, rtol=0, atol=1e-15)
    step = as_disturbance({"kind": "step", "amplitude": [4.0, -1.0], "t0": 1.0})
    pulse = as_disturbance({"kind": "step", "amplitude": 10.0, "t0": 1.0, "duration": 0.5})
    assert step.sample(np.array([0.999, 1.0, 2.5]), 2).tolist() == [[0, 0], [4, -1], [4, -1]]
    assert pulse.sample(np.array([0.99, 1.0, 1.49, 1.5]), 3)[:, 0].tolist() == [0, 10, 10, 0]
    both = as_disturbance({"kind": "sum", "parts": [d.to_dict(), pulse.to_dict()]})
    np.testing.assert_array_equal(both.sample(t, 2), d.sample(t, 2) + pulse.sample(t, 2))
    # one value per joint, or one for all: anything else is refused when the arm is known
    with pytest.raises(ParameterError, match=r"amplitude must have 1 value or one per joint \(3\); got \[2.0, 0.5\]"):
        d.sample(t, 3)


def test_random_torque_has_its_std_bandwidth_and_seed():
    d = as_disturbance({"kind": "random", "std": [0.5, 2.0], "bandwidth": 4.0, "seed": 7})
    t = np.arange(0.0, 200.0, 0.01)
    x = d.sample(t, 2)
    assert np.allclose(x.std(axis=0), [0.5, 2.0], rtol=0.15) and np.all(np.abs(x.mean(axis=0)) < [0.1, 0.4])
    spectrum = np.abs(np.fft.rfft(x[:, 1] * np.hanning(t.size))) ** 2
    f = np.fft.rfftfreq(t.size, 0.01)
    assert spectrum[f > 4.2].sum() < 1e-6 * spectrum.sum()  # nothing above the bandwidth
    assert spectrum[(f > 0.5) & (f < 3.5)].sum() > 0.5 * spectrum.sum()  # spread within it
    np.testing.assert_array_equal(x, as_disturbance(d.to_dict()).sample(t, 2))  # seeded: the same again
    assert not np.allclose(x, as_disturbance({**d.to_dict(), "seed": 8}).sample(t, 2))


@pytest.mark.parametrize(
    "bad, message",
    [
        (
            {"kind": "step", "amplitud": 1.0},
            r"amplitud must be a key of a 'step' disturbance \(amplitude, t0, duration\)",
        ),
        ({"kind": "random", "std": -1.0}, r"std must contain only standard deviations \[N·m\] >= 0; got -1.0"),
        ({"kind": "sinusoid", "frequency": [1.0, -2.0]}, r"frequency must contain only frequencies \[Hz\] >= 0"),
        ({"kind": "step", "duration": 0.0}, r"duration must be > 0; got 0"),
        ({"kind": "random", "seed": -3}, r"seed must be an integer >= 0; got -3"),
        ({"kind": "wave"}, r"unknown disturbance kind 'wave'; choose one of: none, paper, sinusoid, step, random, sum"),
    ],
)
def test_bad_disturbances_are_refused(bad, message):
    with pytest.raises(ftsmc.FtsmcError, match=message):
        as_disturbance(bad)
    with pytest.raises(ScenarioError, match="^disturbance: "):
        Scenario(disturbance=bad)


def test_friction_is_the_plant_torque_it_is_said_to_be(plant, nominal):
    """Friction in the plant ≡ the same torque given as a state-dependent disturbance."""
    visc, coul, eps = np.array([3.0, 1.5]), np.array([8.0, 4.0]), 0.01
    ctrl = ftsmc.ANFNFSMC(nominal)
    ref = ftsmc.PaperExponential()
    kw = dict(T=1.0, dt=1e-3)
    a = ftsmc.simulate(
        plant,
        ctrl,
        ref,
        [2.0, 0.5],
        friction={"viscous": visc.tolist(), "coulomb": coul.tolist(), "smoothing": eps},
        **kw,
    )

    def d(t, q, v):
        return -(visc * v + coul * np.tanh(v / eps))

    b = ftsmc.simulate(plant, ctrl, ref, [2.0, 0.5], disturbance=d, **kw)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    free = ftsmc.simulate(plant, ctrl, ref, [2.0, 0.5], **kw)
    assert np.abs(a.q - free.q).max() > 1e-4 and a.meta["friction"]["viscous"] == visc.tolist()
    with pytest.raises(ParameterError, match=r"friction.coulomb must have 1 value or one per joint \(2\)"):
        ftsmc.simulate(plant, ctrl, ref, [2.0, 0.5], friction={"coulomb": [1.0, 2.0, 3.0]}, **kw)


def test_a_delayed_law_sees_the_state_k_periods_before(plant, nominal):
    ctrl = ftsmc.make_controller("computed_torque", nominal)
    ref = ftsmc.PaperExponential()
    hold, k = 4, 3
    res = ftsmc.simulate(plant, ctrl, ref, [2.0, 0.5], T=0.5, dt=1e-3, control_period=hold * 1e-3, delay=k)
    for m in (0, 1, k, k + 1, 20, 100):
        i, j = m * hold, max(0, m - k) * hold  # the sample instant, and the one it measured
        tau, _ = ctrl(res.t[i], res.q[j], res.dq[j], ref(res.t[i]), np.zeros(0))
        np.testing.assert_allclose(res.tau[i], tau, rtol=0, atol=1e-9)
    undelayed = ftsmc.simulate(plant, ctrl, ref, [2.0, 0.5], T=0.5, dt=1e-3, control_period=hold * 1e-3)
    assert np.abs(undelayed.q - res.q).max() > 1e-3 and res.meta["delay"] == k
    with pytest.raises(ParameterError, match=r"delay must be 0 without a control_period"):
        ftsmc.simulate(plant, ctrl, ref, [2.0, 0.5], T=0.5, dt=1e-3, delay=1)


def test_the_vocabulary_in_scenarios_toml_and_sweeps(tmp_path):
    base = Scenario(
        T=0.3,
        dt=1e-3,
        control_period=2e-3,
        friction={"viscous": 1.0, "coulomb": [2.0, 1.0]},
        disturbance={
            "kind": "sum",
            "parts": [
                {"kind": "step", "amplitude": [20.0, 5.0], "t0": 0.1, "duration": 0.02},
                {"kind": "random", "std": 2.0, "bandwidth": 8.0},
            ],
        },
    )
    again = Scenario.from_toml(base.to_toml())
    assert again == base
    np.testing.assert_array_equal(again.run().q, base.run().q)
    t = sweep(
        Grid(base, {"delay": [0, 2], "disturbance.parts": [base.disturbance["parts"][:1], base.disturbance["parts"]]}),
        tmp_path,
        workers=1,
        progress=False,
    )
    assert len(t) == 4 and not t.failed() and sorted(r["delay"] for r in t.rows) == [0, 0, 2, 2]
    iae = {(r["delay"], len(r["disturbance.parts"])): r["iae"][0] for r in t.rows}
    assert iae[(2, 2)] != iae[(0, 2)] and iae[(0, 1)] != iae[(0, 2)]


def test_the_built_in_references_and_the_paper_disturbance_sample_what_they_return_at_each_instant():
    """What the loop is fed ahead of it (``sample``, in its contiguous (samples, 3, nv) layout) is what
    each returns called at one instant (to an ulp: a vector's exp or sin may round otherwise than a
    scalar's), and to the bit what the straightforward broadcast formula gives."""
    from ftsmc.references import PaperExponential, Quintic, Sinusoid

    rng = np.random.default_rng(4)
    t = np.concatenate([[0.0], np.sort(rng.uniform(-1.0, 8.0, 400))])
    n = 7
    refs = [
        PaperExponential(1.25),
        Sinusoid(
            offset=rng.normal(size=n).tolist(),
            amplitude=rng.uniform(0, 1, n).tolist(),
            frequency=rng.uniform(0, 3, n).tolist(),
            phase=rng.normal(size=n).tolist(),
        ),
        Quintic(start=rng.normal(size=n).tolist(), goal=rng.normal(size=n).tolist(), duration=3.0, t0=0.5),
    ]
    for ref in refs:
        out = ref.sample(t)
        assert out.shape == (t.size, 3, ref.nv) and out.flags.c_contiguous
        for i in (0, 1, 57, 400):
            np.testing.assert_allclose(out[i], np.stack(ref(float(t[i]))), rtol=1e-15, atol=1e-15)
    s = refs[1]
    w, amp = 2.0 * np.pi * np.asarray(s.frequency), np.asarray(s.amplitude)
    arg = w * t[:, None] + np.asarray(s.phase)
    broadcast = np.stack(
        [np.asarray(s.offset) + amp * np.sin(arg), amp * w * np.cos(arg), -amp * w * w * np.sin(arg)], 1
    )
    np.testing.assert_array_equal(s.sample(t), broadcast)
    q = refs[2]
    tau = np.clip((t - q.t0) / q.duration, 0.0, 1.0)[:, None]
    a, dd, T = np.asarray(q.start), np.asarray(q.goal) - np.asarray(q.start), q.duration
    p, dp = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau), 30.0 * tau**2 * (1.0 - tau) ** 2 / T
    ddp = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
    np.testing.assert_array_equal(q.sample(t), np.stack([a + dd * p, dd * dp, dd * ddp], 1))
    for scale in (1.0, 0.3):
        d = as_disturbance({"kind": "paper", "scale": scale})
        for joints in (1, 2, 7):
            got = d.sample(t, joints)
            assert got.shape == (t.size, joints)
            for i in (0, 99, 400):
                want = d(float(t[i]), np.zeros(joints), np.zeros(joints))
                np.testing.assert_allclose(got[i], want, rtol=1e-15, atol=1e-14)
            pattern = np.stack(
                [5 * np.cos(2 * t) + 2 * np.sin(2 * np.pi * t), 3 * np.sin(2 * t) + 2 * np.sin(np.pi * t)], 1
            )
            expect = pattern[:, np.arange(joints) % 2]
            np.testing.assert_array_equal(got, expect if scale == 1.0 else scale * expect)
