"""``ftsmc excite``: an excitation trajectory for identify — its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ._common import _positive_float, _positive_int, _robot_arg


def add(sub: Any) -> None:
    """``ftsmc excite``'s flags."""
    from ..robots import robot_names

    pe = sub.add_parser(
        "excite",
        help="design a Fourier excitation within the arm's limits: a scenario and a trajectory CSV for identify",
    )
    pe.add_argument(
        "--arm", required=True, help=f"the arm: {', '.join(robot_names())}, a URDF path or an arm file ARM.toml"
    )
    pe.add_argument("--T", type=_positive_float("--T"), default=30.0, help="the log's length [s] (default 30)")
    pe.add_argument("--out", required=True, help="the output folder: excitation.toml, trajectory.csv")
    pe.add_argument(
        "--rate", type=_positive_float("--rate"), default=1000.0, help="the CSV's sample rate [Hz] (default 1000)"
    )
    pe.add_argument(
        "--base-frequency", type=_positive_float("--base-frequency"), default=0.1, help="[Hz] (default 0.1)"
    )
    pe.add_argument("--harmonics", type=_positive_int("--harmonics"), default=5, help="per joint (default 5)")
    pe.add_argument(
        "--speed-fraction",
        type=_positive_float("--speed-fraction"),
        default=0.8,
        help="of the velocity limits (default 0.8)",
    )
    pe.add_argument("--seed", type=int, default=0, help="the optimiser's seed (default 0)")


def run(args) -> int:
    import tomli_w

    from .._io import staged_folder
    from ..identification import excite, scenario_table
    from ..robots import load_robot, robot_names

    arm = _robot_arg(args.arm) or args.arm
    robot = load_robot(arm)
    ex = excite(
        robot,
        args.T,
        base_frequency=args.base_frequency,
        harmonics=args.harmonics,
        speed_fraction=args.speed_fraction,
        seed=args.seed,
    )
    arm_ref = arm if arm in robot_names() else str(Path(arm).resolve())
    rows = ex.samples(args.rate)
    n = robot.nv
    header = ["t"] + [f"{k}.{j}" for k in ("q", "v", "a") for j in robot.joint_names]
    out = Path(args.out)
    with staged_folder(out) as stage:
        text = (
            f"# An excitation of {robot.name} for ftsmc identify (ftsmc excite); ftsmc simulate runs it\n"
            + tomli_w.dumps(scenario_table(ex, arm_ref))
        )
        (stage / "excitation.toml").write_text(text, encoding="utf-8")
        with open(stage / "trajectory.csv", "w", encoding="utf-8") as fh:
            fh.write(",".join(header) + "\n")
            for r in rows:
                fh.write(",".join(f"{x:.10g}" for x in r) + "\n")
    use = ex.usage
    print(
        f"wrote {out / 'excitation.toml'}, {out / 'trajectory.csv'} ({rows.shape[0]} rows at {args.rate:g} Hz, "
        f"{n} joints)"
    )
    for j, name in enumerate(robot.joint_names):
        print(
            f"{name}: condition {ex.condition[j]:.3g}; uses {100 * use['position_range'][j]:.0f} % of its range, "
            f"{100 * use['velocity'][j]:.0f} % of its velocity limit, "
            f"{100 * use['effort'][j]:.0f} % of its effort limit"
        )
    return 0
