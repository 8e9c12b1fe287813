"""``ftsmc replay``: a run in meshcat, live or as HTML, video or stills:
its flags (:func:`add`) and what it does (:func:`run`)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..errors import FtsmcError
from ._common import _floats, _positive_float, _progress, _robot_flags


def add(sub: Any) -> None:
    """``ftsmc replay``'s flags."""
    pr = sub.add_parser(
        "replay",
        help="replay runs in meshcat: a self-contained HTML file, a video or a still "
        "(rendered headless by Chromium), or a live viewer",
    )
    pr.add_argument(
        "run",
        nargs="+",
        help="run.npz file(s) written by ftsmc simulate / ftsmc paper; several runs of "
        "one arm are drawn together (the first opaque, the others translucent)",
    )
    g = pr.add_mutually_exclusive_group(required=True)
    g.add_argument("--html", metavar="OUT.html", help="write a self-contained recording (no server, no port)")
    g.add_argument("--video", metavar="OUT.mp4", help="render a video (.mp4, .webm or .gif) headless; needs chromium")
    g.add_argument("--still", metavar="OUT.png", help="render one picture at --at SECONDS headless; needs chromium")
    g.add_argument("--live", action="store_true", help="serve a live viewer on 127.0.0.1 until Ctrl-C")
    pr.add_argument("--fps", type=_positive_float("--fps"), default=30.0, help="frames per second (default 30)")
    pr.add_argument(
        "--ghost-reference",
        action="store_true",
        help="also draw the first run's reference q_d(t) as a ghost arm (translucent, in the legend)",
    )
    pr.add_argument(
        "--at", type=float, default=0.0, metavar="SECONDS", help="with --still: the instant shown (default 0)"
    )
    pr.add_argument("--size", default="800x600", metavar="WxH", help="video / still size in pixels (default 800x600)")
    pr.add_argument(
        "--speed",
        type=_positive_float("--speed"),
        default=1.0,
        help="with --video: run seconds per video second (default 1)",
    )
    pr.add_argument("--camera", default="iso", help="view: iso (default), front, side, top, back; framed on the motion")
    pr.add_argument(
        "--camera-position", default=None, metavar="X,Y,Z", help="explicit camera position [m] (world frame)"
    )
    pr.add_argument(
        "--camera-target",
        default=None,
        metavar="X,Y,Z",
        help="with --camera-position: the point looked at [m] (default: the centre of the motion)",
    )
    pr.add_argument(
        "--label",
        action="append",
        default=None,
        metavar="NAME",
        help="legend name of each run, in order (default: its controller)",
    )
    pr.add_argument("--antialias", action="store_true", help="with --video / --still: smoother edges, ~3x slower")
    pr.add_argument(
        "--span",
        type=_floats("--span"),
        metavar="START,END",
        help="replay this part of the run only [s] (a recording holds at most 18,000 frames; a --still "
        "of a longer run records the second around --at by itself)",
    )
    pr.add_argument(
        "--render-timeout",
        type=_positive_float("--render-timeout"),
        default=60.0,
        metavar="SECONDS",
        help="with --video / --still: how long to wait for the page and each frame (default 60)",
    )
    pr.add_argument("--no-progress", action="store_true", help="no progress bar")
    pr.add_argument(
        "--exit-after",
        type=_positive_float("--exit-after"),
        default=None,
        metavar="SECONDS",
        help="with --live: stop after this many seconds",
    )
    pr.add_argument(
        "--robot",
        default=None,
        metavar="NAME_OR_PATH",
        help="the robot description to draw (default: the one the run names; use this when "
        "it moved); its joints must match the run's",
    )
    _robot_flags(pr, ee=False)


def _xyz(flag: str, text: str) -> list[float]:
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 3 or not all(math.isfinite(x) for x in v):
        raise FtsmcError(f"{flag} must be three numbers X,Y,Z [m]; got {text!r}")
    return v


def run(args) -> int:
    from ..results import Result
    from ..viz import meshcat as mc

    results = [Result.load(p) for p in args.run]
    if args.span is not None and len(args.span) != 2:
        raise FtsmcError(f"--span must be START,END [s]; got {len(args.span)} number(s)")
    span = mc.run_span(results, None if args.span is None else tuple(args.span))  # checked before any work
    span_arg = None if args.span is None else span
    if args.still:  # the names and the instant checked before any mesh is loaded
        mc.check_still(args.still, args.at, *span)
        span_arg = span_arg or mc.still_span(results, args.at, args.fps)
    if args.video:
        mc.check_video(args.video)
    robot = mc.robot_of(
        results[0],
        args.robot,
        package_dirs=args.package_dir or (),
        lock_joints=dict(args.lock_joint) if args.lock_joint else None,
    )
    camera: Any = args.camera
    if args.camera_position:
        camera = {"position": _xyz("--camera-position", args.camera_position)}
        if args.camera_target:
            camera["target"] = _xyz("--camera-target", args.camera_target)
    elif args.camera_target:
        raise FtsmcError("--camera-target needs --camera-position")
    if args.label is not None and len(args.label) != len(results):
        raise FtsmcError(f"--label given {len(args.label)} time(s) for {len(results)} run(s): give one per run")
    if (args.video or args.still) is None and (args.size != "800x600" or args.speed != 1.0 or args.antialias):
        raise FtsmcError("--size, --speed and --antialias apply to --video and --still")
    if args.live and len(results) > 1:
        raise FtsmcError("--live shows one run; for several, write --html or --video")
    if args.ghost_reference:
        if args.live:
            raise FtsmcError("--ghost-reference applies to --html, --video and --still")
        results, args.label = mc.with_reference(results, args.label)
    runs = results if len(results) > 1 else results[0]
    if args.html:
        path = mc.record(
            runs,
            args.html,
            robot=robot,
            fps=args.fps,
            camera=camera,
            labels=args.label,
            title=f"ftsmc replay of {', '.join(Path(p).name for p in args.run)}",
            span=span_arg,
        )
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
        return 0
    if args.video or args.still:
        import time

        from ..viz.render import frame_times

        try:
            w, h = (int(x) for x in args.size.lower().split("x"))
        except ValueError:
            raise FtsmcError(f"--size must be WIDTHxHEIGHT in pixels, e.g. 800x600; got {args.size!r}") from None
        t0 = time.perf_counter()
        rp = mc.Replay(runs, robot=robot, fps=args.fps, camera=camera, labels=args.label, span=span_arg)
        if args.video:
            path = rp.to_video(
                args.video,
                size=(w, h),
                fps=args.fps,
                speed=args.speed,
                progress=_progress(args),
                antialias=args.antialias,
                timeout=args.render_timeout,
            )
            n = len(frame_times(rp.t0, rp.duration, args.fps, args.speed))
            print(
                f"wrote {path} ({n} frames at {args.fps:g} fps, {w}x{h}, {path.stat().st_size / 1e6:.1f} MB) "
                f"in {time.perf_counter() - t0:.1f} s"
            )
        else:
            path = rp.still(args.still, at=args.at, size=(w, h), antialias=args.antialias, timeout=args.render_timeout)
            print(f"wrote {path} (t = {args.at:g} s, {w}x{h}) in {time.perf_counter() - t0:.1f} s")
        return 0
    import time

    server, _ = mc.replay_live(runs, robot=robot, fps=args.fps, span=span_arg)
    try:
        print(f"meshcat viewer (loopback only): {server.web_url}", flush=True)
        print("Ctrl-C to stop", flush=True)
        t_end = None if args.exit_after is None else time.monotonic() + args.exit_after
        while t_end is None or time.monotonic() < t_end:
            time.sleep(0.1)
    finally:
        server.close()
    return 0
