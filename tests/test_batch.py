"""The batch API: each run of a batch is bitwise the same run through simulate()."""

import numpy as np
import pytest

import ftsmc
import oracle
from ftsmc import ANFNFSMC, PaperExponential, SimulationDivergedError, simulate, simulate_batch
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
        _same(res, simulate(plant, c, PaperExponential(), [1.5, 1.5], seed=sd, **kw))
    assert not np.array_equal(batch[0].q, batch[3].q)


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
