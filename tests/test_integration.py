"""Real arms tracking references under ANFNFSMC with model uncertainty (integration tests)."""

import numpy as np
import pytest

import ftsmc
from ftsmc import ANFNFSMC, PaperExponential, Sinusoid, simulate

# Table 1 of the paper, the proposed controller: (IAE, ITAE) per joint
PAPER_PROPOSED = {"iae": [0.6842, 0.6009], "itae": [0.2555, 0.2208]}


def test_two_link_tracks_paper_reference_with_true_vs_nominal_masses(plant, nominal):
    r = simulate(plant, ANFNFSMC(nominal), PaperExponential(2.0), [1.5, 1.0], T=4.0, dt=5e-4, disturbance="paper")
    assert np.max(np.abs(r.e[0])) > 0.5
    assert np.max(np.abs(r.e[r.t > 2.5])) < 1e-3


def test_experiment_5_4_matches_table1_within_10_percent(plant, nominal):
    """Section 5.4 at dt = 1e-3 (the README shows the same at the paper's dt = 1e-4)."""
    r = simulate(plant, ANFNFSMC(nominal), PaperExponential(1.25), [2.0, 0.5], T=6.0, dt=1e-3, disturbance="paper")
    m = r.metrics()
    np.testing.assert_allclose(m.iae, PAPER_PROPOSED["iae"], rtol=0.10)
    np.testing.assert_allclose(m.itae, PAPER_PROPOSED["itae"], rtol=0.10)


ARMS = {
    "ur5": [0.0, -1.2, 1.2, -1.0, 1.2, 0.3],
    "panda": [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8],
}


@pytest.mark.parametrize("name", sorted(ARMS))
def test_arm_tracks_sinusoid_with_mass_error_and_payload(name):
    nominal = ftsmc.load_robot(name)
    plant = nominal.perturbed(mass_scale=1.2, payload=1.0)  # +20 % link masses, 1 kg unknown payload
    n = nominal.nv
    ref = Sinusoid(offset=ARMS[name], amplitude=[0.3] * n, frequency=0.4)
    q0 = ref(0.0)[0] + 0.3 * np.cos(np.arange(n))
    ctrl = ANFNFSMC(nominal, adaptation_rate=10.0)
    r = simulate(plant, ctrl, ref, q0, T=3.0, dt=1e-3)
    late = np.abs(r.e[r.t > 2.5])
    assert np.max(late) < 1e-3, np.max(late, axis=0)
    # the adaptive bound built up from 0 and stays finite
    assert np.all(r.xc[-1] > 0) and np.all(np.isfinite(r.xc))
