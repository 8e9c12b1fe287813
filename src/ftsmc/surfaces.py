r"""Sliding surfaces: the paper's NFNFSM (19)/(38) and the comparison NFSM, FNFSM (21)–(24).

Each surface gives its value ``s(x1, x2)`` and its *sliding motion*, the velocity
``x2 = f(x1)`` that keeps ``s = 0`` (for a tracking error, ``x1 = e`` and ``x2 = ė``).
Everything is elementwise, so one call handles all joints.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from . import _validate as _v
from .functions import eta_exponent, gamma_exponent, sig


class NFNFSMTerms(NamedTuple):
    """The intermediate quantities of the NFNFSM (38), per joint."""

    gamma1: np.ndarray  #: exponent γ1 = γ(x1)
    g: np.ndarray  #: g = α1 sig(x1)^γ1 + x2
    eta1: np.ndarray  #: exponent ``η1 = r1 if |g|/c1 > 1 else φ1``
    beta: np.ndarray  #: β = c1^(-1/η1)
    s: np.ndarray  #: surface value s = x1 + β sig(g)^(1/η1)
    varpi: np.ndarray  #: ``ϖ = |g|^(1/η1 - 1)``


@dataclass(frozen=True)
class NFNFSM:
    r"""Nonsingular fast fixed-time sliding manifold, (19) and (38).

    .. math::
        g = \alpha_1 \mathrm{sig}(x_1)^{\gamma_1} + x_2,\quad
        s = x_1 + \beta\,\mathrm{sig}(g)^{1/\eta_1},\quad \beta = c_1^{-1/\eta_1}

    On ``s = 0`` the error obeys the fast fixed-time system of Lemma 3 (Remark 2).

    Args:
        alpha1: gain α1 > 0.
        c1: gain c1 > 0.
        r1: high exponent r1 > 1.
        phi1: low exponent, 0.5 < φ1 < 1 (nonsingularity of the control law).
    """

    alpha1: float = 1.0
    c1: float = 1.0
    r1: float = 2.0
    phi1: float = 0.6

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha1", _v.positive("alpha1", self.alpha1, _v.MAX_GAIN))
        # c1 enters as beta = c1^(-1/eta1): keep it away from 0
        object.__setattr__(self, "c1", _v.positive("c1", self.c1, _v.MAX_GAIN, _v.MIN_GAIN))
        object.__setattr__(self, "r1", _v.exponent_above("r1", self.r1, 1.0))
        object.__setattr__(
            self,
            "phi1",
            _v.open_interval("phi1", self.phi1, 0.5, 1.0, "so that sig(g)^(2-1/phi1) stays bounded at g = 0"),
        )

    def terms(self, x1: ArrayLike, x2: ArrayLike) -> NFNFSMTerms:
        """All intermediate quantities at ``(x1, x2)``."""
        x1 = np.asarray(x1, dtype=float)
        x2 = np.asarray(x2, dtype=float)
        gamma1 = gamma_exponent(x1, self.r1)
        g = self.alpha1 * sig(x1, gamma1) + x2
        absg = np.abs(g)
        eta1 = np.where(absg / self.c1 > 1.0, self.r1, self.phi1)
        inv_eta = 1.0 / eta1
        beta = self.c1 ** (-inv_eta)
        s = x1 + beta * absg**inv_eta * np.sign(g)
        # eta1 = r1 (negative power 1/r1 - 1) only where |g| > c1 > 0; elsewhere the power is positive
        varpi = absg ** (inv_eta - 1.0)
        return NFNFSMTerms(gamma1, g, eta1, beta, s, varpi)

    def value(self, x1: ArrayLike, x2: ArrayLike) -> np.ndarray:
        """Surface value ``s``."""
        return self.terms(x1, x2).s

    def sliding_velocity(self, x1: ArrayLike) -> np.ndarray:
        r"""``x2`` on ``s = 0``: :math:`-\alpha_1 \mathrm{sig}(x_1)^{\gamma_1} - c_1 \mathrm{sig}(x_1)^{\eta_1}`."""
        x1 = np.asarray(x1, dtype=float)
        return -self.alpha1 * sig(x1, gamma_exponent(x1, self.r1)) - self.c1 * sig(
            x1, eta_exponent(x1, self.r1, self.phi1)
        )


@dataclass(frozen=True)
class NFSM:
    r"""Nonsingular fixed-time sliding manifold of [39], (21)–(22).

    .. math:: s = x_1 + \mathrm{sig}(k x_2)^{q/p},\quad k = \frac{1}{\alpha_1 |x_1|^{m/n - p/q} + c_1}

    Args:
        alpha1, c1: gains > 0.
        m_over_n: high exponent m/n > 1.
        p_over_q: low exponent 0 < p/q < 1.
    """

    alpha1: float = 1.0
    c1: float = 1.0
    m_over_n: float = 2.0
    p_over_q: float = 0.6

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha1", _v.positive("alpha1", self.alpha1))
        object.__setattr__(self, "c1", _v.positive("c1", self.c1))
        object.__setattr__(self, "m_over_n", _v.greater("m_over_n", self.m_over_n, 1.0))
        object.__setattr__(self, "p_over_q", _v.open_interval("p_over_q", self.p_over_q, 0.0, 1.0))

    def value(self, x1: ArrayLike, x2: ArrayLike) -> np.ndarray:
        x1 = np.asarray(x1, dtype=float)
        k = 1.0 / (self.alpha1 * np.abs(x1) ** (self.m_over_n - self.p_over_q) + self.c1)
        return x1 + sig(k * np.asarray(x2, dtype=float), 1.0 / self.p_over_q)

    def sliding_velocity(self, x1: ArrayLike) -> np.ndarray:
        x1 = np.asarray(x1, dtype=float)
        return -self.alpha1 * sig(x1, self.m_over_n) - self.c1 * sig(x1, self.p_over_q)


@dataclass(frozen=True)
class FNFSM:
    r"""Fast nonsingular fixed-time sliding manifold of [34], (23)–(24).

    .. math:: s = x_2 + \alpha_1 \mathrm{sig}(x_1)^{\gamma} + c_1 \mu(x_1),\quad
        \mu = \begin{cases}\mathrm{sig}(x_1)^{\phi_1} & |x_1| \ge \delta \\
        \beta_1 x_1 + \beta_2 \mathrm{sig}(x_1)^2 & |x_1| < \delta\end{cases}

    with :math:`\beta_1 = (2-\phi_1)\delta^{\phi_1-1}`, :math:`\beta_2 = (\phi_1-1)\delta^{\phi_1-2}`.
    """

    alpha1: float = 1.0
    c1: float = 1.0
    r: float = 2.0
    phi1: float = 0.6
    delta: float = 0.01

    def __post_init__(self) -> None:
        object.__setattr__(self, "alpha1", _v.positive("alpha1", self.alpha1))
        object.__setattr__(self, "c1", _v.positive("c1", self.c1))
        object.__setattr__(self, "r", _v.greater("r", self.r, 1.0))
        object.__setattr__(self, "phi1", _v.open_interval("phi1", self.phi1, 0.0, 1.0))
        object.__setattr__(self, "delta", _v.positive("delta", self.delta))

    def mu(self, x1: ArrayLike) -> np.ndarray:
        x1 = np.asarray(x1, dtype=float)
        b1 = (2.0 - self.phi1) * self.delta ** (self.phi1 - 1.0)
        b2 = (self.phi1 - 1.0) * self.delta ** (self.phi1 - 2.0)
        return np.where(np.abs(x1) >= self.delta, sig(x1, self.phi1), b1 * x1 + b2 * sig(x1, 2.0))

    def value(self, x1: ArrayLike, x2: ArrayLike) -> np.ndarray:
        x1 = np.asarray(x1, dtype=float)
        return np.asarray(x2, dtype=float) - self.sliding_velocity(x1)

    def sliding_velocity(self, x1: ArrayLike) -> np.ndarray:
        x1 = np.asarray(x1, dtype=float)
        return -self.alpha1 * sig(x1, gamma_exponent(x1, self.r)) - self.c1 * self.mu(x1)


def sliding_motion(
    surface: NFNFSM | NFSM | FNFSM, x10: float, T: float = 4.0, dt: float = 1e-4
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate ``ẋ1 = x2(x1)`` on ``s = 0`` with fixed-step RK4 (Figure 1).

    Args:
        surface: the surface whose sliding motion to follow.
        x10: initial value x1(0).
        T: horizon [s].
        dt: step [s].

    Returns:
        ``(t, x1)`` arrays of length ``round(T/dt) + 1``.
    """
    x10 = _v.real("x10", x10)
    T = _v.positive("T", T)
    dt = _v.positive("dt", dt)
    n = int(round(T / dt))
    t = np.linspace(0.0, n * dt, n + 1)
    x = np.empty(n + 1)
    x[0] = x10
    f = surface.sliding_velocity
    z = np.array(x10)
    for k in range(n):
        k1 = f(z)
        k2 = f(z + 0.5 * dt * k1)
        k3 = f(z + 0.5 * dt * k2)
        k4 = f(z + dt * k3)
        z = z + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[k + 1] = z
    return t, x


__all__ = ["FNFSM", "NFNFSM", "NFNFSMTerms", "NFSM", "sliding_motion"]
