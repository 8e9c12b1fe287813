"""The batch API: each run of a batch is bitwise the same run through simulate()."""

import numpy as np
import oracle
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ftsmc
from ftsmc import ANFNFSMC, PaperExponential, SimulationDivergedError, simulate, simulate_batch
from ftsmc.metrics import batch_metrics, compute_metrics
from ftsmc.paper import PARAMETER_SETS

FIELDS = ("t", "q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc")


def _same(a, b):
    for k in FIELDS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


def test_batch_of_initial_states_equals_single_runs(plant, nominal):
    ctrl = ANFNFSMC(nominal)
    q0s = [[1.0, 1.0], [2.5, -0.5], [-2.0, 3.0], [2.0, 0.5]]
    kw = dict(T=0.3, dt=5e-4, disturbance="paper", log_every=3)
    batch = simulate_batch(plant, ctrl, PaperExponential(), q0s, **kw)
    for q0, res in zip(q0s, batch):
        _same(res, simulate(plant, ctrl, PaperExponential(), q0, **kw))


def test_batch_of_parameter_sets_with_noise_and_threads(plant, nominal):
    ctrls = [ANFNFSMC(nominal, **p) for p in PARAMETER_SETS.values()]
    kw = dict(T=0.2, dt=5e-4, disturbance="paper", noise_std=(1e-4, 1e-3), torque_limit=[400, 200])
    batch = simulate_batch(plant, ctrls, PaperExponential(), [[1.5, 1.5]] * 4, seeds=[7, 8, 9, 10], threads=2, **kw)
    for c, sd, res in zip(ctrls, [7, 8, 9, 10], batch):
        alone = simulate(plant, c, PaperExponential(), [1.5, 1.5], seed=sd, **kw)
        _same(res, alone)
        assert res.warnings == alone.warnings  # judged together (batch_warnings) as alone (run_warnings)
    assert not np.array_equal(batch[0].q, batch[3].q)
    assert any(w["kind"] == "torque_saturated" for r in batch for w in r.warnings)


@settings(max_examples=60, deadline=None)
@given(nv=st.integers(1, 7), n=st.integers(2, 300), runs=st.integers(1, 9), seed=st.integers(0, 2**32 - 1))
def test_batch_metrics_are_each_runs_metrics_alone(nv, n, runs, seed):
    """batch_metrics over (runs, N, nv) gives each run bitwise what compute_metrics gives it alone,
    and both are the trapezoid formulas (≤ 1e-12 of a plain evaluation)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.random(n) * 1e-3)
    E = rng.standard_normal((runs, n, nv)) * np.exp(2 * rng.standard_normal((runs, n, nv)))
    E[rng.random(E.shape) < 0.5] *= 1e-4  # some joints settle, some do not
    S, TAU = rng.standard_normal((runs, n, nv)) * 1e-2, 50 * rng.standard_normal((runs, n, nv))
    m = batch_metrics(t, E, S, TAU, 1e-2, 1e-2)
    for b in range(runs):
        alone = compute_metrics(t, E[b].copy(), S[b].copy(), TAU[b].copy(), 1e-2, 1e-2).to_dict()
        for k, v in m.items():
            np.testing.assert_array_equal(v[b], alone[k], err_msg=k)
        w = np.diff(t)[:, None]
        np.testing.assert_allclose(alone["iae"], (0.5 * w * (abs(E[b][1:]) + abs(E[b][:-1]))).sum(0), rtol=1e-12)
        np.testing.assert_allclose(
            alone["torque_energy"], (0.5 * w * (TAU[b][1:] ** 2 + TAU[b][:-1] ** 2)).sum(0), rtol=1e-12
        )


@pytest.mark.parametrize("kind", oracle.builtin_kinds())
def test_batch_equals_single_for_every_controller(kind, plant, nominal):
    ctrl = ftsmc.make_controller(kind, nominal)
    kw = dict(T=0.1, dt=1e-3, disturbance="paper", control_period=2e-3)
    batch = simulate_batch(plant, ctrl, PaperExponential(), [[2.0, 0.5], [1.0, 1.0]], **kw)
    _same(batch[1], simulate(plant, ctrl, PaperExponential(), [1.0, 1.0], **kw))


def test_a_diverging_run_does_not_stop_the_batch(plant, nominal):
    ctrl = ANFNFSMC(nominal)
    out = simulate_batch(plant, ctrl, PaperExponential(), [[6.0, 5.0], [2.0, 0.5]], T=0.2, dt=2e-3)
    assert isinstance(out[0], SimulationDivergedError) and "Remedy: use a smaller dt" in str(out[0])
    _same(out[1], simulate(plant, ctrl, PaperExponential(), [2.0, 0.5], T=0.2, dt=2e-3))


def test_batch_input_errors(plant, nominal):
    ctrl = ANFNFSMC(nominal)
    with pytest.raises(ftsmc.ShapeError, match=r"q0s\[0\]: expected 2 joint values, got 3"):
        simulate_batch(plant, ctrl, PaperExponential(), np.zeros((2, 3)))
    with pytest.raises(ftsmc.ShapeError, match="controllers: expected 3"):
        simulate_batch(plant, [ctrl, ctrl], PaperExponential(), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="controllers must be of one kind on one nominal model"):
        simulate_batch(plant, [ctrl, ftsmc.Controller3(nominal)], PaperExponential(), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="threads must be an integer >= 1; got 0"):
        simulate_batch(plant, ctrl, PaperExponential(), np.zeros((2, 2)), threads=0)
