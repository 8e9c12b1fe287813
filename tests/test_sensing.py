"""Sensing and actuators (ftsmc.sensing): each velocity estimator against its definition, the motors'
step and ramp responses, the options' checks, the estimate in the Result and its metric."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

import ftsmc
from ftsmc import _compiled
from ftsmc.errors import ParameterError, ScenarioError
from ftsmc.options import RunOptions

differentiate = _compiled.differentiate
ROOT = Path(__file__).resolve().parents[1]


def test_the_filtered_difference_is_its_transfer_function():
    """V(z)/Q(z) = (α/h)(1 − z⁻¹)/(1 − (1 − α) z⁻¹), α = h/(h + 1/(2π fc)), from rest at the first angle."""
    h, fc = 1e-3, 40.0
    t = np.arange(2000) * h
    q = 0.3 + np.sin(3.0 * t) + 0.2 * np.sign(np.sin(17.0 * t))
    alpha = h / (h + 1.0 / (2.0 * math.pi * fc))
    want = signal.lfilter([alpha / h, -alpha / h], [1.0, -(1.0 - alpha)], q - q[0])
    got = differentiate(q, h, "difference", cutoff=fc)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    # its gain at a frequency below the cutoff: the derivative's, lagged by the filter
    w = 2.0 * math.pi * 2.0
    _, H = signal.freqz([alpha / h, -alpha / h], [1.0, -(1.0 - alpha)], worN=[w * h])
    assert abs(abs(H[0]) - w / math.hypot(1.0, w / (2.0 * math.pi * fc))) < 0.02 * w


def _settled(t, err, tol):
    """The first time after which |err| <= tol for good (nan if never)."""
    out = np.abs(err) > tol
    if out[-1]:
        return math.nan
    k = np.flatnonzero(out)
    return t[0] if k.size == 0 else t[k[-1] + 1]


@pytest.mark.parametrize("h", [1e-3, 2.5e-4])
def test_levant_is_exact_after_a_finite_time_on_a_signal_of_bounded_second_derivative(h):
    """f = sin t + 0.5 sin 2t (|f̈| ≤ 3 = L): z1 reaches ḟ within an error of the order L·h, and stays."""
    L = 3.0
    t = np.arange(int(round(6.0 / h))) * h
    f = np.sin(t) + 0.5 * np.sin(2.0 * t)
    df = np.cos(t) + np.cos(2.0 * t)
    v = differentiate(f, h, "levant", lipschitz=L)
    ts = _settled(t, v - df, 10.0 * L * h)
    assert ts < 3.0, ts  # from a velocity error of 2 rad/s
    late = np.abs(v - df)[t > 3.0].max()
    assert late < 10.0 * L * h


def test_levant_accuracy_scales_with_the_sample_period():
    L = 3.0
    errs = []
    for h in (1e-3, 2.5e-4):
        t = np.arange(int(round(6.0 / h))) * h
        v = differentiate(np.sin(t) + 0.5 * np.sin(2.0 * t), h, "levant", lipschitz=L)
        errs.append(np.abs(v - (np.cos(t) + np.cos(2.0 * t)))[t > 3.0].max())
    assert errs[1] < 0.5 * errs[0]  # four times finer sampling: at least twice as accurate


def test_the_fixed_time_differentiator_converges_within_one_bound_from_initial_errors_over_decades():
    """z1 starts at 0: an initial velocity error v0 from 0.1 to 1e4 rad/s (five decades). The uniform
    robust exact differentiator settles within one time for all of them, its settling time levelling
    off as v0 grows (fixed time); Levant's grows without bound (past the 8 s horizon from 100 rad/s)."""
    h, L = 1e-4, 2.0
    t = np.arange(int(round(8.0 / h))) * h
    fixed, levant = [], []
    for v0 in (0.1, 1.0, 10.0, 100.0, 1e3, 1e4):
        f = v0 * t + np.sin(t)  # |f̈| ≤ 1 < L
        df = v0 + np.cos(t)
        fixed.append(_settled(t, differentiate(f, h, "fixed_time", lipschitz=L, beta=10.0) - df, 0.01))
        levant.append(_settled(t, differentiate(f, h, "levant", lipschitz=L) - df, 0.01))
    assert all(math.isfinite(x) for x in fixed) and max(fixed) < 1.0, fixed  # one bound over five decades
    assert fixed[-1] - fixed[-2] < 0.05 * fixed[-1], fixed  # levelled off: ten times the error, ~the same time
    assert levant[2] > 3.0 * fixed[2] and all(math.isnan(x) for x in levant[3:]), levant


def test_fixed_time_with_beta_zero_is_levant():
    h = 1e-3
    t = np.arange(3000) * h
    f = np.sin(2 * t)
    a = differentiate(f, h, "levant", lipschitz=5.0)
    b = differentiate(f, h, "fixed_time", lipschitz=5.0, beta=1e-300)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def _step_law(t, q, dq, ref):
    return np.array([0.0, 0.0]) if t < 0.0105 else np.array([10.0, -4.0])


@pytest.fixture(scope="module")
def arm(plant):
    return plant


def test_the_motor_lag_step_response_is_one_minus_exp(arm):
    """A command stepping at t1 through a 50 Hz lag: τ_m = τ*(1 − e^(−(t − t1)/τ)), τ = 1/(2π·50 Hz)."""
    dt = 1e-4
    res = ftsmc.simulate(
        arm, _step_law, ftsmc.PaperExponential(), [0.5, 0.2], T=0.1, dt=dt, actuator={"bandwidth": 50.0}
    )
    t1 = 0.0105
    k = np.flatnonzero(res.t >= t1 - 1e-12)
    tau_c = 1.0 / (2.0 * math.pi * 50.0)
    want = np.outer(1.0 - np.exp(-(res.t[k] - res.t[k[0]]) / tau_c), [10.0, -4.0])
    np.testing.assert_allclose(res.tau[k], want, rtol=0, atol=1e-9)
    assert np.all(res.tau[: k[0]] == 0.0)


def test_the_slew_limit_ramps_the_torque(arm):
    dt = 1e-4
    res = ftsmc.simulate(
        arm, _step_law, ftsmc.PaperExponential(), [0.5, 0.2], T=0.05, dt=dt, actuator={"slew_rate": [1000.0, 200.0]}
    )
    k0 = int(np.flatnonzero(res.t >= 0.0105 - 1e-12)[0])
    n = np.arange(len(res.t) - k0) + 1
    want = np.stack([np.minimum(1000.0 * dt * n, 10.0), -np.minimum(200.0 * dt * n, 4.0)], axis=1)
    np.testing.assert_allclose(res.tau[k0:], want, rtol=0, atol=1e-9)


def test_a_run_logs_the_estimate_and_its_error_is_a_metric(arm, tmp_path):
    ctrl = ftsmc.ANFNFSMC(ftsmc.paper_two_link(nominal=True))
    res = ftsmc.simulate(
        arm,
        ctrl,
        ftsmc.PaperExponential(),
        [2.0, 0.5],
        T=1.0,
        dt=1e-4,
        control_period=1e-3,
        sensing={"encoder_counts": 16384, "velocity": "fixed_time", "lipschitz": 200.0},
    )
    assert res.dq_est is not None and res.dq_est.shape == res.dq.shape
    m = res.metrics()
    err = res.dq_est - res.dq
    assert m.velocity_error_rms == pytest.approx(np.sqrt(np.trapezoid(err**2, res.t, axis=0) / 1.0).tolist())
    assert m.velocity_error_late_rms is not None and max(m.velocity_error_late_rms) < 0.5
    assert res.meta["sensing"]["velocity"] == "fixed_time" and res.meta["sensing"]["beta"] == 1.0
    back = ftsmc.Result.load(res.save(tmp_path / "run.npz"))
    np.testing.assert_array_equal(back.dq_est, res.dq_est)
    plain = ftsmc.simulate(arm, ctrl, ftsmc.PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-4)
    assert plain.dq_est is None and plain.metrics().velocity_error_rms is None
    assert ftsmc.Result.load(plain.save(tmp_path / "plain.npz")).dq_est is None


@pytest.mark.parametrize(
    "sensing, message",
    [
        (
            {"velocity": "kalman"},
            "sensing.velocity must be one of 'measured', 'difference', 'levant', 'fixed_time'; got 'kalman'",
        ),
        (
            {"velocity": "levant"},
            "sensing.lipschitz must be given with velocity = 'levant' (a bound L on |q̈| of every joint "
            "[rad/s²]); got None",
        ),
        ({"velocity": "levant", "lipschitz": -1.0}, "sensing.lipschitz must lie in (0, 1e+09] [rad/s²]; got -1.0"),
        (
            {"velocity": "levant", "lipschitz": 5.0, "cutoff": 3.0},
            "sensing.cutoff must not be given with velocity = 'levant' (its parameters: lipschitz, lambda1, "
            "lambda0); got 3.0",
        ),
        (
            {"velocity": "difference", "cutoff": 600.0},
            "sensing.cutoff must be below the Nyquist frequency 1/(2h) = 500 Hz of the sample period "
            "h = 0.001 s [Hz]; got 600.0",
        ),
        (
            {"speed": 1},
            "sensing.speed must not be given (keys: encoder_counts, velocity; the estimators' parameters: "
            "beta, cutoff, lambda0, lambda1, lipschitz); got 1",
        ),
    ],
)
def test_sensing_errors_name_the_key_the_range_and_the_value(sensing, message):
    with pytest.raises(ParameterError) as exc:
        RunOptions(T=1.0, dt=1e-4, control_period=1e-3, sensing=sensing)
    assert str(exc.value) == message


@pytest.mark.parametrize(
    "actuator, message",
    [
        ({"bandwidth": 0.0}, "actuator.bandwidth must contain only values in (0, 1e+06] [Hz]; got 0.0"),
        (
            {"slew_rate": [100.0, -1.0]},
            "actuator.slew_rate must contain only values in (0, 1e+12] [N·m/s]; got [100.0, -1.0]",
        ),
        ({"lag": 1.0}, "actuator.lag must not be given (keys: bandwidth, slew_rate); got 1.0"),
    ],
)
def test_actuator_errors_name_the_key_the_range_and_the_value(actuator, message):
    with pytest.raises(ParameterError) as exc:
        RunOptions(T=1.0, dt=1e-4, actuator=actuator)
    assert str(exc.value) == message


def test_an_actuator_per_joint_of_the_wrong_length_is_refused(arm):
    with pytest.raises(ParameterError, match=r"actuator.bandwidth must have 1 value or one per joint \(2\)"):
        ftsmc.simulate(
            arm,
            _step_law,
            ftsmc.PaperExponential(),
            [0.5, 0.2],
            T=0.01,
            dt=1e-4,
            actuator={"bandwidth": [1.0, 2.0, 3.0]},
        )


def test_a_scenario_reads_sensing_and_actuator_tables():
    scn = ftsmc.Scenario.from_toml(
        """
T = 0.05
dt = 1e-4
control_period = 0.001
[sensing]
encoder_counts = 16384
velocity = "fixed_time"
lipschitz = 200.0
[actuator]
bandwidth = 50.0
slew_rate = 5000.0
"""
    )
    res = scn.run()
    assert res.dq_est is not None
    assert res.meta["actuator"] == {"bandwidth": [50.0], "slew_rate": [5000.0]}
    with pytest.raises(ScenarioError, match="sensing.beta"):
        ftsmc.Scenario.from_dict({**scn.to_dict(), "sensing": {"velocity": "fixed_time", "lipschitz": 1.0, "beta": -2}})
    assert ftsmc.Scenario.from_dict(scn.to_dict()).to_dict() == scn.to_dict()


def test_experiment_5_4_velocity_free_tracks_as_well_as_the_full_state_law():
    """The issue's bar, on the shipped scenario: 14-bit encoders, no velocity measurement, 1 kHz: the
    IAE of the law fed by the fixed-time differentiator within 10 % of the full-state law's (the same
    scenario without sensing, sampled at 1 kHz too)."""
    free = ftsmc.Scenario.load(ROOT / "examples" / "scenarios" / "paper_5_4_velocity_free.toml")
    assert free.sensing["velocity"] == "fixed_time" and free.control_period == 1e-3
    full = free.replace(sensing=None).run().metrics()
    m = free.run().metrics()
    assert np.all(np.abs(np.array(m.iae) / np.array(full.iae) - 1.0) < 0.10), (m.iae, full.iae)
    assert max(m.velocity_error_rms) < 0.3


def test_a_sweep_over_estimator_and_motor_axes_tabulates_the_estimates_error(tmp_path):
    from ftsmc.sweep import sweep

    base = ftsmc.Scenario(
        T=0.2, dt=1e-4, control_period=1e-3, sensing={"encoder_counts": 16384, "velocity": "levant", "lipschitz": 1.0}
    )
    scns = [
        base.replace(sensing={**base.sensing, "lipschitz": L}, actuator={"bandwidth": bw})
        for L in (50.0, 200.0)
        for bw in (20.0, 80.0)
    ] + [base.replace(sensing=None)]
    table = sweep(scns, tmp_path / "sw", workers=1, progress=False)
    got = {r["run_id"]: r["velocity_error_rms_max"] for r in table.rows}
    from ftsmc.sweep import run_id

    for s in scns[:-1]:
        assert got[run_id(s)] == pytest.approx(max(s.run().metrics().velocity_error_rms), rel=1e-12)
    assert got[run_id(scns[-1])] is None


def test_a_run_with_motors_or_estimates_that_does_not_settle_names_them(plant, nominal):
    res = ftsmc.simulate(
        plant,
        ftsmc.ANFNFSMC(nominal),
        ftsmc.PaperExponential(),
        [2.0, 0.5],
        T=0.3,
        dt=1e-4,
        control_period=1e-3,
        actuator={"bandwidth": 50.0},
        sensing={"velocity": "difference"},
    )
    ns = [w for w in res.warnings if w["kind"] == "not_settled"]
    assert ns and all(
        "with motors lagging at 50 Hz and velocities estimated (difference) the law also sees a plant it was not "
        "designed for" in w["message"]
        for w in ns
    )
