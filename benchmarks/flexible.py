"""The flexible-joint plant's cost against the rigid plant's: the compiled ANFNFSMC over 1 s at dt = 1e-4 on the
paper's two-link arm (Section 5.1's first start, its reference and disturbance; K = 1e6 N·m/rad, the law reading
the motors) and on the Panda (its tuned gains, a 0.3 rad quintic; K = 1e5 N·m/rad), the two plants in
alternation, round after round; prints each one's µs per step (medians over the rounds) and their ratio.

    python benchmarks/flexible.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import time
import tomllib
from pathlib import Path

import ftsmc

ROOT = Path(__file__).resolve().parents[1]


def _cases():
    paper = ftsmc.Scenario(
        robot="two_link", controller="anfnfsmc", q0=(2.0, 0.5), T=1.0, dt=1e-4,
        reference={"kind": "paper_exponential", "k": 1.25}, disturbance={"kind": "paper"},
    )  # fmt: skip
    panda = ftsmc.load_robot("panda")
    params = tomllib.loads((ROOT / "tests" / "data" / "tuned" / "panda_anfnfsmc.toml").read_text())["params"]
    ref = ftsmc.Quintic(start=panda.home(), goal=panda.within_limits(panda.home() + 0.3), duration=0.6)

    def on_panda(**kw):
        return ftsmc.simulate(panda, ftsmc.ANFNFSMC(panda, **params), ref, panda.home() + 0.02, T=1.0, dt=1e-4, **kw)

    return {
        "two_link": (
            lambda: paper.run(),
            lambda: paper.replace(engine="flexible", flexible={"joint_stiffness": 1e6, "measure": "motor"}).run(),
        ),
        "panda": (
            lambda: on_panda(),
            lambda: on_panda(engine="flexible", flexible={"joint_stiffness": 1e5, "measure": "motor"}),
        ),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    print("arm        rigid [µs/step]  flexible [µs/step]  flexible/rigid")
    for name, (rigid, flexible) in _cases().items():
        rigid(), flexible()  # compile and warm up
        times: dict[str, list[float]] = {"rigid": [], "flexible": []}
        for _ in range(args.rounds):
            for label, f in (("rigid", rigid), ("flexible", flexible)):
                t = time.perf_counter()
                f()
                times[label].append((time.perf_counter() - t) / 1e4 * 1e6)
        r, fl = statistics.median(times["rigid"]), statistics.median(times["flexible"])
        print(f"{name:<10} {r:>15.2f}  {fl:>18.2f}  {fl / r:>14.2f}")


if __name__ == "__main__":
    main()
