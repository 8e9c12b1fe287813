"""Does the adaptive bound starting at zero explain why ANFNFSMC settles later than Theorem 2's
bound from a large initial error? (Not in the paper.)

Experiment: the paper's two-link arm (true vs nominal masses, the paper's d(t)), ‖e(0)‖ = 10 rad
along (1, -1), dt = 1e-5 s, settling to |e| ≤ 1e-4 rad. Run once with â(0) = 0 (the paper), then
with â(0) set to the bound that run ended with (so the bound covers the uncertainty from t = 0,
as Theorem 2 assumes), and with twice that.

    python examples/adaptive_start.py          # ~1 min on 2 cores; FTSMC_QUICK=1: e0 = 1 rad, dt = 1e-4
"""

import os

import numpy as np

from ftsmc import Scenario, theorem2_bound
from ftsmc.controllers import ANFNFSMCParams
from ftsmc.sweep import Grid

quick = os.environ.get("FTSMC_QUICK") == "1"
e0, dt = (1.0, 1e-4) if quick else (10.0, 1e-5)
base = Scenario(
    robot="two_link", T=6.0, dt=dt, reference={"kind": "paper_exponential", "k": 1.25}, disturbance={"kind": "paper"}
)
scn = Grid(base, {"e0_norm": [e0]}, e0_direction=[1.0, -1.0]).scenarios()[0]
p = ANFNFSMCParams()
bound = theorem2_bound(p.alpha1, p.c1, p.r1, p.phi1, p.alpha2, p.c2, p.r2, p.phi2, n=2)
print(f"Theorem 2: reaching within {bound.reaching:.3f} s, settled within {bound.total:.3f} s")
first = scn.run()
a_end = first.xc[-1]
for label, a in (
    ("â(0) = 0 (the paper)", np.zeros(3)),
    ("â(0) = the bound reached at the end", a_end),
    ("â(0) = twice that", 2 * a_end),
):
    res = first if not a.any() else scn.replace(params={"a0_init": a[0], "a1_init": a[1], "a2_init": a[2]}).run()
    m = res.metrics(1e-4, 1e-4)
    print(
        f"{label:38s} â(0) = [{a[0]:.4g}, {a[1]:.4g}, {a[2]:.4g}]: reaching {m.total_reaching_time:.3f} s, "
        f"settled {m.total_settling_time:.3f} s (‖e(0)‖ = {e0:g} rad)"
    )

# Where the time goes: in the closed loop ṡ = −α1|e|^(γ1−1)∘s − ψε(ϖ)∘R − … (SPEC), the reaching law R
# acts through ψε(ϖ), ϖ = |g|^(1/η1 − 1): far from the surface |g| is large, ϖ small and ψε(ϖ) well
# below 1, a factor Theorem 2's Tr (with θ = 1) does not carry.
from ftsmc.functions import psi_eps  # noqa: E402

m = first.metrics(1e-4, 1e-4)
w = np.asarray(psi_eps(p.surface.terms(first.e, first.de).varpi, p.eps)).min(axis=1)
reach = first.t <= m.total_reaching_time
if m.total_reaching_time <= bound.reaching:
    print(f"reaching within Theorem 2's Tr = {bound.reaching:.3f} s: nothing to explain at this ‖e(0)‖")
else:
    theta = bound.reaching / m.total_reaching_time
    tr = theorem2_bound(p.alpha1, p.c1, p.r1, p.phi1, p.alpha2, p.c2, p.r2, p.phi2, n=2, theta=theta).reaching
    print(
        f"reaching phase (t ≤ {m.total_reaching_time:.3f} s): min over joints of ψε(ϖ) < 0.5 for "
        f"{100 * np.mean(w[reach] < 0.5):.0f} % of it (smallest {w[reach].min():.2g}); Theorem 2's Tr matches "
        f"the measured reaching time with θ = {theta:.2f} in place of 1 (Tr = {tr:.3f} s)"
    )
