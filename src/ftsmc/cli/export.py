"""``ftsmc export``: a law as a C library — its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

import sys
from typing import Any

from ..errors import FtsmcError
from ._common import _params_flags, _plugin_flag, _positive_float, _robot_arg


def add(sub: Any) -> None:
    """``ftsmc export``'s flags."""
    from ..robots import robot_names

    px = sub.add_parser(
        "export",
        help="a law and its gains as a C library that runs without Python (header, shared library, "
        "CMake package, C example, manifest)",
    )
    px.add_argument("--controller", required=True, type=str.lower, help="the law's kind (a --plugin's included)")
    px.add_argument(
        "--arm",
        default=None,
        help=f"the nominal model: {', '.join(robot_names())}, a URDF path or an arm file ARM.toml (default: the arm "
        "a --params-file's tune was made on, else two_link)",
    )
    px.add_argument("--out", required=True, help="the export folder (an earlier export there is replaced)")
    _params_flags(px)
    _plugin_flag(px)
    px.add_argument(
        "--target",
        default="host",
        help="the CPU the law's code is compiled for: host (this machine's, default), x86-64, x86-64-v2, "
        "x86-64-v3 or x86-64-v4; the manifest names it",
    )
    px.add_argument(
        "--period",
        type=_positive_float("--period"),
        default=1e-3,
        metavar="SECONDS",
        help="the control period the library runs at (default 1e-3; the first step's torque-rate limit)",
    )
    px.add_argument(
        "--rate-limit",
        type=float,
        default=0.0,
        metavar="NM_PER_S",
        help="the safety layer's torque-rate limit per joint [N·m/s] (default 0: none; libfranka's is 1000)",
    )


def _tuned_arm(params_file: str, given: str | None, flag: str) -> str:
    """The arm gains of ``params_file`` are for: the one its tune was made on (``[tuned_for] arm``) where ``given``
    is ``None`` (said), else ``given``, refused where it is another model than the tune's (``arm_model``)."""
    from ..compare import arm_identity
    from ..tomlfiles import load_tuned_for

    made = load_tuned_for(params_file) or {}
    if given is None:
        if "arm" not in made:
            return "two_link"
        print(f"ftsmc: note: {flag} {made['arm']} (the arm {params_file} was tuned on)", file=sys.stderr)
        return str(made["arm"])
    given = _robot_arg(given) or given
    if "arm_model" in made and arm_identity(given) != made["arm_model"]:
        raise FtsmcError(
            f"{params_file} holds gains tuned on {made.get('arm', 'another arm')} (model {made['arm_model']}); {flag} "
            f"{given} is another model (its rotor inertia, masses or joints differ): pass {flag} {made.get('arm')} or "
            "tune on this arm"
        )
    return given


def run(args) -> int:
    import time

    from ..export import export

    t0 = time.perf_counter()
    params = dict(args.param or [])
    arm = _tuned_arm(args.params_file, args.arm, "--arm") if args.params_file else (args.arm or "two_link")
    manifest = export(
        args.controller,
        args.out,
        arm=arm,
        params=params,
        params_file=args.params_file,
        plugins=args.plugin,
        target=args.target,
        period=args.period,
        rate_limit=args.rate_limit,
    )
    chk = manifest["checks"]["against_controller_step"]
    tgt = manifest["target"]
    if chk is None:
        print(f"exported {manifest['law']['label']} on {manifest['arm']['name']} to {args.out} (target "
              f"{tgt['triple']}, {tgt['cpu']})")  # fmt: skip
        print(f"ftsmc: warning: {manifest['checks']['skipped']}", file=sys.stderr)
        return 0
    print(
        f"exported {manifest['law']['label']} on {manifest['arm']['name']} ({manifest['arm']['nv']} joints) to "
        f"{args.out} in {time.perf_counter() - t0:.1f} s: lib/libftsmc_law.so, include/ftsmc_law.h, model.txt, "
        f"example/, manifest.json"
    )
    print(
        f"target {tgt['triple']} ({tgt['cpu']}); checked against Controller.step on {chk['states']} random "
        f"states: largest relative difference {chk['max_rel_diff']:.2g}"
    )
    return 0
