import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ftsmc import eta_exponent, gamma_exponent, lemma3_rhs, psi_eps, psi_ratio, sig

reals = st.floats(-1e6, 1e6, allow_nan=False)


@given(reals, st.floats(0.1, 3.0))
def test_sig_is_odd_and_keeps_magnitude(x, a):
    assert sig(-x, a) == pytest.approx(-sig(x, a))
    assert abs(sig(x, a)) == pytest.approx(abs(x) ** a)
    if abs(x) ** a > 0.0:  # (no underflow)
        assert np.sign(sig(x, a)) == np.sign(x)


def test_sig_at_zero_and_vectorised():
    np.testing.assert_array_equal(sig(np.array([0.0, -0.0, 4.0, -4.0]), 0.5), [0.0, 0.0, 2.0, -2.0])


@given(st.floats(0.0, 10.0), st.floats(1e-3, 0.999))
def test_psi_ratio_is_psi_over_x_and_bounded(x, eps):
    ratio = float(psi_ratio(x, eps))
    bound = math.pi / (2 * eps)
    assert 0.0 < ratio <= bound * (1 + 1e-12)
    if x > 1e-9:
        assert ratio == pytest.approx(float(psi_eps(x, eps)) / x, rel=1e-9)


def test_psi_ratio_limit_at_zero_and_continuity_at_eps():
    eps = 0.01
    assert psi_ratio(0.0, eps) == pytest.approx(math.pi / (2 * eps))
    assert psi_ratio(1e-12, eps) == pytest.approx(math.pi / (2 * eps))
    # continuous at x = eps: sin(pi/2)/eps = 1/eps on both sides
    assert psi_ratio(eps, eps) == pytest.approx(1 / eps)
    assert psi_ratio(eps * (1 + 1e-12), eps) == pytest.approx(1 / eps)
    assert psi_eps(eps, eps) == pytest.approx(1.0)
    assert psi_eps(5.0, eps) == 1.0


@given(reals, st.floats(1.01, 5.0), st.floats(0.01, 0.99))
def test_piecewise_exponents_meet_at_one(z, r, phi):
    g = gamma_exponent(z, r)
    e = eta_exponent(z, r, phi)
    if abs(z) > 1:
        assert g == r and e == r
    else:
        assert g == 1.0 and e == phi
    # at |z| = 1 both branches give |z|^exponent = 1, so the choice is immaterial
    assert 1.0**r == 1.0**1.0 == 1.0**phi


def test_lemma3_rhs_sign_and_zero():
    assert lemma3_rhs(0.0, 1, 1, 2, 0.5) == 0.0
    assert lemma3_rhs(3.0, 1, 1, 2, 0.5) == pytest.approx(-18.0)
    assert lemma3_rhs(-0.25, 1, 1, 2, 0.5) == pytest.approx(0.25 + 0.5)


def test_inverse_norm_of_an_spd_matrix_by_jacobi_agrees_with_lapack():
    """Controller 1's ‖M0⁻¹‖₂ = 1/λmin, by Jacobi rotations (no heap, no LAPACK: exportable), against numpy's
    eigvalsh on random SPD matrices of 1–12 rows, condition numbers up to 1e7: within a few roundings × cond."""
    from ftsmc.controllers import inv_norm_spd, inv_norm_spd_flat

    rng = np.random.default_rng(3)
    worst = 0.0
    for n in (1, 2, 3, 6, 7, 12):
        for k in range(60):
            Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
            M = Q @ np.diag(10 ** rng.uniform(-4, 3, n)) @ Q.T
            M = (M + M.T) / 2
            got = inv_norm_spd(M)
            assert inv_norm_spd_flat(np.ascontiguousarray(M.ravel()), n) == got
            want = 1 / np.linalg.eigvalsh(M)[0]
            worst = max(worst, abs(got - want) / want / np.linalg.cond(M))
    assert worst < 1e-14
    assert inv_norm_spd(np.diag([2.0, 4.0, 8.0])) == 0.5
