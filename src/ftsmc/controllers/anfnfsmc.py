r"""The proposed adaptive nonsingular fast fixed-time sliding-mode controller, ANFNFSMC (41)–(45)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _validate as _v
from ..surfaces import NFNFSM, NFNFSMTerms
from ._jit import JIT, njit, psi_ratio, sign, solve_spd, stack_empty
from .base import Controller, Params, choice, gain, param


@dataclass(frozen=True)
class ANFNFSMCParams(Params):
    r"""Gains and exponents of the ANFNFSMC; defaults are the paper's P1.

    Args:
        alpha1: surface gain in (0, 1e6].
        c1: surface gain in [1e-6, 1e6] (it enters as ``c1^(-1/η1)``).
        r1: surface high exponent in (1, 10].
        phi1: surface low exponent in (0.5, 1).
        alpha2, c2: reaching-law gains in (0, 1e6].
        r2: reaching high exponent in (1, 10].
        phi2: reaching low exponent in (0, 1).
        eps: ψε width in [1e-9, 1) (not given in the paper; SPEC decision 0.01).
        boundary_layer: δ ≥ 0 in ``s̄/(‖s̄‖ + δ)``; 0 (default) is the paper's ``s̄/‖s̄‖``.
        adaptation_rate: λ > 0 scaling the adaptive laws, ``â' = λ ‖s̄‖ (1, ‖q‖, ‖q̇‖²)``;
            1 (default) is the paper's (45). Larger values let the bound build up faster on
            arms whose uncertainty is large compared with their inertia.
        adaptation: ``"paper"`` (default): one bound ``â`` driven by ``‖s̄‖`` and the switching
            direction ``s̄/‖s̄‖`` (44)–(45); ``"per_joint"`` (not in the paper): one bound
            ``â_i = (â0_i, â1_i, â2_i)`` per joint, driven by ``|s̄_i|``, and a per-joint switching
            term ``ρ_i s̄_i/(|s̄_i| + δ)`` (see ``docs/method.md``); ``"torque"`` (not in the
            paper): the same per joint, but each bound ``ρ_i`` in torque units [N·m], capped at
            ``torque_cap`` times the joint's motor limit (the nominal model's effort limit), and the
            switching term a torque, ``τ = rnea0(q, q̇, a) − [ρ_i s̄_i/(|s̄_i| + δ)]_i`` (so it is
            not multiplied by ``M0``).
        a0_init, a1_init, a2_init: ``â(0)`` ≥ 0, where the adaptive bound starts (the paper: 0;
            per joint, the same start for every joint).
        bound_cap: the largest switching gain ``ρ = â0 + â1‖q‖ + â2‖q̇‖²`` the law applies
            [rad/s²] (each joint's ``ρ_i`` per joint); 0 (default, the paper's) caps nothing. The
            adaptive states still follow (45): the cap bounds what the law asks for, not what it learns.
        velocity_term: ``"on"`` (default, the paper's) or ``"off"``: the bound without its
            ``â2‖q̇‖²`` term (``â2`` not adapted), which under torque clipping grows with the
            velocity the clipping lets build up (not in the paper; see ``docs/method.md``).
        integral_rate: κ ≥ 0 [1/s]; κ > 0 (not in the paper) adds the switching term's integral per
            joint, ``v_i' = κ u_sw,i``, to the switching term (integral action against a slowly varying
            or constant uncertainty, which the boundary layer alone leaves as an offset); ``v`` is held
            at ``torque_cap`` times each motor's limit (``adaptation = "torque"``, [N·m]) or at
            ``bound_cap`` (otherwise, [rad/s²]; no hold where that is 0). 0 (default, the paper's): none.
        switching_on: what the switching term and the adaptation read: ``"sbar"`` (default, the
            paper's) ``s̄ = ϑ∘s``; ``"s"`` (not in the paper) the sliding variable itself: ``ρ s/(‖s‖ + δ)``
            and ``â' = λ‖s‖(…)`` (per joint ``ρ_i s_i/(|s_i| + δ)``, ``â_i' = λ|s_i|(…)``). Per joint
            both have the sign of ``s_i`` where ``ϑ_i > 0``, so with ``δ = 0`` the per-joint switching
            term is the same; inside a boundary layer the gain on ``s̄_i`` vanishes with
            ``ϑ_i ∝ |g_i|^(1/η1 − 1)`` near ``g = 0``, where tracking happens, the gain on ``s_i`` does
            not (a layer ``δ`` in rad; see ``docs/method.md``).
    """

    alpha1: float = gain(1.0, search=(0.1, 30.0))
    c1: float = gain(1.0, _v.MIN_GAIN, lo_open=False, search=(0.1, 30.0))
    r1: float = param(2.0, 1.0, _v.MAX_EXPONENT)
    phi1: float = param(
        0.6, 0.5, 1.0, hi_open=True, why="so that sig(g)^(2-1/phi1) stays bounded at g = 0", search=(0.55, 0.95)
    )
    alpha2: float = gain(2.0, search=(0.1, 100.0))
    c2: float = gain(2.0, search=(0.1, 100.0))
    r2: float = param(2.5, 1.0, _v.MAX_EXPONENT)
    phi2: float = param(0.6, 0.0, 1.0, hi_open=True)
    eps: float = param(
        0.01, 1e-9, 1.0, lo_open=False, hi_open=True, why="so that pi/(2 eps) stays finite", search=(1e-4, 0.5)
    )
    boundary_layer: float = gain(0.0, lo_open=False, search=(1e-6, 1.0))
    adaptation_rate: float = gain(1.0, search=(0.1, 1000.0))
    adaptation: str = choice("paper", ("paper", "per_joint", "torque"))
    #: â(0) = (â0, â1, â2) at t0 (the paper starts at 0; Theorem 2's time bound assumes the bound
    #: already covers the uncertainty)
    a0_init: float = gain(0.0, lo_open=False, search=(1e-2, 3e3))
    a1_init: float = gain(0.0, lo_open=False)
    a2_init: float = gain(0.0, lo_open=False)
    bound_cap: float = gain(0.0, lo_open=False)
    velocity_term: str = choice("on", ("on", "off"))
    #: with ``adaptation = "torque"``: each joint's bound capped at this share of its motor's effort
    #: limit (a joint without one is not capped)
    torque_cap: float = param(1.0, 0.0, 10.0)
    #: κ of the switching term's integral ``v' = κ u_sw`` (0: none, the paper's)
    integral_rate: float = gain(0.0, lo_open=False, search=(0.1, 1000.0))
    switching_on: str = choice("sbar", ("sbar", "s"))

    #: a tune holds the per-joint bound in torque units, capped at each motor: under the torque limits of
    #: a real arm the paper's one bound in rad/s² winds up while the torque is clipped (Section 5.3's
    #: saturation remark; docs/tune.md: 300 trials found no Panda gains within the limits with it)
    tune_defaults = {"adaptation": "torque", "switching_on": "s"}

    @classmethod
    def runaway_remedies(cls, params: dict[str, Any]) -> list[str]:
        """The variants that bound the adaptive law (docs/method.md), less those ``params`` already use."""
        get = params.get
        return [
            text
            for used, text in (
                (get("adaptation") == "torque", 'adaptation = "torque", a per-joint bound in N·m capped at each motor'),
                (get("velocity_term") == "off", 'velocity_term = "off"'),
                (bool(get("bound_cap")), "bound_cap"),
            )
            if not used
        ]

    #: for ``η1 = r1`` and for ``η1 = φ1``, what the kernel needs of η1 alone: ``1/η1``,
    #: ``β = c1^(-1/η1)``, ``η1/β`` and ``β/η1``
    derived = ("inv_r1", "beta_r1", "k_r1", "b_r1", "inv_phi1", "beta_phi1", "k_phi1", "b_phi1")
    derived_from = ("c1", "r1", "phi1")

    def vector(self) -> np.ndarray:
        """The fields (:meth:`Params.vector`), then :attr:`derived`, computed once here with the same
        operations as the kernel did in every call, so the same bits."""
        c1 = float(self.c1)
        derived = []
        for eta in (float(self.r1), float(self.phi1)):
            inv = 1.0 / eta
            beta = c1 ** (-inv)
            derived += [inv, beta, eta / beta, beta / eta]
        return np.append(super().vector(), derived)

    @property
    def surface(self) -> NFNFSM:
        return NFNFSM(self.alpha1, self.c1, self.r1, self.phi1)


P = ANFNFSMCParams.slots()
#: ``adaptation = "per_joint"`` and ``velocity_term = "off"`` as the kernel reads them (a choice is its
#: index among its options)
PER_JOINT = float(dict(ANFNFSMCParams._choices())["adaptation"].index("per_joint"))
TORQUE = float(dict(ANFNFSMCParams._choices())["adaptation"].index("torque"))
#: where the kernel finds the joints' motor limits (:meth:`ANFNFSMC.joint_values`): after the vector
EFFORT = len(ANFNFSMCParams().vector())
VELOCITY_OFF = float(dict(ANFNFSMCParams._choices())["velocity_term"].index("off"))
ON_S = float(dict(ANFNFSMCParams._choices())["switching_on"].index("s"))


@njit(**JIT, inline="always")
def nfnfsm_core(y, r, p, out, sbar, at_r1, at_phi1):
    """The law without its switching term: ``out[:n] = a_cmd`` of (41)–(43) before ``u2``,
    ``out[n:2n] = s``, ``sbar = ϑ∘s``; returns ``(‖s̄‖, ‖q‖, ‖q̇‖²)``. ``p`` as ANFNFSMCParams's
    vector (or a subclass's: its fields come first, at the same places), the values derived for
    η1 = r1 at ``at_r1`` and for η1 = φ1 at ``at_phi1`` (the caller's slots of ``inv_r1``, ``inv_phi1``)."""
    n = r.shape[1]
    alpha1, c1, r1, phi1 = p[P.alpha1], p[P.c1], p[P.r1], p[P.phi1]
    alpha2, c2, r2, phi2 = p[P.alpha2], p[P.c2], p[P.r2], p[P.phi2]
    eps = p[P.eps]
    nsb2 = 0.0
    nq2 = 0.0
    ndq2 = 0.0
    for i in range(n):  # y = [q, q̇, …], r = [qd; q̇d; q̈d], out = [a_cmd, s, …], indexed in place (no views)
        qi, dqi = y[i], y[n + i]
        e = qi - r[0, i]
        de = dqi - r[1, i]
        ae = abs(e)
        if ae > 1.0:
            gam = r1
            epow = ae ** (r1 - 1.0)
            sge = ae**r1 * sign(e)
        else:
            gam = 1.0
            epow = 1.0
            sge = e
        g = alpha1 * sge + de
        ag = abs(g)
        sgn_g = sign(g)
        high = ag / c1 > 1.0
        eta = r1 if high else phi1
        at = at_r1 if high else at_phi1  # 1/η1, c1^(-1/η1), η1/β, β/η1: computed once
        inv, beta, k, b_eta = p[at], p[at + 1], p[at + 2], p[at + 3]
        s = e + beta * ag**inv * sgn_g
        varpi = ag ** (inv - 1.0) if ag > 0.0 else 0.0
        as_ = abs(s)
        R = (alpha2 * as_**r2 + c2 * as_**phi2) * sign(s)
        out[i] = r[2, i] - (
            k * ag ** (2.0 - inv) * sgn_g + alpha1 * epow * (eta * g + gam * de) + k * psi_ratio(varpi, eps) * R
        )
        sb = b_eta * varpi * s
        sbar[i] = sb
        out[n + i] = s
        nsb2 += sb * sb
        nq2 += qi * qi
        ndq2 += dqi * dqi
    return math.sqrt(nsb2), math.sqrt(nq2), ndq2


@njit(**JIT, inline="always")
def switching(out, sbar, rho, nsb, delta):
    """``a_cmd -= ρ s̄/(‖s̄‖ + δ)`` (the term ``u2`` of (44), over ``M0``)."""
    den = nsb + delta
    if den > 0.0:
        f = rho / den
        for i in range(sbar.shape[0]):
            out[i] -= f * sbar[i]


@njit(**JIT, inline="always")
def capped(rho, cap):
    """``min(ρ, cap)``, ``ρ`` itself for ``cap = 0`` (no cap)."""
    return rho if cap <= 0.0 or rho <= cap else cap


@njit(**JIT, inline="always")
def integral_term(y, out, sw, k, kap, p, torque, share, cap):
    """The switching term's integral (``integral_rate = κ > 0``): ``v_i' = κ sw_i``, held while ``|v_i|``
    is at its limit and ``sw_i`` pushes it further (``torque_cap`` times joint i's motor limit with
    ``torque``, else ``bound_cap``; none where that is 0), then ``sw += v``. ``v`` is ``y[k:k + n]``,
    its derivative goes to ``out[k:k + n]``."""
    for i in range(sw.shape[0]):
        v = y[k + i]
        dv = kap * sw[i]
        lim = share * p[EFFORT + i] if torque else cap
        if lim > 0.0 and ((v >= lim and dv > 0.0) or (v <= -lim and dv < 0.0)):
            dv = 0.0
        out[k + i] = dv
        sw[i] += v


@njit(**JIT)
def anfnfsmc_kernel(t, y, r, p, m, out):
    """ANFNFSMC (41)–(45): ``x_c = [â0, â1, â2]``, ``â' = λ‖s̄‖(1, ‖q‖, ‖q̇‖²)``; the bound variants
    ``bound_cap`` (ρ capped) and ``velocity_term = "off"`` (no ``â2‖q̇‖²``), and with ``integral_rate > 0``
    the switching term's integral ``v`` after the bounds in ``x_c``."""
    n = r.shape[1]
    sbar = stack_empty(n)
    nsb, nq, ndq2 = nfnfsm_core(y, r, p, out, sbar, P.inv_r1, P.inv_phi1)
    if p[P.switching_on] == ON_S:  # the switching term and the adaptation read s itself (in place of s̄)
        ns2 = 0.0
        for i in range(n):
            sbar[i] = out[n + i]
            ns2 += sbar[i] * sbar[i]
        nsb = math.sqrt(ns2)
    c = 2 * n  # x_c = y[2n:]
    lam, delta, cap = p[P.adaptation_rate], p[P.boundary_layer], p[P.bound_cap]
    if p[P.velocity_term] == VELOCITY_OFF:
        ndq2 = 0.0
    torque = p[P.adaptation] == TORQUE
    kap = p[P.integral_rate]
    if torque or p[P.adaptation] == PER_JOINT:
        # per joint: x_c = [â0_1, â1_1, â2_1, â0_2, …], â_i' = λ|s̄_i|(1, ‖q‖, ‖q̇‖²), the switching term
        # ρ_i s̄_i/(|s̄_i| + δ) per joint; "torque": ρ_i in N·m, capped at the motors, a torque (M0⁻¹ τ_sw)
        sw = stack_empty(n)
        share = p[P.torque_cap]
        for i in range(n):
            asb = abs(sbar[i])
            rho_i = y[c + 3 * i] + y[c + 3 * i + 1] * nq + y[c + 3 * i + 2] * ndq2
            if torque:
                limit = share * p[EFFORT + i]
                if limit > 0.0 and rho_i > limit:
                    rho_i = limit
            else:
                rho_i = capped(rho_i, cap)
            w = lam * asb
            out[2 * n + 3 * i] = w
            out[2 * n + 3 * i + 1] = w * nq
            out[2 * n + 3 * i + 2] = w * ndq2
            den = asb + delta
            sw[i] = rho_i * sbar[i] / den if den > 0.0 else 0.0
        if kap > 0.0:
            integral_term(y, out, sw, c + 3 * n, kap, p, torque, share, cap)
        if torque:
            acc = stack_empty(n)
            L = stack_empty(n * n)
            if not solve_spd(m, n, sw, L, acc):
                raise ValueError("the nominal mass matrix is not positive definite")
            for i in range(n):
                out[i] -= acc[i]
        else:
            for i in range(n):
                out[i] -= sw[i]
        return
    rho = capped(y[c] + y[c + 1] * nq + y[c + 2] * ndq2, cap)
    w = lam * nsb
    out[2 * n] = w
    out[2 * n + 1] = w * nq
    out[2 * n + 2] = w * ndq2
    if kap > 0.0:
        sw = stack_empty(n)
        den = nsb + delta
        f = rho / den if den > 0.0 else 0.0
        for i in range(n):
            sw[i] = f * sbar[i]
        integral_term(y, out, sw, c + 3, kap, p, False, 0.0, cap)
        for i in range(n):
            out[i] -= sw[i]
        return
    switching(out, sbar, rho, nsb, delta)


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
    ``x_c = [â0, â1, â2]``, starting at ``[a0_init, a1_init, a2_init]`` (the paper: 0).
    """

    kind = "anfnfsmc"
    label = "Proposed (ANFNFSMC)"
    Params = ANFNFSMCParams
    kernel = anfnfsmc_kernel

    @property
    def n_states(self) -> int:  # type: ignore[override]
        bounds = 3 if self.params.adaptation == "paper" else 3 * self.nv
        return bounds + (self.nv if self.params.integral_rate > 0 else 0)

    @property
    def model_terms(self) -> tuple[str, ...]:  # type: ignore[override]
        """``("M",)`` for ``adaptation = "torque"`` (the switching torque as an acceleration), else none."""
        return ("M",) if self.params.adaptation == "torque" else ()

    def joint_values(self) -> np.ndarray:
        """With ``adaptation = "torque"``: each joint's motor limit [N·m] (the nominal model's URDF effort
        limit; 0, no cap, where it has none)."""
        if self.params.adaptation != "torque":
            return np.zeros(0)
        return np.array([0.0 if e is None or not e > 0 else float(e) for e in self.nominal.limits()["effort"]])

    def initial_state(self, t0: float, q0: np.ndarray, dq0: np.ndarray, ref0: Any) -> np.ndarray:
        """``[â0, â1, â2] = [a0_init, a1_init, a2_init]`` (for each joint with ``adaptation = "per_joint"``
        or ``"torque"``), then the integral ``v = 0`` (with ``integral_rate > 0``)."""
        p = self.params
        extra = self._integral_states()
        bounds = [p.a0_init, p.a1_init, p.a2_init] * ((self.n_states - extra) // 3)
        return np.array(bounds + [0.0] * extra, dtype=float)

    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The adaptive bounds never fall (``â' ≥ 0`` from ``â(0) ≥ 0``): ``[0, ∞)``; the integral ``v``
        within ``±torque_cap`` times each motor's limit (``"torque"``) or ``±bound_cap`` (none where 0)."""
        extra = self._integral_states()
        lo = np.zeros(self.n_states)
        hi = np.full(self.n_states, math.inf)
        if extra:
            p = self.params
            if p.adaptation == "torque":
                caps = p.torque_cap * self.joint_values()
            else:
                caps = np.full(extra, p.bound_cap)
            caps = np.where(caps > 0, caps, math.inf)
            lo[-extra:], hi[-extra:] = -caps, caps
        return lo, hi

    def _integral_states(self) -> int:
        """How many of :attr:`n_states` are the integral ``v`` (after the bounds): one per joint with
        ``integral_rate > 0``, none for a law without states (NFNFSMC)."""
        return self.nv if self.params.integral_rate > 0 and self.n_states else 0

    def state_units(self) -> list[str]:
        """â0 + â1‖q‖ + â2‖q̇‖² is an acceleration bound: [rad/s²], [1/s²], [1/rad] (a torque bound
        with ``adaptation = "torque"``: [N·m], [N·m/rad], [N·m·s²/rad²])."""
        extra = self._integral_states()
        if self.params.adaptation == "torque":
            return ["N·m", "N·m/rad", "N·m·s²/rad²"] * self.nv + ["N·m"] * extra
        return ["rad/s²", "1/s²", "1/rad"] * ((self.n_states - extra) // 3) + ["rad/s²"] * extra

    def state_names(self) -> list[str]:
        v = [f"v_{i + 1}" for i in range(self._integral_states())]
        if self.params.adaptation != "paper":
            return [f"a{k}_hat_{i + 1}" for i in range(self.nv) for k in range(3)] + v
        return ["a0_hat", "a1_hat", "a2_hat"] + v

    def terms(self, e: np.ndarray, de: np.ndarray) -> NFNFSMTerms:
        """The NFNFSM intermediate quantities (38) at ``(e, ė)`` (numpy, any shape)."""
        return self.params.surface.terms(e, de)


__all__ = ["ANFNFSMC", "ANFNFSMCParams", "anfnfsmc_kernel", "capped", "nfnfsm_core", "switching"]
