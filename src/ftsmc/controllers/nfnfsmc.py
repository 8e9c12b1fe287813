r"""NFNFSMC: the proposed law with a known, fixed uncertainty bound in place of the adaptive one."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ._jit import JIT, njit, stack_empty
from .anfnfsmc import ANFNFSMC, ANFNFSMCParams, nfnfsm_core, switching
from .base import gain


@dataclass(frozen=True)
class NFNFSMCParams(ANFNFSMCParams):
    """The ANFNFSMC's parameters (its adaptive law's unused: ``adaptation_rate``, ``adaptation``,
    ``a*_init``, ``bound_cap``, ``velocity_term``, ``torque_cap``, ``integral_rate``, ``switching_on``) plus
    the fixed bound.

    Args:
        b0, b1, b2: ``ρ = b0 + b1‖q‖ + b2‖q̇‖²`` ≥ 0, the known bound of the lumped
            uncertainty [rad/s²] in place of the adaptive ``(â0, â1, â2)``.
    """

    untuned = (
        "adaptation_rate",
        "adaptation",
        "a0_init",
        "a1_init",
        "a2_init",
        "bound_cap",
        "velocity_term",
        "torque_cap",
        "integral_rate",
        "switching_on",
    )
    tune_defaults = {}  # no adaptive bound to choose

    @classmethod
    def runaway_remedies(cls, params: dict[str, Any]) -> list[str]:
        """None: its bounds are fixed, nothing adapts."""
        return []

    b0: float = gain(5.0, lo_open=False, search=(0.1667, 150))
    b1: float = gain(1.0, lo_open=False, search=(0.03333, 30))
    b2: float = gain(1.0, lo_open=False, search=(0.03333, 30))


P = NFNFSMCParams.slots()


@njit(**JIT)
def nfnfsmc_kernel(t, y, r, p, m, out):
    """NFNFSMC: (41)–(44) with ``ρ = b0 + b1‖q‖ + b2‖q̇‖²``; no controller state."""
    n = r.shape[1]
    sbar = stack_empty(n)
    nsb, nq, ndq2 = nfnfsm_core(y, r, p, out, sbar, P.inv_r1, P.inv_phi1)
    rho = p[P.b0] + p[P.b1] * nq + p[P.b2] * ndq2
    switching(out, sbar, rho, nsb, p[P.boundary_layer])


class NFNFSMC(ANFNFSMC):
    """The non-adaptive NFNFSMC: the same law with the fixed bound ``b0 + b1‖q‖ + b2‖q̇‖²``."""

    kind = "nfnfsmc"
    label = "NFNFSMC (fixed bound)"
    Params = NFNFSMCParams
    kernel = nfnfsmc_kernel

    @property
    def n_states(self) -> int:  # type: ignore[override]
        return 0

    @property
    def bound(self) -> tuple[float, float, float]:
        p = self.params
        return (p.b0, p.b1, p.b2)

    def state_names(self) -> list[str]:
        return []


__all__ = ["NFNFSMC", "NFNFSMCParams", "nfnfsmc_kernel"]
