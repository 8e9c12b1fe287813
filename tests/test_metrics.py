"""Chattering measures against their definitions, and the warnings built on them."""

import numpy as np
import pytest

import ftsmc
from ftsmc.metrics import CHATTER_CUTOFF_HZ, chattering, late_start
from ftsmc.results import Result
from ftsmc.verdict import RUNAWAY_GROWTH, run_warnings


def _torque(t, *parts):
    """A torque of one joint per part: sum of (amplitude [N·m], frequency [Hz]) sinusoids."""
    return np.stack([sum(a * np.sin(2 * np.pi * f * t) for a, f in p) for p in parts], axis=1)


def test_total_variation_per_second_of_a_sinusoid_is_four_amplitude_frequency():
    t = np.arange(0, 4.0 + 1e-12, 1e-4)
    tau = _torque(t, [(3.0, 2.0)], [(0.5, 100.0)])
    tv, share = chattering(t, tau[None])
    # over the second half, 2 s: |d/dt A sin(2πft)| averages 4Af
    assert tv[0] == pytest.approx([4 * 3.0 * 2.0, 4 * 0.5 * 100.0], rel=1e-3)
    assert share[0, 0] < 1e-3 and share[0, 1] > 0.999


def test_high_frequency_share_is_the_power_above_the_cutoff():
    t = np.arange(0, 2.0 + 1e-12, 5e-4)
    # equal powers at 10 Hz and 200 Hz: half of the power above 50 Hz
    tau = _torque(t, [(1.0, 10.0), (1.0, 200.0)], [(1.0, 10.0), (2.0, 200.0)])
    _, share = chattering(t, 7.0 + tau[None])  # a constant offset carries no fluctuation power
    assert share[0] == pytest.approx([0.5, 0.8], abs=0.01)


def test_chattering_is_nan_where_it_cannot_be_seen():
    t = np.arange(0, 2.0 + 1e-12, 1e-2)  # 100 samples/s: 50 Hz is the Nyquist frequency
    _, share = chattering(t, np.ones((1, len(t), 2)))
    assert np.isnan(share).all()
    tv, share = chattering(np.array([0.0]), np.ones((1, 1, 2)))
    assert np.isnan(tv).all() and np.isnan(share).all()


def test_late_window_is_the_second_half():
    t = np.linspace(1.0, 3.0, 201)
    assert t[late_start(t)] == pytest.approx(2.0) and t[late_start(t) - 1] < 2.0


def _result(t, tau, xc=None, meta=None):
    z = np.zeros_like(tau)
    return Result(
        t=t,
        q=z,
        dq=z,
        qd=z,
        dqd=z,
        e=z,
        de=z,
        s=z,
        tau=tau,
        xc=np.zeros((len(t), 0)) if xc is None else xc,
        meta=meta or {},
    )


def test_chattering_warning_names_the_joint_and_its_figures():
    t = np.arange(0, 2.0 + 1e-12, 5e-4)
    smooth = _torque(t, [(5.0, 1.0)], [(5.0, 1.0)])
    noisy = smooth + _torque(t, [(0.0, 1.0)], [(1.0, 400.0)])  # joint 2 switches at 400 Hz, 1 N·m
    kinds = [(w["kind"], w["joint"]) for w in run_warnings(_result(t, noisy))]
    assert kinds == [("chattering", "joint 2")]
    assert run_warnings(_result(t, smooth)) == []
    # round-off on a held torque is not chattering
    held = 5.0 + 1e-9 * np.random.default_rng(0).standard_normal((len(t), 2))
    assert run_warnings(_result(t, held)) == []


def test_adaptive_runaway_warning_names_the_term():
    t = np.linspace(0, 1, 1001)
    tau = np.full((1001, 2), 3.0)  # at its limit all along
    xc = np.stack([np.linspace(0, 5, 1001), np.linspace(0, 1e6, 1001), np.linspace(0, 2, 1001)], axis=1)
    meta = {"torque_limit": 3.0, "state_names": ["a0_hat", "a1_hat", "a2_hat"]}
    ws = [w for w in run_warnings(_result(t, tau, xc, meta)) if w["kind"] == "adaptive_runaway"]
    assert [w["state"] for w in ws] == ["a1_hat"] and ws[0]["end"] >= RUNAWAY_GROWTH
    assert "a1_hat ran away while the torque was clipped" in ws[0]["message"]
    # the same growth without clipping is adaptation, not runaway
    assert not [w for w in run_warnings(_result(t, tau * 0.5, xc, meta)) if w["kind"] == "adaptive_runaway"]


def test_metrics_and_the_simulate_cli_report_chattering(plant, nominal):
    res = ftsmc.simulate(
        plant,
        ftsmc.ANFNFSMC(nominal),
        ftsmc.PaperExponential(),
        [2.0, 0.5],
        T=1.0,
        dt=1e-3,
        noise_std=[1e-3, 1e-2],
        seed=1,
    )
    m = res.metrics()
    assert len(m.torque_variation) == 2 and len(m.torque_hf_share) == 2
    d = m.to_dict()
    assert d["worst_torque_variation"] == max(m.torque_variation)
    assert 0 <= d["worst_torque_hf_share"] <= 1
    clean = ftsmc.simulate(plant, ftsmc.ANFNFSMC(nominal), ftsmc.PaperExponential(), [2.0, 0.5], T=1.0, dt=1e-3)
    assert clean.metrics().worst_torque_variation < 0.2 * m.worst_torque_variation  # noise makes it chatter
    assert CHATTER_CUTOFF_HZ == 50.0


def test_isolated_torque_steps_are_not_chattering():
    t = np.arange(0, 2.0 + 1e-12, 5e-4)
    tau = _torque(t, [(5.0, 1.0)])
    tau[(t > 1.5) & (t < 1.6), 0] += 2.0  # one 100 ms step of 40 % of the peak: broadband, but no switching
    assert run_warnings(_result(t, tau)) == []
