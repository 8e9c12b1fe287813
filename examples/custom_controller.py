"""Your own control law at compiled speed: Slotine–Li's law, written in one file outside ftsmc
(``examples/slotine_li.py``), run on UR5 against ANFNFSMC with link masses +20 % and a 2 kg
payload unknown to both. A plain Python PD law runs beside them on the same loop (called back from it),
and the Slotine–Li law runs again as a batch over four gain sets.

    python examples/custom_controller.py [--readme docs/your-law.md]
"""

import numpy as np
from slotine_li import SlotineLi

import ftsmc


def main() -> None:
    import argparse
    import time

    from _common import out_dir, quick

    from ftsmc.viz.plots import joint_panels, save_figure

    ap = argparse.ArgumentParser(description="Slotine–Li (a user's law) against ANFNFSMC on UR5")
    ap.add_argument(
        "--readme",
        default=None,
        help="also write the printed table into this page's marked section (docs/your-law.md)",
    )
    args = ap.parse_args()
    lines: list[str] = []

    def say(text: str) -> None:
        print(text, flush=True)
        lines.append(text)

    out = out_dir("custom_controller")
    nominal = ftsmc.load_robot("ur5")
    plant = nominal.perturbed(mass_scale=1.2, payload=2.0)  # +20 % link masses, 2 kg at tool0
    q_mid = np.array([0.0, -1.2, 1.2, -1.5, -1.5, 0.0])  # [rad]
    ref = ftsmc.Sinusoid(offset=q_mid, amplitude=[0.3] * 6, frequency=0.4)
    q0 = q_mid + 0.1  # start 0.1 rad off [rad]
    T, dt = (1.0, 1e-3) if quick() else (4.0, 1e-3)
    kp, kd = 400.0, 40.0

    def pd_gravity(t, q, dq, r):
        """A plain Python law: PD plus the nominal gravity, τ = G0(q) − Kp e − Kd ė [N·m]."""
        return nominal.gravity(q) - kp * (q - r[0]) - kd * (dq - r[1])

    laws = {
        "ANFNFSMC": ftsmc.ANFNFSMC(nominal, adaptation_rate=10.0),
        "Slotine–Li": SlotineLi(nominal),
        "PD + gravity (Python)": pd_gravity,
    }
    say(f"UR5, link masses x1.2, payload 2 kg, sinusoid 0.3 rad at 0.4 Hz, T = {T} s, dt = {dt} s")
    say(f"{'controller':<24} {'IAE [rad·s]':>12} {'max|e| t>T/2 [rad]':>19} {'peak |τ| [N·m]':>15} {'wall [s]':>9}")
    runs = {}
    for name, law in laws.items():
        t0 = time.perf_counter()
        res = ftsmc.simulate(plant, law, ref, q0, T=T, dt=dt)
        wall = time.perf_counter() - t0
        runs[name] = res
        m = res.metrics()
        late = np.max(np.abs(res.e[res.t >= T / 2]))
        say(f"{name:<24} {sum(m.iae):>12.4f} {late:>19.2e} {max(m.peak_torque):>15.1f} {wall:>9.2f}")
    # the same law as a batch over four gain sets, in one integration
    gains = [dict(lam=5.0, k=50.0), dict(lam=10.0, k=50.0), dict(lam=5.0, k=20.0), dict(lam=10.0, k=20.0)]
    batch = ftsmc.simulate_batch(plant, [SlotineLi(nominal, **g) for g in gains], ref, [q0] * 4, T=T, dt=dt)
    say("Slotine–Li gain sweep (one batched integration):")
    for g, res in zip(gains, batch):
        what = f"IAE {sum(res.metrics().iae):.4f} rad·s" if isinstance(res, ftsmc.Result) else f"failed: {res}"
        say(f"  lam = {g['lam']:>4}, k = {g['k']:>5}: {what}")
    one = runs["Slotine–Li"]
    same = np.array_equal(batch[0].q, one.q) and np.array_equal(batch[0].tau, one.tau)
    say(f"batched run 1 equals the single run bit for bit: {same}")
    save_figure(
        joint_panels(runs, "e", "e{j} [rad]", "UR5 (+20 % mass, 2 kg payload): tracking errors"), out / "errors.png"
    )
    print(f"figure in {out}")
    if args.readme:
        from ftsmc._io import replace_marked_section

        replace_marked_section(args.readme, "custom", "```text\n" + "\n".join(lines) + "\n```")


if __name__ == "__main__":
    main()
