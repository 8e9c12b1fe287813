"""The benchmark code runs and reports the keys the issue names (no timing is asserted)."""

import numpy as np

from ftsmc import bench


def test_serial_chain_is_a_valid_arm():
    r = bench.serial_chain(12)
    assert r.nv == 12
    q = np.linspace(-1, 1, 12)
    v = np.linspace(1, -1, 12)
    assert np.all(np.linalg.eigvalsh(r.mass_matrix(q)) > 0)
    tau = np.arange(12.0)
    np.testing.assert_allclose(r.inverse_dynamics(q, v, r.forward_dynamics(q, v, tau)), tau, atol=1e-9)


def test_bench_pieces_report_positive_figures():
    robot = bench._robot("two_link")
    f = bench.floor(robot, 20, 1)
    assert set(f) == {"aba_us", "rnea_us", "crba_us", "nle_us", "floor_step_us", "floor_long_us"}
    assert all(v > 0 for v in f.values())
    assert f["floor_step_us"] == 4 * (f["aba_us"] + f["rnea_us"])  # the calls a step makes
    fs = bench.floor_and_step(robot, 20, 20, 2)
    for name in ("ratio_step_to_floor", "ratio_loop_step_to_floor", "ratio_step_to_python_floor"):
        # a median of per-round ratios: inside their range, and the loop's share of a step below the step
        assert 0 < fs[name + "_min"] <= fs[name] <= fs[name + "_max"], name
    assert fs["ratio_loop_step_to_floor_min"] <= fs["ratio_step_to_floor_max"]
    assert fs["compiled_floor_us_min"] <= fs["compiled_floor_us"] <= fs["compiled_floor_us_max"]
    assert (
        fs["rk4_step_decimated_us"] > 0 and fs["rk4_step_python_law_us"] > 0 and fs["rk4_step_computed_torque_us"] > 0
    )
    c = bench.controller_cost(robot, 20, 1)
    assert c["controller_us"] > 0 and c["controller_call_us"] > 0 and c["controller_step_us"] > 0
    assert c["ratio_step_call_to_rnea"] == c["controller_step_us"] / c["controller_rnea_us"]
    assert bench.rk4_step(robot, 20, 1) > 0
    assert bench.batch(4, 10, 1) > 0
    assert bench.peak_memory_mb(0.01, 10) > 0


def test_cold_start_is_measured_in_fresh_interpreters():
    cs = bench.cold_start()
    assert set(cs) == {"import_s_cold", "paper_5_4_s_cold", "import_s_warm", "paper_5_4_s_warm", "ratio_cold_to_warm"}
    assert all(v > 0 for v in cs.values())
    assert cs["ratio_cold_to_warm"] == cs["paper_5_4_s_cold"] / cs["paper_5_4_s_warm"]
