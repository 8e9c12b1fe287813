r"""The paper's comparison controllers (67)–(70) and a computed-torque PD baseline.

Each uses the same nominal feed-forward ``u0 = C0 q̇ + G0 + M0 q̈d`` (42).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .. import _validate as _v
from .. import _kernels
from .base import Controller, Ref


# --------------------------------------------------------------------------- Controller 1
@dataclass(frozen=True)
class Controller1Params:
    """Parameters of Controller 1 [41], (67); defaults are the paper's.

    Args:
        kappa1: > kappa2; kappa2: in (1, 2); ell1, ell2: gains > 0;
        a0, a1, a2: bound coefficients ≥ 0 of the uncertainty.
    """

    kappa1: float = 2.0
    kappa2: float = 5.0 / 3.0
    ell1: float = 1.0
    ell2: float = 2.0
    a0: float = 12.0
    a1: float = 2.2
    a2: float = 2.8

    def __post_init__(self) -> None:
        k2 = _v.open_interval("kappa2", self.kappa2, 1.0, 2.0)
        object.__setattr__(self, "kappa2", k2)
        object.__setattr__(self, "kappa1", _v.exponent_above("kappa1", self.kappa1, k2, "(kappa1 > kappa2)"))
        for n in ("ell1", "ell2"):
            object.__setattr__(self, n, _v.positive(n, getattr(self, n), _v.MAX_GAIN))
        for n in ("a0", "a1", "a2"):
            object.__setattr__(self, n, _v.nonnegative(n, getattr(self, n), _v.MAX_GAIN))


class Controller1(Controller):
    r"""Controller 1 of [41], (67).

    .. math::
        s &= e + \mathrm{sig}(e)^{\kappa_1} + \mathrm{sig}(\dot e)^{\kappa_2} \\
        u_1 &= -M_0\big[\kappa_2^{-1}(1 + \kappa_1|e|^{\kappa_1-1})\circ\mathrm{sig}(\dot e)^{2-\kappa_2}
              + \ell_2 s + (\ell_1 + u_{aux}) s/\|s\|\big],\quad
        u_{aux} = \|M_0^{-1}\|_2 (a_0 + a_1\|q\| + a_2\|\dot q\|^2)

    SPEC decision: ``‖M0⁻¹‖`` is the induced 2-norm ``1/λmin(M0)``, so ``u_aux ≥ 0``.
    """

    kind = "controller1"
    label = "Controller 1"
    Params = Controller1Params
    kernel = staticmethod(_kernels.controller1)

    def aux(self, q: np.ndarray) -> float:
        """‖M0⁻¹(q)‖₂ = 1/λmin(M0(q)), from CRBA."""
        return _kernels.inv_norm_spd(pin.crba(self._model, self._data, q))

# --------------------------------------------------------------------------- Controller 2
@dataclass(frozen=True)
class Controller2Params:
    """Parameters of Controller 2 [9], (68); defaults are the paper's.

    Args:
        Gamma: surface gain > 0; l: error gain > 0; nu: decay rate ν > 0 [1/s];
        k: linear reaching gain > 0; omega0: ≥ 0; omega2: adaptation rate ≥ 0.
    """

    Gamma: float = 1.0
    l: float = 2.0  # noqa: E741 - the paper's name
    nu: float = 4.0
    k: float = 2.0
    omega0: float = 20.0
    omega2: float = 1.0

    def __post_init__(self) -> None:
        for n in ("Gamma", "l", "nu", "k"):
            object.__setattr__(self, n, _v.positive(n, getattr(self, n), _v.MAX_GAIN))
        for n in ("omega0", "omega2"):
            object.__setattr__(self, n, _v.nonnegative(n, getattr(self, n), _v.MAX_GAIN))


class Controller2(Controller):
    r"""Controller 2 of [9], (68): an integral sliding surface with a super-twisting-like term.

    .. math::
        \Omega &= \dot e + l e,\quad s = \Gamma(\Omega - \Omega(0) e^{-\nu (t - t_0)}) \\
        u_1 &= -M_0 (l \dot e + \nu\Omega(0) e^{-\nu (t - t_0)}),\quad
        u_2 = -M_0 (k s + \omega_0 \mathrm{sig}(s)^{0.5} + \omega_1) \\
        \dot\omega_1 &= \omega\,\mathrm{sign}(s),\quad \dot\omega = \omega_2 \|s\|

    State ``x_c = [ω1 (nv), ω, Ω(0) (nv), t0]``; ``Ω(0)`` and ``t0`` are captured by
    :meth:`initial_state` and have zero derivative (SPEC decision: ``ω1(0) = 0, ω(0) = 0``).
    """

    kind = "controller2"
    label = "Controller 2"
    Params = Controller2Params
    kernel = staticmethod(_kernels.controller2)

    @property
    def n_states(self) -> int:
        return 2 * self.nv + 2

    def state_names(self) -> list[str]:
        n = self.nv
        return [f"omega1_{i + 1}" for i in range(n)] + ["omega"] + [f"Omega0_{i + 1}" for i in range(n)] + ["t0"]

    def initial_state(self, t0, q0, dq0, ref0: Ref) -> np.ndarray:
        n = self.nv
        xc = np.zeros(self.n_states)
        xc[n + 1:2 * n + 1] = (dq0 - ref0[1]) + self.params.l * (q0 - ref0[0])
        xc[2 * n + 1] = t0
        return xc

# --------------------------------------------------------------------------- Controller 3
@dataclass(frozen=True)
class Controller3Params:
    """Parameters of Controller 3 [26], (69)–(70); defaults are the paper's.

    Args:
        iota1, iota2: surface gains > 0 (lost in the extraction; SPEC decision 1, 1);
        varphi1: > varphi2; varphi2: in (1, 2); kappa: > 0; xi: ≥ 0; upsilon0..2: > 0.
    """

    iota1: float = 1.0
    iota2: float = 1.0
    varphi1: float = 2.0
    varphi2: float = 5.0 / 3.0
    kappa: float = 2.0
    xi: float = 1.0
    upsilon0: float = 1.0
    upsilon1: float = 1.0
    upsilon2: float = 1.0

    def __post_init__(self) -> None:
        for n in ("iota1", "kappa", "upsilon0", "upsilon1", "upsilon2"):
            object.__setattr__(self, n, _v.positive(n, getattr(self, n), _v.MAX_GAIN))
        object.__setattr__(self, "iota2", _v.positive("iota2", self.iota2, _v.MAX_GAIN, _v.MIN_GAIN))  # a divisor
        p2 = _v.open_interval("varphi2", self.varphi2, 1.0, 2.0)
        object.__setattr__(self, "varphi2", p2)
        object.__setattr__(self, "varphi1", _v.exponent_above("varphi1", self.varphi1, p2, "(varphi1 > varphi2)"))
        object.__setattr__(self, "xi", _v.nonnegative("xi", self.xi, _v.MAX_GAIN))


class Controller3(Controller):
    r"""Controller 3 of [26], (69)–(70): adaptive nonsingular fast terminal sliding mode.

    .. math::
        s &= e + \iota_1\mathrm{sig}(e)^{\varphi_1} + \iota_2\mathrm{sig}(\dot e)^{\varphi_2} \\
        u_1 &= -\frac{M_0}{\iota_2\varphi_2}|\dot e|^{2-\varphi_2}\circ(1 + \varphi_1\iota_1|e|^{\varphi_1-1})
              \circ\mathrm{sign}(\dot e) \\
        u_2 &= -M_0\big(\kappa s + (\hat a_0 + \hat a_1\|q\| + \hat a_2\|\dot q\|^2 + \xi)\,\mathrm{sign}(s)\big) \\
        \dot{\hat a}_j &= \upsilon_j \|s\|\,\|\dot e\|^{\varphi_2-1}\cdot(1, \|q\|, \|\dot q\|^2)_j

    State ``x_c = [â0, â1, â2]``, starting at 0.
    """

    kind = "controller3"
    label = "Controller 3"
    Params = Controller3Params
    kernel = staticmethod(_kernels.controller3)

    @property
    def n_states(self) -> int:
        return 3

    def state_names(self) -> list[str]:
        return ["a0_hat", "a1_hat", "a2_hat"]

# --------------------------------------------------------------------------- computed torque
@dataclass(frozen=True)
class ComputedTorqueParams:
    """Computed-torque PD gains: ``kp`` [1/s²] > 0 and ``kd`` [1/s] > 0 (default ωn = 5 rad/s, ζ = 1)."""

    kp: float = 25.0
    kd: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _v.positive("kp", self.kp, 1e8))
        object.__setattr__(self, "kd", _v.positive("kd", self.kd, 1e8, _v.MIN_GAIN))  # a divisor in s


class ComputedTorque(Controller):
    r"""Computed torque with PD on the nominal model: :math:`u = C_0\dot q + G_0 + M_0(\ddot q_d - k_p e - k_d \dot e)`.

    Its "sliding variable" is ``ė + (kp/kd) e``, for plots only.
    """

    kind = "computed_torque"
    label = "Computed torque"
    Params = ComputedTorqueParams
    kernel = staticmethod(_kernels.computed_torque)

__all__ = ["ComputedTorque", "ComputedTorqueParams", "Controller1", "Controller1Params", "Controller2",
           "Controller2Params", "Controller3", "Controller3Params"]
