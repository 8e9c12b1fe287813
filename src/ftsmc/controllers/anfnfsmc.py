r"""The proposed adaptive nonsingular fast fixed-time sliding-mode controller (41)–(45),
and its non-adaptive variant with a fixed bound."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _kernels
from .. import _validate as _v
from ..surfaces import NFNFSM, NFNFSMTerms
from .base import Controller


@dataclass(frozen=True)
class ANFNFSMCParams:
    r"""Gains and exponents of the ANFNFSMC; defaults are the paper's P1.

    Args:
        alpha1, c1: surface gains in (0, 1e6].
        r1: surface high exponent in (1, 10].
        phi1: surface low exponent in (0.5, 1).
        alpha2, c2: reaching-law gains in (0, 1e6].
        r2: reaching high exponent in (1, 10].
        phi2: reaching low exponent in (0, 1).
        eps: ψε width in (0, 1) (not given in the paper; SPEC decision 0.01).
        boundary_layer: δ ≥ 0 in ``s̄/(‖s̄‖ + δ)``; 0 (default) is the paper's ``s̄/‖s̄‖``.
        adaptation_rate: λ > 0 scaling the adaptive laws, ``â' = λ ‖s̄‖ (1, ‖q‖, ‖q̇‖²)``;
            1 (default) is the paper's (45). Larger values let the bound build up faster on
            arms whose uncertainty is large compared with their inertia.
    """

    alpha1: float = 1.0
    c1: float = 1.0
    r1: float = 2.0
    phi1: float = 0.6
    alpha2: float = 2.0
    c2: float = 2.0
    r2: float = 2.5
    phi2: float = 0.6
    eps: float = 0.01
    boundary_layer: float = 0.0
    adaptation_rate: float = 1.0

    def __post_init__(self) -> None:
        NFNFSM(self.alpha1, self.c1, self.r1, self.phi1)  # validates alpha1, c1, r1, phi1
        for name in ("alpha1", "c1", "r1", "phi1"):
            object.__setattr__(self, name, float(getattr(self, name)))
        object.__setattr__(self, "alpha2", _v.positive("alpha2", self.alpha2, _v.MAX_GAIN))
        object.__setattr__(self, "c2", _v.positive("c2", self.c2, _v.MAX_GAIN))
        object.__setattr__(self, "r2", _v.exponent_above("r2", self.r2, 1.0))
        object.__setattr__(self, "phi2", _v.open_interval("phi2", self.phi2, 0.0, 1.0))
        from ..functions import check_eps

        object.__setattr__(self, "eps", check_eps(self.eps))
        object.__setattr__(self, "boundary_layer", _v.nonnegative("boundary_layer", self.boundary_layer, _v.MAX_GAIN))
        object.__setattr__(self, "adaptation_rate", _v.positive("adaptation_rate", self.adaptation_rate, _v.MAX_GAIN))

    @property
    def surface(self) -> NFNFSM:
        return NFNFSM(self.alpha1, self.c1, self.r1, self.phi1)


class ANFNFSMC(Controller):
    r"""ANFNFSMC (41)–(45).

    .. math::
        u &= u_0 + u_1 + u_2, \qquad u_0 = C_0 \dot q + G_0 + M_0 \ddot q_d \\
        u_1 &= -M_0\Big[\tfrac{\eta_1}{\beta}\circ\mathrm{sig}(g)^{2-1/\eta_1}
              + \alpha_1\eta_1\circ|e|^{\gamma_1-1}\circ g + \alpha_1\gamma_1\circ|e|^{\gamma_1-1}\circ\dot e
              + \tfrac{\eta_1}{\beta}\circ\tfrac{\psi_\varepsilon(\varpi)}{\varpi}\circ R\Big] \\
        u_2 &= -M_0 (\hat a_0 + \hat a_1\|q\| + \hat a_2\|\dot q\|^2)\,\bar s/\|\bar s\|,
              \quad \bar s = \vartheta\circ s,\ \vartheta = \tfrac{\beta}{\eta_1}\varpi \\
        \dot{\hat a}_0 &= \|\bar s\|,\ \dot{\hat a}_1 = \|\bar s\|\|q\|,\ \dot{\hat a}_2 = \|\bar s\|\|\dot q\|^2

    with ``R = α2 sig(s)^r2 + c2 sig(s)^φ2`` and the NFNFSM terms of (38). The state is
    ``x_c = [â0, â1, â2]``, starting at 0.
    """

    kind = "anfnfsmc"
    label = "Proposed (ANFNFSMC)"
    Params = ANFNFSMCParams
    kernel = staticmethod(_kernels.anfnfsmc)

    def __init__(self, nominal, params: Any = None, **overrides: Any) -> None:
        super().__init__(nominal, params, **overrides)
        self._surface = self.params.surface

    @property
    def n_states(self) -> int:
        return 3

    def state_names(self) -> list[str]:
        return ["a0_hat", "a1_hat", "a2_hat"]

    def param_vector(self) -> np.ndarray:
        p = self.params
        return np.array([p.alpha1, p.c1, p.r1, p.phi1, p.alpha2, p.c2, p.r2, p.phi2, p.eps, p.boundary_layer,
                         p.adaptation_rate, 1.0, 0.0, 0.0, 0.0])

    def terms(self, e: np.ndarray, de: np.ndarray) -> NFNFSMTerms:
        """The NFNFSM intermediate quantities (38) at ``(e, ė)`` (numpy, any shape)."""
        return self._surface.terms(e, de)


class NFNFSMC(ANFNFSMC):
    """The non-adaptive NFNFSMC: the same law with the fixed bound ``b0 + b1‖q‖ + b2‖q̇‖²``.

    Args:
        bound: ``(b0, b1, b2)`` ≥ 0, the known bound of the lumped uncertainty [rad/s²]
            in place of the adaptive ``(â0, â1, â2)``.
    """

    kind = "nfnfsmc"
    label = "NFNFSMC (fixed bound)"

    def __init__(self, nominal, params: Any = None, bound: Any = (5.0, 1.0, 1.0), **overrides: Any) -> None:
        b = _v.vector("bound", bound, 3, "coefficients (b0, b1, b2)")
        if np.any(b < 0):
            raise _v.ParameterError("bound", "contain only values >= 0", list(b))
        self.bound = tuple(float(x) for x in b)
        super().__init__(nominal, params, **overrides)

    @property
    def n_states(self) -> int:
        return 0

    def state_names(self) -> list[str]:
        return []

    def param_vector(self) -> np.ndarray:
        v = super().param_vector()
        v[11] = 0.0
        v[12:15] = self.bound
        return v

    def to_dict(self) -> dict[str, Any]:
        d = super().to_dict()
        d["bound"] = list(self.bound)
        return d


__all__ = ["ANFNFSMC", "ANFNFSMCParams", "NFNFSMC"]
