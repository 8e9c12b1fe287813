r"""The paper's two-link arm: :func:`paper_two_link` (the robot folder ``robots/two_link/``) and the
closed form (62)–(63) it is checked against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .loading import load_robot, read_sidecar
from .model import Robot
from .packages import TWO_LINK, _two_link_dir


@dataclass(frozen=True)
class TwoLinkParameters:
    r"""The closed form (62)–(63) of the paper's two-link arm.

    Attributes:
        m1, m2: tip masses [kg]; l1, l2: lengths [m]; J1, J2: rotor inertias [kg·m²];
        g: gravity [m/s²].
    """

    m1: float = 0.5
    m2: float = 1.5
    l1: float = 1.0
    l2: float = 0.8
    J1: float = 5.0
    J2: float = 5.0
    g: float = 9.8

    @property
    def N(self) -> tuple[float, float, float, float, float, float]:
        """``(N1, …, N6)`` of (63)."""
        m1, m2, l1, l2 = self.m1, self.m2, self.l1, self.l2
        n3 = m2 * l2**2
        return (
            (m1 + m2) * l1**2 + m2 * l2**2 + self.J1,
            m2 * l1 * l2,
            n3,
            n3 + self.J2,
            (m1 + m2) * self.g * l1,
            m2 * self.g * l2,
        )

    def M(self, q: np.ndarray) -> np.ndarray:
        """Inertia matrix (62) [kg·m²]."""
        n1, n2, n3, n4, _, _ = self.N
        c2 = math.cos(q[1])
        return np.array([[n1 + 2 * n2 * c2, n3 + n2 * c2], [n3 + n2 * c2, n4]])

    def Cv(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis/centrifugal torques ``C(q, q̇) q̇`` [N·m]."""
        n2 = self.N[1]
        s2 = math.sin(q[1])
        return np.array([-n2 * s2 * (2 * v[0] * v[1] + v[1] ** 2), n2 * s2 * v[0] ** 2])

    def G(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques (62) [N·m]."""
        n5, n6 = self.N[4], self.N[5]
        return np.array([n5 * math.cos(q[0]) + n6 * math.cos(q[0] + q[1]), n6 * math.cos(q[0] + q[1])])


def paper_two_link(nominal: bool = False) -> Robot:
    """The paper's two-link arm (62)–(63): ``load_robot("two_link", nominal=nominal)``.

    Args:
        nominal: ``False`` for the true masses ``m1 = 0.5, m2 = 1.5 kg`` (the plant),
            ``True`` for the nominal ``m10 = 0.4, m20 = 1.2 kg`` the controller believes.

    Returns:
        a :class:`Robot` with armature ``J1 = J2 = 5 kg·m²`` and ``g = 9.8 m/s²``.
    """
    return load_robot(TWO_LINK, nominal=nominal)


def two_link_parameters(nominal: bool = False) -> TwoLinkParameters:
    """The closed-form parameters of :func:`paper_two_link` (true or nominal masses)."""
    extras = read_sidecar(_two_link_dir() / "two_link.urdf")
    closed = extras["closed_form"]
    m1, m2 = extras["nominal_masses"] if nominal else closed["true_masses"]
    (l1, l2), (J1, J2) = closed["lengths"], extras["armature"]
    return TwoLinkParameters(m1, m2, l1, l2, J1, J2, extras["gravity"])


__all__ = ["TwoLinkParameters", "paper_two_link", "two_link_parameters"]
