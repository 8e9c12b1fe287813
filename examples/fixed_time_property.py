"""The fixed-time property beyond the paper's four initial states, and the gain trade-off.

(a) Lemma 3's system (9) against a finite-time system from |z0| = 1e-3 to 1e6: the settling time
    of the first stays under Tmax, the second's grows without bound;
(b) the two-link arm under the paper's uncertainty and disturbance, initial error norm from 1e-3
    to 10 rad (4 orders): ANFNFSMC against Controller 3, with Theorem 2's bound;
(c) reaching-law gains (α2, c2): convergence time against peak torque.

Runs the sweeps in examples/sweeps/ with ftsmc.sweep (resumable: a second run reuses the
finished runs) and writes fixed_time_property.png and fixed_time_property.json.

    python examples/fixed_time_property.py
"""

import argparse  # noqa: E402
import json
import math
from pathlib import Path

import numpy as np
from _common import out_dir, quick
from scipy.integrate import quad

import ftsmc
from ftsmc.sweep import Grid, load_sweep, sweep
from ftsmc.viz.plots import plt, save_figure

HERE = Path(__file__).resolve().parent
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--workers", type=int, default=None, help="local processes (default: up to 2)")
ap.add_argument("--readme", default=None, help="regenerate the marked study section of this README")
args = ap.parse_args()
out = out_dir("fixed_time_property")
workers = args.workers

# (a) Lemma 3: exact settling time ∫0^|z0| dz / |f(z)| of the fixed-time system, against the
#     finite-time terminal attractor z' = -c sig(z)^phi, T = |z0|^(1-phi) / (c (1-phi))
alpha, c, r, phi = 1.0, 1.0, 2.0, 0.6
tmax = ftsmc.lemma3_tmax(alpha, c, r, phi)
z0s = np.logspace(-3, 6, 28)


def t_fixed(z0):
    t = quad(lambda z: -1.0 / float(ftsmc.lemma3_rhs(z, alpha, c, r, phi)), 0.0, min(z0, 1.0), limit=200)[0]
    return t + ((1 - z0 ** (1 - r)) / ((alpha + c) * (r - 1)) if z0 > 1 else 0.0)


lemma = {
    "z0": z0s.tolist(),
    "fixed_time_s": [t_fixed(z) for z in z0s],
    "finite_time_s": (z0s ** (1 - phi) / (c * (1 - phi))).tolist(),
    "tmax_s": tmax,
}

# (b) two-link arm, settling time against ‖e(0)‖
grid, opts = load_sweep(HERE / "sweeps" / "fixed_time.toml")
if quick():
    grid = Grid(
        grid.base.replace(T=2.0), grid.axes, [1.0, -1.0], {"e0_norm": [1e-3, 1e-1, 1.0], "dt": [1e-3, 1e-3, 1e-3]}
    )
ft = sweep(grid, out / "sweep_fixed_time", workers=workers, **opts)
bound = ftsmc.theorem2_bound(1, 1, 2, 0.6, 2, 2, 2.5, 0.6, n=2)
arm = {
    "rows": ft.rows,
    "theorem2_total_s": bound.total,
    "theorem2_reaching_s": bound.reaching,
    "tolerance_rad": opts["error_tol"],
}

# (c) gain trade-off
ggrid, gopts = load_sweep(HERE / "sweeps" / "gains.toml")
if quick():
    ggrid = Grid(ggrid.base.replace(T=3.0, dt=1e-3), {"params.alpha2": [2.0, 8.0], "params.c2": [2.0, 8.0]})
gt = sweep(ggrid, out / "sweep_gains", workers=workers, **gopts)
gains = {"rows": gt.rows, "tolerance_rad": gopts["error_tol"]}

# ---- figure
fig, axes = plt.subplots(1, 3, figsize=(16, 4.6))
a = axes[0]
a.semilogx(z0s, lemma["fixed_time_s"], "o-", ms=3, label="fixed-time (9), α = c = 1, r = 2, φ = 0.6")
a.semilogx(z0s, lemma["finite_time_s"], "s--", ms=3, label="finite-time ż = −c sig(z)^φ")
a.axhline(tmax, color="k", ls=":", label=f"Lemma 3 Tmax = {tmax:.2f} s")
a.set_ylim(0, 3 * tmax)
a.set_xlabel("|z(0)|")
a.set_ylabel("settling time [s]")
a.set_title("(a) Lemma 3 system")
a.legend(fontsize=8)
a.grid(alpha=0.3, which="both")
b = axes[1]
for kind, label, style in (("anfnfsmc", "ANFNFSMC (proposed)", "o-"), ("controller3", "Controller 3 [26]", "s--")):
    rows = sorted([row for row in ft.rows if row["controller"] == kind], key=lambda row: row["e0_norm"])
    e0 = [row["e0_norm"] for row in rows]
    st = [
        row["total_settling_time"] if row["status"] == "ok" and row["total_settling_time"] is not None else math.nan
        for row in rows
    ]
    b.semilogx(e0, st, style, label=label)
    for row in rows:
        if row["status"] != "ok":
            b.annotate("diverged", (row["e0_norm"], 0.2), fontsize=7, rotation=90)
b.axhline(bound.total, color="k", ls=":", label=f"Theorem 2: T ≤ {bound.total:.2f} s")
b.set_xlabel("‖e(0)‖ [rad]")
b.set_ylabel(f"settling time (|e| ≤ {opts['error_tol']:g} rad) [s]")
b.set_title("(b) two-link arm, true vs nominal masses, d(t)")
b.legend(fontsize=8)
b.grid(alpha=0.3, which="both")
cax = axes[2]
ok = [row for row in gt.rows if row["status"] == "ok" and row["total_settling_time"] is not None]
sc = cax.scatter(
    [row["peak_torque_max"] for row in ok],
    [row["total_settling_time"] for row in ok],
    c=[math.log2(row["params.alpha2"]) for row in ok],
    s=[20 + 10 * math.log2(row["params.c2"] * 2) ** 2 for row in ok],
    cmap="viridis",
)
cb = fig.colorbar(sc, ax=cax)
cb.set_label("log2 α2  (marker size: c2)")
cax.set_xscale("log")
cax.set_xlabel("peak |τ| [N·m]")
cax.set_ylabel(f"settling time (|e| ≤ {gopts['error_tol']:g} rad) [s]")
cax.set_title("(c) reaching gains (α2, c2): speed vs torque")
cax.grid(alpha=0.3, which="both")
fig.tight_layout()
save_figure(fig, out / "fixed_time_property.png")
from ftsmc._io import atomic_write_text  # noqa: E402

atomic_write_text(
    out / "fixed_time_property.json",
    json.dumps({"lemma3": lemma, "two_link": arm, "gains": gains}, indent=1, default=float) + "\n",
)

print(
    f"Lemma 3: settling time from |z0| = 1e-3 … 1e6 in [{min(lemma['fixed_time_s']):.3f}, "
    f"{max(lemma['fixed_time_s']):.3f}] s, Tmax = {tmax:.3f} s; finite-time system up to "
    f"{max(lemma['finite_time_s']):.0f} s"
)
for kind in ("anfnfsmc", "controller3"):
    rows = sorted([row for row in ft.rows if row["controller"] == kind], key=lambda row: row["e0_norm"])
    txt = ", ".join(
        f"{row['e0_norm']:g}: "
        + (
            row["status"]
            if row["status"] != "ok"
            else "not settled"
            if row["total_settling_time"] is None
            else f"{row['total_settling_time']:.3f}"
        )
        for row in rows
    )
    print(f"two-link {kind}: ‖e0‖ [rad]: settling [s] = {txt}  (Theorem 2 bound {bound.total:.3f} s)")
if ok:
    print(
        f"gains: {len(ok)} of {len(gt.rows)} runs settled, settling {min(r['total_settling_time'] for r in ok):.3f}"
        f" … {max(r['total_settling_time'] for r in ok):.3f} s, peak torque "
        f"{min(r['peak_torque_max'] for r in ok):.0f} … {max(r['peak_torque_max'] for r in ok):.0f} N·m"
    )
print(f"wrote {out / 'fixed_time_property.png'} and {out / 'fixed_time_property.json'}")

if args.readme:
    import shutil

    readme = Path(args.readme)
    dest = readme.parent / "study" / "fixed_time_property.png"  # beside the page (docs/sweeps.md: docs/study/)
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "fixed_time_property.png", dest)

    def cell(row):
        if row["status"] != "ok":
            return "diverged"
        return "not settled" if row["total_settling_time"] is None else f"{row['total_settling_time']:.3f}"

    by = {k: {row["e0_norm"]: row for row in ft.rows if row["controller"] == k} for k in ("anfnfsmc", "controller3")}
    e0s = sorted(by["anfnfsmc"])
    lines = [
        "Regenerated by `python examples/fixed_time_property.py --readme docs/sweeps.md`.",
        "",
        "![fixed-time property](study/fixed_time_property.png)",
        "",
        f"(a) Lemma 3's system settles within Tmax = {tmax:.3f} s from every |z0| in 1e-3 … 1e6 (exact "
        f"integral: {min(lemma['fixed_time_s']):.3f} … {max(lemma['fixed_time_s']):.3f} s); the finite-time "
        f"system needs up to {max(lemma['finite_time_s']):.0f} s.",
        "",
        f"(b) Two-link arm (true vs nominal masses, the paper's d(t)), settling time [s] to "
        f"|e| ≤ {opts['error_tol']:g} rad against ‖e(0)‖ (Theorem 2 bound {bound.total:.3f} s; dt as in "
        "`examples/sweeps/fixed_time.toml`):",
        "",
        "| ‖e(0)‖ [rad] | " + " | ".join(f"{e:g}" for e in e0s) + " |",
        "|---|" + "---|" * len(e0s),
        "| ANFNFSMC | " + " | ".join(cell(by["anfnfsmc"][e]) for e in e0s) + " |",
        "| Controller 3 | "
        + " | ".join(cell(by["controller3"][e]) if e in by["controller3"] else "" for e in e0s)
        + " |",
        "",
    ]
    over = [
        e
        for e in e0s
        if by["anfnfsmc"][e]["status"] == "ok"
        and by["anfnfsmc"][e]["total_settling_time"] is not None
        and by["anfnfsmc"][e]["total_settling_time"] > bound.total
    ]
    if over:
        worst = max(over, key=lambda e: by["anfnfsmc"][e]["total_settling_time"])
        lines += [
            f"ANFNFSMC settles beyond Theorem 2's {bound.total:.3f} s from ‖e(0)‖ ≥ {min(over):g} rad "
            f"({by['anfnfsmc'][worst]['total_settling_time']:.3f} s at {worst:g} rad): the theorem assumes the "
            "adaptive bound already covers the uncertainty, and the run starts it at zero. How much of the "
            'excess that explains is measured by `python examples/adaptive_start.py` (see "Beyond the paper: '
            'real arms").',
            "",
        ]
    if ok:
        lines.append(
            f"(c) Reaching gains α2, c2 ∈ {{1, 2, 4, 8, 16}}: settling {min(r['total_settling_time'] for r in ok):.3f}"
            f" … {max(r['total_settling_time'] for r in ok):.3f} s for peak torques "
            f"{min(r['peak_torque_max'] for r in ok):.0f} … {max(r['peak_torque_max'] for r in ok):.0f} N·m."
        )
    from ftsmc._io import replace_marked_section

    replace_marked_section(readme, "study", "\n".join(lines))
