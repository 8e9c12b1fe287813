"""``ftsmc identify``: an arm's joint dynamics from its logs:
its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

import sys
from typing import Any

from ..errors import FtsmcError
from ._common import _positive_float, _robot_arg


def add(sub: Any) -> None:
    """``ftsmc identify``'s flags."""
    from ..robots import robot_names

    pi = sub.add_parser(
        "identify",
        help="measure the arm's rotor inertia, damping and friction from its logs; write an arm file",
    )
    pi.add_argument(
        "--arm", required=True, help=f"the arm: {', '.join(robot_names())}, a URDF path or an arm file ARM.toml"
    )
    pi.add_argument(
        "--log",
        action="append",
        required=True,
        metavar="LOG",
        help="a log (repeatable): .npz (t, q, tau, joint_names; or an ftsmc run.npz), .csv / .parquet (columns t, "
        "q.<joint>, tau.<joint>, optional v.<joint>), a ROS 2 bag (folder, .db3, .mcap) or a ROS 1 .bag",
    )
    pi.add_argument(
        "--topic", default="/joint_states", help="a bag's sensor_msgs/msg/JointState topic (default /joint_states)"
    )
    pi.add_argument("--out", required=True, help="the output folder: arm.toml, report.md, fit.png, identified.json")
    pi.add_argument(
        "--cutoff", type=_positive_float("--cutoff"), metavar="HZ", help="the low-pass cutoff (default: from the data)"
    )
    pi.add_argument(
        "--velocity-threshold",
        type=float,
        default=0.05,
        metavar="RAD_PER_S",
        help="samples slower than this are left out of a joint's fit (default 0.05)",
    )
    pi.add_argument(
        "--validate", action="append", metavar="LOG", help="a held-out log: print the prediction error on it"
    )
    pi.add_argument(
        "--fit",
        choices=("joints", "payload"),
        default="joints",
        help="joints: each joint's armature, damping, friction (default); payload: also a point-mass payload's mass "
        "and centre at --frame",
    )
    pi.add_argument(
        "--frame", help="with --fit payload: the frame the payload is fixed at (default: the arm's tool frame)"
    )


def run(args) -> int:
    import time

    from ..identification import identify, read_log, write_outputs
    from ..robots import load_robot

    t0 = time.perf_counter()
    robot = load_robot(_robot_arg(args.arm) or args.arm)
    logs = [read_log(p, topic=args.topic) for p in args.log]
    held = [read_log(p, topic=args.topic) for p in args.validate or ()]
    if args.frame is not None and args.fit != "payload":
        raise FtsmcError("--frame names the payload's frame: give it with --fit payload")
    frame = (args.frame or robot.end_effector) if args.fit == "payload" else None
    ident = identify(robot, logs, cutoff=args.cutoff, velocity_threshold=args.velocity_threshold, payload_frame=frame)
    validation = [ident.validate(g) for g in held]
    out = write_outputs(ident, args.out, validation)
    el = time.perf_counter() - t0
    print(
        f"identified {robot.name} from {len(logs)} log(s) in {el:.1f} s (cutoff {ident.cutoff:.3g} Hz): wrote "
        f"{out / 'arm.toml'}, {out / 'report.md'}, {out / 'fit.png'}, {out / 'identified.json'}"
    )
    w = max(5, *(len(n) for n in ident.joint_names))
    print(
        f"{'joint':<{w}}  {'armature [kg·m²]':>22}  {'damping [N·m·s/rad]':>22}  {'friction [N·m]':>22}  residual [N·m]"
    )
    for j, name in enumerate(ident.joint_names):
        cells = [
            f"{ident.estimate[k][j]:.5g} ± {ident.interval[k][j]:.2g}" for k in ("armature", "damping", "friction")
        ]
        print(f"{name:<{w}}  " + "  ".join(f"{c:>22}" for c in cells) + f"  {ident.residual_rms[j]:.3g}")
    if ident.payload is not None:
        pl = ident.payload
        com = ", ".join(f"{c:.4g} ± {h:.2g}" for c, h in zip(pl.com, pl.com_interval))
        print(f"payload at {pl.frame}: {pl.mass:.5g} ± {pl.mass_interval:.2g} kg, centre ({com}) m")
    for val in validation:
        rel = ", ".join(f"{100 * r:.2f} %" for r in val["relative"])
        print(f"held-out {val['log']['name']}: RMS torque error per joint {rel} of the torque's RMS")
    for msg in ident.notes:
        print(f"ftsmc: note: {msg}", file=sys.stderr)
    for msg in ident.warnings:
        print(f"ftsmc: warning: {msg}", file=sys.stderr)
    return 0
