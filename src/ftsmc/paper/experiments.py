"""Section 5 of the source paper as data: its initial states, desired signals, parameter sets,
comparison controllers, Table 1, the tolerances its claims are checked with, every run as a
:class:`~ftsmc.scenarios.Scenario`, the theorems' bounds and Figure 1's sliding motions."""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..bounds import theorem1_bound, theorem2_bound
from ..controllers import ANFNFSMCParams
from ..scenarios import Scenario
from ..surfaces import FNFSM, NFNFSM, NFSM, sliding_motion

Section = Literal["fig1", "5.1", "5.2", "5.3", "5.4"]
SECTIONS: tuple[str, ...] = ("fig1", "5.1", "5.2", "5.3", "5.4")

INITIAL_STATES = {"I1": (1.0, 1.0), "I2": (2.5, -0.5), "I3": (6.0, 5.0), "I4": (-2.0, 3.0)}
DESIRED = {"D1": 1.25, "D2": 2.0, "D3": 3.0, "D4": 5.0}
PARAMETER_SETS: dict[str, dict[str, float]] = {
    "P1": {},
    "P2": {"r1": 2.5, "phi1": 0.55, "r2": 3.0, "phi2": 0.55},
    "P3": {"alpha1": 2.0, "c1": 2.0},
    "P4": {"alpha2": 8.0, "c2": 8.0},
}
COMPARISON = {
    "controller1": "Controller 1",
    "controller2": "Controller 2",
    "controller3": "Controller 3",
    "proposed": "Proposed controller",
}
_KIND = {
    "controller1": "controller1",
    "controller2": "controller2",
    "controller3": "controller3",
    "proposed": "anfnfsmc",
}
#: Table 1 of the paper: (controller, joint) -> (IAE, ITAE)
TABLE1: dict[tuple[str, int], tuple[float, float]] = {
    ("controller1", 1): (1.1377, 0.6199),
    ("controller1", 2): (0.9725, 0.5155),
    ("controller2", 1): (0.9569, 0.5091),
    ("controller2", 2): (0.8429, 0.4496),
    ("controller3", 1): (1.1660, 0.6402),
    ("controller3", 2): (1.2657, 0.7525),
    ("proposed", 1): (0.6842, 0.2555),
    ("proposed", 2): (0.6009, 0.2208),
}
#: A tracking error or sliding variable counts as converged once it stays within this band [rad].
ERROR_TOL = 1e-2
SLIDING_TOL = 1e-2
#: A finer band, reported beside the claims (not used for pass/fail).
FINE_TOL = 1e-3
#: Figure 1: a sliding motion x1(t) from x1(0) = 5 counts as converged once |x1| <= this.
FIG1_TOL = 1e-2
TABLE1_RTOL = 0.10


def experiments(dt: float = 1e-4, T: float = 6.0) -> dict[str, dict[str, Scenario]]:
    """Every closed-loop run of Section 5, by section and case label."""
    base = Scenario(
        robot="two_link",
        controller="anfnfsmc",
        q0=(2.0, 0.5),
        T=T,
        dt=dt,
        reference={"kind": "paper_exponential", "k": 1.25},
        disturbance={"kind": "paper"},
    )
    out: dict[str, dict[str, Scenario]] = {
        "5.1": {k: base.replace(q0=q0, name=f"5.1 {k}") for k, q0 in INITIAL_STATES.items()},
        "5.2": {
            k: base.replace(q0=(1.5, 1.0), reference={"kind": "paper_exponential", "k": kk}, name=f"5.2 {k}")
            for k, kk in DESIRED.items()
        },
        "5.3": {k: base.replace(q0=(1.5, 1.5), params=dict(p), name=f"5.3 {k}") for k, p in PARAMETER_SETS.items()},
        "5.4": {k: base.replace(controller=_KIND[k], name=f"5.4 {k}") for k in COMPARISON},
    }
    return out


def theorem_bounds(params: dict[str, float] | None = None, n: int = 2) -> dict[str, float]:
    """Theorem 1 and Theorem 2 (θ = 1) bounds [s] for a parameter set (P1 defaults)."""
    p = ANFNFSMCParams(**(params or {}))  # type: ignore[arg-type]
    args = (p.alpha1, p.c1, p.r1, p.phi1, p.alpha2, p.c2, p.r2, p.phi2)
    b1 = theorem1_bound(*args)
    b2 = theorem2_bound(*args, n=n, theta=1.0)
    return {
        "thm1_reaching": b1.reaching,
        "thm1_sliding": b1.sliding,
        "thm1_total": b1.total,
        "thm2_reaching": b2.reaching,
        "thm2_sliding": b2.sliding,
        "thm2_total": b2.total,
    }


def figure1_motions(T: float = 4.0, dt: float = 1e-4) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Figure 1: x1(t) on each sliding surface from x1(0) = 5 with the paper's parameters."""
    surfaces = {
        "NFNFSM (proposed)": NFNFSM(1.0, 1.0, 2.0, 0.6),
        "NFSM [39]": NFSM(1.0, 1.0, 2.0, 0.6),
        "FNFSM [34]": FNFSM(1.0, 1.0, 2.0, 0.6, 0.01),
    }
    return {k: sliding_motion(s, 5.0, T=T, dt=dt) for k, s in surfaces.items()}  # type: ignore[arg-type]
