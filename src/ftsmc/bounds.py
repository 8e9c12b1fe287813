r"""Settling-time bounds: Lemma 3, Remark 1, Theorem 1 (27)–(28) and Theorem 2 (40), (53), (61).

All bounds depend only on design parameters, never on the initial state: that is
what makes the convergence *fixed-time*.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from . import _validate as _v


def _check(alpha: float, c: float, r: float, phi: float, names: tuple[str, str, str, str]) -> tuple:
    return (
        _v.positive(names[0], alpha),
        _v.positive(names[1], c),
        _v.greater(names[2], r, 1.0),
        _v.open_interval(names[3], phi, 0.0, 1.0),
    )


#: the parameters of Lemma 3 and Remark 1, as their errors name them
_NAMES = ("alpha", "c", "r", "phi")


def _finite(compute, names: tuple[str, ...], values: tuple[float, ...]) -> float:
    """``compute()``, refused when it is not a finite number: gains, ``r − 1`` or ``1 − φ`` so small
    (a subnormal gain, say) that the bound overflows or divides by an underflowed zero."""
    try:
        v = compute()
    except (ZeroDivisionError, OverflowError):
        v = math.inf
    if not math.isfinite(v):
        raise _v.ParameterError(
            ", ".join(names),
            "give a finite bound (each gain, r - 1 and 1 - phi large enough that no term overflows)",
            list(values),
        )
    return v


def lemma3_tmax(alpha: float, c: float, r: float, phi: float) -> float:
    r"""Settling-time bound of the fast fixed-time system (9), Lemma 3.

    .. math:: T_{max} = \frac{1}{(\alpha + c)(r-1)} + \frac{\ln(1 + \alpha/c)}{\alpha(1-\phi)}

    Returns:
        the bound [s].
    """
    alpha, c, r, phi = v = _check(alpha, c, r, phi, _NAMES)
    return _finite(lambda: 1.0 / ((alpha + c) * (r - 1.0)) + math.log1p(alpha / c) / (alpha * (1.0 - phi)), _NAMES, v)


def remark1_bound_40(alpha: float, c: float, r: float, phi: float) -> float:
    r"""Bound of the fixed-time system of [40] (Remark 1): :math:`\frac{1}{\alpha(r-1)} + \frac{1}{c(1-\phi)}`."""
    alpha, c, r, phi = v = _check(alpha, c, r, phi, _NAMES)
    return _finite(lambda: 1.0 / (alpha * (r - 1.0)) + 1.0 / (c * (1.0 - phi)), _NAMES, v)


def remark1_bound_35(alpha: float, c: float, r: float, phi: float) -> float:
    r"""Bound of the fixed-time system of [35] (Remark 1):
    :math:`\frac{1}{\alpha(r-1)} + \frac{\ln(1+\alpha/c)}{\alpha(1-\phi)}`."""
    alpha, c, r, phi = v = _check(alpha, c, r, phi, _NAMES)
    return _finite(lambda: 1.0 / (alpha * (r - 1.0)) + math.log1p(alpha / c) / (alpha * (1.0 - phi)), _NAMES, v)


class SettlingBound(NamedTuple):
    """A two-phase bound: reaching time plus sliding time [s]."""

    reaching: float  #: bound on the time for s to reach 0 [s]
    sliding: float  #: bound on the time for the error to reach 0 on s = 0 [s]

    @property
    def total(self) -> float:
        """``reaching + sliding`` [s]."""
        return self.reaching + self.sliding


def theorem1_bound(
    alpha1: float, c1: float, r1: float, phi1: float, alpha2: float, c2: float, r2: float, phi2: float
) -> SettlingBound:
    r"""Theorem 1 (27)–(28) for the single second-order system, without the ε term ϕ(ε).

    .. math::
        T_1 = \frac{1}{\alpha_2(r_2-1)} + \frac{1}{c_2(1-\phi_2)},\quad
        T_2 = \frac{1}{(\alpha_1+c_1)(r_1-1)} + \frac{\ln(1+\alpha_1/c_1)}{\alpha_1(1-\phi_1)}
    """
    names = ("alpha2", "c2", "r2", "phi2")
    a2, c2, r2, p2 = v = _check(alpha2, c2, r2, phi2, names)
    t1 = _finite(lambda: 1.0 / (a2 * (r2 - 1.0)) + 1.0 / (c2 * (1.0 - p2)), names, v)
    return SettlingBound(t1, lemma3_tmax(alpha1, c1, r1, phi1))


def theorem1_epsilon_term(
    eps: float, beta: float, eta1: float, alpha2: float, c2: float, r2: float, phi2: float, x1: float
) -> float:
    r"""The estimate (35) of the extra time ϕ(ε) spent where ψε < 1.

    .. math::
        \phi(\varepsilon) = \frac{4\beta\varepsilon^{1/(1-\eta_1)}}
        {\pi\eta_1(\alpha_2|x_1|^{r_2} + c_2|x_1|^{\phi_2})}
    """
    eps = _v.open_interval("eps", eps, 0.0, 1.0)
    eta1 = _v.open_interval("eta1", eta1, 0.0, 1.0)
    den = math.pi * eta1 * (alpha2 * abs(x1) ** r2 + c2 * abs(x1) ** phi2)
    if den == 0.0:
        raise _v.ParameterError("x1", "be nonzero", x1, "(the estimate (35) divides by a power of |x1|)")
    return 4.0 * beta * eps ** (1.0 / (1.0 - eta1)) / den


def theorem2_bound(
    alpha1: float,
    c1: float,
    r1: float,
    phi1: float,
    alpha2: float,
    c2: float,
    r2: float,
    phi2: float,
    n: int,
    theta: float = 1.0,
) -> SettlingBound:
    r"""Theorem 2 (40), (53), (61) for an ``n``-joint manipulator under ANFNFSMC.

    .. math::
        T_r \le \frac{1}{2^{(r_2-1)/2} n^{(1-r_2)/2} \alpha_2 \theta (r_2-1)}
             + \frac{1}{2^{(\phi_2-1)/2} c_2 \theta (1-\phi_2)},\quad
        T_s \le \frac{1}{2^{(r_1-1)/2}(\alpha_1+c_1)(r_1-1)}
             + \frac{\ln\!\left(1 + \alpha_1 / (2^{(\phi_1-1)/2} c_1)\right)}{\alpha_1(1-\phi_1)}

    Args:
        n: number of joints (≥ 1).
        theta: θ ∈ (0, 1].
    """
    a1, c1, r1, p1 = _check(alpha1, c1, r1, phi1, ("alpha1", "c1", "r1", "phi1"))
    a2, c2, r2, p2 = _check(alpha2, c2, r2, phi2, ("alpha2", "c2", "r2", "phi2"))
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise _v.ParameterError("n", "be an integer >= 1", n)
    theta = _v.real("theta", theta)
    if not 0.0 < theta <= 1.0:
        raise _v.ParameterError("theta", "lie in (0, 1]", theta)
    tr = _finite(
        lambda: (
            1.0 / (2.0 ** ((r2 - 1.0) / 2.0) * n ** ((1.0 - r2) / 2.0) * a2 * theta * (r2 - 1.0))
            + 1.0 / (2.0 ** ((p2 - 1.0) / 2.0) * c2 * theta * (1.0 - p2))
        ),
        ("alpha2", "c2", "r2", "phi2", "theta"),
        (a2, c2, r2, p2, theta),
    )
    ts = _finite(
        lambda: (
            1.0 / (2.0 ** ((r1 - 1.0) / 2.0) * (a1 + c1) * (r1 - 1.0))
            + math.log1p(a1 / (2.0 ** ((p1 - 1.0) / 2.0) * c1)) / (a1 * (1.0 - p1))
        ),
        ("alpha1", "c1", "r1", "phi1"),
        (a1, c1, r1, p1),
    )
    return SettlingBound(tr, ts)


__all__ = [
    "SettlingBound",
    "lemma3_tmax",
    "remark1_bound_35",
    "remark1_bound_40",
    "theorem1_bound",
    "theorem1_epsilon_term",
    "theorem2_bound",
]
