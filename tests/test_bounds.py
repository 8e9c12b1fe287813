import math

import pytest
from scipy.integrate import quad, solve_ivp

import ftsmc
from ftsmc import (
    ParameterError,
    lemma3_rhs,
    lemma3_tmax,
    remark1_bound_35,
    remark1_bound_40,
    theorem1_bound,
    theorem2_bound,
)

PARAMS = [(1.0, 1.0, 2.0, 0.6), (2.0, 0.5, 3.0, 0.55), (0.5, 4.0, 1.5, 0.8)]


@pytest.mark.parametrize("alpha,c,r,phi", PARAMS)
@pytest.mark.parametrize("z0", [1e-3, 1e-1, 1.0, 10.0, 1e3, 1e6, -1e6, -0.5])
def test_lemma3_settles_before_tmax(alpha, c, r, phi, z0):
    tmax = lemma3_tmax(alpha, c, r, phi)

    def hit(t, z):
        return abs(z[0]) - 1e-12

    hit.terminal = True
    sol = solve_ivp(
        lambda t, z: lemma3_rhs(z, alpha, c, r, phi),
        (0.0, 2 * tmax),
        [z0],
        events=hit,
        rtol=1e-10,
        atol=1e-14,
        method="LSODA",
    )
    assert sol.t_events[0].size == 1, "did not reach zero"
    assert sol.t_events[0][0] < tmax
    # and the exact settling time ∫ dz / |f(z)| is below the bound too
    t_exact = quad(lambda z: -1.0 / lemma3_rhs(z, alpha, c, r, phi), 0.0, min(abs(z0), 1.0), limit=200)[0]
    if abs(z0) > 1:
        t_exact += (1 - abs(z0) ** (1 - r)) / ((alpha + c) * (r - 1))
    assert t_exact < tmax
    # the integrator's time to reach 1e-12 is the exact integral from 1e-12
    tail = quad(lambda z: -1.0 / lemma3_rhs(z, alpha, c, r, phi), 0.0, 1e-12)[0]
    assert sol.t_events[0][0] == pytest.approx(t_exact - tail, rel=1e-4)


def test_lemma3_bound_is_tight_for_huge_z0():
    # T(z0) -> Tmax as z0 -> inf
    alpha, c, r, phi = PARAMS[0]
    tmax = lemma3_tmax(alpha, c, r, phi)
    t_inf = 1 / ((alpha + c) * (r - 1)) + math.log(1 + alpha / c) / (alpha * (1 - phi))
    assert tmax == pytest.approx(t_inf)


def test_remark1_lemma3_is_the_smallest_bound():
    for p in PARAMS:
        assert lemma3_tmax(*p) <= remark1_bound_35(*p) <= remark1_bound_40(*p) * 10
        assert lemma3_tmax(*p) < remark1_bound_40(*p)


def test_theorem_bounds_values():
    b1 = theorem1_bound(1, 1, 2, 0.6, 2, 2, 2.5, 0.6)
    assert b1.reaching == pytest.approx(1 / (2 * 1.5) + 1 / (2 * 0.4))
    assert b1.sliding == pytest.approx(lemma3_tmax(1, 1, 2, 0.6))
    b2 = theorem2_bound(1, 1, 2, 0.6, 2, 2, 2.5, 0.6, n=2)
    tr = 1 / (2**0.75 * 2 ** (-0.75) * 2 * 1.5) + 1 / (2 ** (-0.2) * 2 * 0.4)
    ts = 1 / (2**0.5 * 2 * 1) + math.log(1 + 1 / 2 ** (-0.2)) / 0.4
    assert b2.reaching == pytest.approx(tr) and b2.sliding == pytest.approx(ts)
    assert b2.total == pytest.approx(tr + ts)
    # larger alpha2, c2 shorten the reaching bound; larger alpha1, c1 the sliding bound (P4, P3)
    assert theorem2_bound(1, 1, 2, 0.6, 8, 8, 2.5, 0.6, n=2).reaching < b2.reaching
    assert theorem2_bound(2, 2, 2, 0.6, 2, 2, 2.5, 0.6, n=2).sliding < b2.sliding


def test_bounds_reject_bad_parameters():
    with pytest.raises(ParameterError, match=r"phi must lie in \(0, 1\); got 1.2"):
        lemma3_tmax(1, 1, 2, 1.2)
    with pytest.raises(ParameterError, match=r"theta must lie in \(0, 1\]; got 0"):
        theorem2_bound(1, 1, 2, 0.6, 2, 2, 2.5, 0.6, n=2, theta=0)
    with pytest.raises(ParameterError, match="n must be an integer >= 1; got 0"):
        theorem2_bound(1, 1, 2, 0.6, 2, 2, 2.5, 0.6, n=0)
    with pytest.raises(ParameterError, match="alpha2 must be > 0; got -1"):
        theorem1_bound(1, 1, 2, 0.6, -1, 2, 2.5, 0.6)


def test_a_bound_that_overflows_is_refused_naming_its_parameters():
    # a subnormal gain passes "> 0" but 1/(c (1 - phi)) underflows to a division by zero or overflows
    want = r"alpha, c, r, phi must give a finite bound .*; got \[1.0, 5e-324, 2.0, 0.5\]"
    for f in (ftsmc.lemma3_tmax, ftsmc.remark1_bound_35, ftsmc.remark1_bound_40):
        with pytest.raises(ftsmc.ParameterError, match=want):
            f(1.0, 5e-324, 2.0, 0.5)
    with pytest.raises(ftsmc.ParameterError, match=r"alpha2, c2, r2, phi2, theta must give a finite bound"):
        ftsmc.theorem2_bound(1.0, 1.0, 2.0, 0.5, 1.0, 5e-324, 2.0, 0.5, n=2)
