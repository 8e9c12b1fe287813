import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ftsmc import FNFSM, NFNFSM, NFSM, ParameterError, lemma3_rhs, sliding_motion

x1s = st.floats(-50, 50, allow_nan=False)


@pytest.mark.parametrize("surface", [NFNFSM(), NFSM(), FNFSM()], ids=["NFNFSM", "NFSM", "FNFSM"])
@given(x1=x1s)
def test_sliding_velocity_lies_on_the_surface(surface, x1):
    x2 = surface.sliding_velocity(x1)
    assert abs(surface.value(x1, x2)) <= 1e-9 * max(1.0, abs(x1))


@given(x1=x1s)
def test_nfnfsm_sliding_motion_is_lemma3(x1):
    # Remark 2: on s = 0 the error obeys z' = -a1 sig(z)^g - c1 sig(z)^eta
    s = NFNFSM(1.5, 0.7, 2.5, 0.6)
    assert s.sliding_velocity(x1) == pytest.approx(lemma3_rhs(x1, 1.5, 0.7, 2.5, 0.6), rel=1e-12, abs=1e-300)


def test_nfnfsm_terms_continuous_where_eta_switches():
    s = NFNFSM(1.0, 1.0, 2.0, 0.6)
    # |g| = c1 = 1: both branches give beta*|g|^(1/eta) = 1
    lo = s.terms(0.0, 1.0 - 1e-12)
    hi = s.terms(0.0, 1.0 + 1e-12)
    assert lo.eta1 == 0.6 and hi.eta1 == 2.0
    assert lo.s == pytest.approx(hi.s, abs=1e-9)


def test_nfnfsm_rejects_phi1_at_or_below_half():
    with pytest.raises(
        ParameterError,
        match=r"phi1 must lie in \(0.5, 1\) so that sig\(g\)\^\(2-1/phi1\) "
        r"stays bounded at g = 0; got 0.4",
    ):
        NFNFSM(phi1=0.4)
    with pytest.raises(ValueError, match=r"r1 must lie in \(1, 10\]; got 1.0"):
        NFNFSM(r1=1.0)


def test_figure1_nfnfsm_converges_fastest():
    times = {}
    for name, surf in {
        "NFNFSM": NFNFSM(1, 1, 2, 0.6),
        "NFSM": NFSM(1, 1, 2, 0.6),
        "FNFSM": FNFSM(1, 1, 2, 0.6, 0.01),
    }.items():
        t, x = sliding_motion(surf, 5.0, T=4.0, dt=1e-3)
        assert x[0] == 5.0 and np.all(np.diff(x) <= 1e-12)  # monotone decrease
        times[name] = t[np.argmax(np.abs(x) < 1e-3)]
    assert times["NFNFSM"] < times["NFSM"] and times["NFNFSM"] < times["FNFSM"]
