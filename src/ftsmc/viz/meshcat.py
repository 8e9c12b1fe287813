"""meshcat replays of runs: self-contained HTML recordings (no server, no port) and a live
viewer bound to loopback only.

Recording: Pinocchio's ``MeshcatVisualizer`` draws into a :class:`RecordingWindow`, an
in-process stand-in for meshcat's server that keeps the scene tree the server would keep.
Each frame of a ``meshcat.animation.Animation`` is filled by routing ``display(q)`` into it.
The page applies the commands in order (objects, properties, transforms) and the animation
last, so the clip starts at t = 0 with the meshes in place; a URL fragment ``#t=SECONDS``
seeks to that instant and pauses. ``window.ftsmc`` exposes ``ready``, ``duration`` and
``seek(t)`` for tests and embedding pages.
"""

from __future__ import annotations

import atexit
import base64
import html as _html
import json
import os
import re
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_text
from ..errors import FtsmcError, MissingMeshWarning, ParameterError, UnknownNameError
from ..robots import Robot, load_robot, robot_from_source


class RecordingWindow:
    """Stands in for meshcat's ``ViewerWindow``: keeps each command as the server would, no sockets."""

    def __init__(self) -> None:
        self.objects: dict[str, bytes] = {}
        self.properties: dict[str, list[bytes]] = {}
        self.transforms: dict[str, bytes] = {}
        self.order: list[str] = []
        self.animation: bytes | None = None
        self.zmq_url = None
        self.web_url = None

    def send(self, command: Any) -> None:
        import umsgpack

        data = command.lower()
        kind, path = data["type"], data["path"]
        packed = umsgpack.packb(data)
        if path not in self.order:
            self.order.append(path)
        if kind == "set_object":
            self.objects[path] = packed
            self.properties[path] = []
        elif kind == "set_transform":
            self.transforms[path] = packed
        elif kind == "set_property":
            self.properties.setdefault(path, []).append(packed)
        elif kind == "set_animation":
            self.animation = packed
        elif kind == "delete":
            for store in (self.objects, self.transforms, self.properties):
                for k in [k for k in store if k == path or k.startswith(path + "/")]:
                    del store[k]

    def commands(self) -> list[bytes]:
        """Scene commands in drawing order (the animation is kept apart)."""
        out: list[bytes] = []
        for path in self.order:
            if path in self.objects:
                out.append(self.objects[path])
        for path in self.order:
            out.extend(self.properties.get(path, []))
        for path in self.order:
            if path in self.transforms:
                out.append(self.transforms[path])
        return out

    # meshcat's ViewerWindow API that the Visualizer may call
    def connect_zmq(self) -> None:  # pragma: no cover - nothing to connect
        pass

    def close(self) -> None:  # pragma: no cover
        pass


def _viewer_js() -> str:
    import meshcat

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    return path.read_text(encoding="utf-8")


def _page() -> str:
    """The player page (``player.html`` beside this module, package data): a ``str.format`` template,
    its literal braces doubled."""
    global _PAGE
    if _PAGE is None:
        _PAGE = Path(__file__).with_name("player.html").read_text(encoding="utf-8")
    return _PAGE


_PAGE: str | None = None


def robot_of(result, robot: Robot | str | os.PathLike | None = None, package_dirs=(), lock_joints=None) -> Robot:
    """The robot to draw ``result`` with: ``robot`` (a Robot, or a name / URDF path loaded with the
    run's locked joints unless ``lock_joints`` is given), else the one the run names. Its joints
    must be the run's (count and, where the run recorded them, names)."""
    source = (result.meta.get("plant") or {}).get("source") if isinstance(result.meta.get("plant"), dict) else None
    if robot is None:
        if source is None:
            raise FtsmcError("this result does not say which robot produced it; pass robot=")
        if package_dirs and isinstance(source, dict):
            source = dict(source, package_dirs=list(source.get("package_dirs", [])) + [str(d) for d in package_dirs])
        robot = robot_from_source(source)
    elif not isinstance(robot, Robot):
        locks = lock_joints
        if locks is None and isinstance(source, dict) and source.get("kind") == "urdf":
            locks = source.get("locked_joints") or None  # none recorded: the robot's own defaults
        try:
            robot = load_robot(robot, package_dirs=package_dirs, lock_joints=locks)
        except UnknownNameError as exc:
            if exc.kind != "joint" or lock_joints is not None:
                raise
            raise FtsmcError(
                f"{os.fspath(robot)} has no joint {exc.name!r}, which the run locked; the run's joints "  # type: ignore[arg-type]
                f"are {result.meta.get('joint_names')} (give --lock-joint / lock_joints for this "
                "description)"
            ) from None
    nv = result.q.shape[1]
    if robot.nv != nv:
        raise FtsmcError(f"robot {robot.name!r} has {robot.nv} joints but the run has {nv}")
    names = result.meta.get("joint_names")
    if isinstance(names, list) and names != robot.joint_names:
        raise FtsmcError(f"robot {robot.name!r} has joints {robot.joint_names} but the run's are {names}")
    return robot


#: named camera views: the direction from the centre of the swept volume to the camera (world, z up)
VIEWS = {
    "iso": (1.0, -1.0, 0.8),
    "front": (1.0, 0.0, 0.3),
    "side": (0.0, -1.0, 0.3),
    "top": (0.0, -0.05, 1.0),
    "back": (-1.0, 0.0, 0.3),
}
#: tints of the second, third, … runs of a comparison (RGB, drawn translucent)
TINTS = ((1.0, 0.5, 0.05), (0.1, 0.45, 1.0), (0.1, 0.7, 0.25), (0.85, 0.15, 0.7), (0.55, 0.35, 0.2))
_OPACITY = 0.35


def floor_height(robot: Robot, geom) -> float:
    """The height of the floor an arm stands on [m]: the lowest point of the visuals fixed to the
    world (a pedestal, a stand) where they reach below the arm's mount, else 0 (the mount)."""
    import itertools

    import pinocchio as pin

    gd = pin.GeometryData(geom)
    pin.updateGeometryPlacements(robot.model, robot.data, geom, gd, robot.configuration(robot.neutral()))
    low = 0.0
    for go, place in zip(geom.geometryObjects, gd.oMg):
        if go.parentJoint != 0:
            continue
        shape = go.geometry
        try:
            shape.computeLocalAABB()
            box = shape.aabb_local
            lo, hi = np.asarray(box.min_, float), np.asarray(box.max_, float)
        except (AttributeError, RuntimeError):
            continue
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            continue
        corners = np.array(list(itertools.product(*zip(lo, hi))))
        low = min(low, float((corners @ place.rotation.T + place.translation)[:, 2].min()))
    return low if low > -1e3 else 0.0


def swept_volume(robot: Robot, qs: np.ndarray, floor: float = 0.0) -> tuple[list[float], float]:
    """``(centre, radius)`` of a sphere holding every frame of ``robot`` over the configurations
    ``qs`` (joint angles, one row each; up to 120 of them sampled) and the floor beneath (at height
    ``floor`` [m]), with a margin for the links' thickness [m]."""
    import pinocchio as pin

    m, d = robot.model, robot.data
    rows = qs[np.unique(np.linspace(0, len(qs) - 1, min(len(qs), 120)).astype(int))]
    pts: list[Any] = []
    for q in rows:
        pin.framesForwardKinematics(m, d, robot.configuration(q))
        pts.extend(f.translation.copy() for f in d.oMf)
    p = np.array(pts)
    lo, hi = p.min(axis=0), p.max(axis=0)
    lo[2] = min(lo[2], floor)  # the floor in view
    reach = float(np.linalg.norm(hi - lo))
    margin = 0.06 + 0.05 * reach  # links have thickness; frames are their axes only
    centre = (lo + hi) / 2
    return centre.tolist(), 0.5 * reach + margin


def _view(camera: Any, centre: list[float], radius: float) -> dict[str, Any]:
    """The page's view: a named view, a direction ``(x, y, z)``, or ``{"position", "target"}``."""
    if camera is None:
        camera = "iso"
    if isinstance(camera, str):
        if camera not in VIEWS:
            raise ParameterError(
                "camera", "be one of " + ", ".join(VIEWS) + " or {'position': [x, y, z], 'target': [x, y, z]}", camera
            )
        return {"center": centre, "radius": radius, "direction": list(VIEWS[camera])}
    if isinstance(camera, dict):
        unknown = sorted(set(camera) - {"position", "target"})
        if unknown or "position" not in camera:
            raise ParameterError(
                "camera",
                "be {'position': [x, y, z], 'target': [x, y, z]} (target optional: the centre of the motion) [m]",
                camera,
            )
        out = {"center": centre, "radius": radius}
        for k in ("position", "target"):
            if k in camera:
                v = camera[k]
                try:
                    arr = np.asarray(v, dtype=float)
                except (TypeError, ValueError):
                    arr = np.array([])
                if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                    raise ParameterError(f"camera.{k}", "be three finite numbers [m]", v)
                out[k] = arr.tolist()
        if np.allclose(out["position"], out.get("target", centre)):  # type: ignore[arg-type]
            raise ParameterError("camera.position", "differ from the target", out["position"])
        return out
    raise ParameterError("camera", "be a view name (" + ", ".join(VIEWS) + ") or {'position', 'target'}", camera)


def _arm(result) -> tuple[str, str] | None:
    """(name, description file) of the arm a run was made with, if it says."""
    src = (result.meta.get("plant") or {}).get("source") if isinstance(result.meta.get("plant"), dict) else None
    if not isinstance(src, dict):
        return None
    return str(src.get("name", "")), str(src.get("urdf", src.get("kind", "")))


def _label(result) -> str:
    ctrl = result.meta.get("controller") if isinstance(result.meta.get("controller"), dict) else {}
    kind = str(ctrl.get("kind", "run"))
    scn = result.meta.get("scenario") if isinstance(result.meta.get("scenario"), dict) else {}
    adapt = (ctrl.get("params") or {}).get("adaptation") if isinstance(ctrl.get("params"), dict) else None
    name = str(scn.get("name") or "")
    head = kind + (f" ({adapt})" if adapt and adapt != "paper" else "")
    if name and (name == kind or name.startswith(f"{kind} ")):  # "anfnfsmc on ur5": the name says it all
        return name if head == kind else f"{head}: {name}"
    return head + (f": {name}" if name else "")


#: the most frames a recording, video or still's scene holds (10 minutes at 30 fps)
MAX_FRAMES = 18_000


def run_span(results: list, span: Any = None) -> tuple[float, float]:
    """``(start, end)`` [s] a recording of ``results`` animates: the runs' whole time, or ``span``,
    checked to be an interval within it."""
    t0 = min(float(r.t[0]) for r in results)
    t1 = max(float(r.t[-1]) for r in results)
    if span is None:
        return t0, t1
    ok = isinstance(span, (list, tuple)) and len(span) == 2
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in span)
    if not ok or not (t0 - 1e-9 <= span[0] < span[1] <= t1 + 1e-9):
        raise ParameterError("span", f"be (start, end) with {t0:g} <= start < end <= {t1:g} s (the run)", span)
    return float(span[0]), float(span[1])


def still_span(results: list, at: float, fps: float) -> tuple[float, float] | None:
    """The part of the runs a still at ``at`` [s] needs: all of them when their frames fit in
    :data:`MAX_FRAMES` (``None``), else the second around ``at``."""
    t0, t1 = run_span(results)
    if (t1 - t0) * fps <= MAX_FRAMES:
        return None
    a = min(max(t0, at - 0.5), max(t0, t1 - 1.0))
    return a, min(t1, a + 1.0)


def build_scene(
    result,
    robot: Robot | None = None,
    fps: float = 30.0,
    camera: Any = None,
    labels: list[str] | None = None,
    repetitions: int = 1,
    span: tuple[float, float] | None = None,
    path_line: bool = False,
):
    """``(window, duration, view, legend)``: the scene of a recording of one run, or of several
    runs of one arm drawn together (the first opaque, the others translucent and tinted),
    time-synchronised, with the animation, in a RecordingWindow. ``span = (start, end)`` [s]
    animates that part of the run only (:func:`run_span`); the view still frames the whole motion.
    ``path_line``: where the first run follows a Cartesian path, draw the path its reference puts the frame
    on as a line (:func:`desired_path`)."""
    import meshcat
    from meshcat.animation import Animation
    from pinocchio.visualize import MeshcatVisualizer

    if not (isinstance(fps, (int, float)) and not isinstance(fps, bool) and 1 <= fps <= 240):
        raise ParameterError("fps", "lie in [1, 240] frames per second", fps)
    results = list(result) if isinstance(result, (list, tuple)) else [result]
    if not results:
        raise ParameterError("result", "be a run or a non-empty list of runs", result)
    if labels is not None and len(labels) != len(results):
        raise ParameterError("labels", f"be {len(results)} names, one per run", labels)
    robot = robot_of(results[0], robot)
    for k, r in enumerate(results[1:], start=2):
        try:
            robot_of(r, robot)
        except FtsmcError as exc:
            raise FtsmcError(f"run {k} cannot share a scene with run 1: {exc}") from None
        a, b = (_arm(x) for x in (results[0], r))
        if a and b and a != b:
            raise FtsmcError(
                f"run {k} is of another arm ({b[0]}) than run 1 ({a[0]}): a comparison scene draws runs of one arm"
            )
    t0, t1 = run_span(results, span)
    frames = (t1 - t0) * fps
    if not frames <= MAX_FRAMES:  # sized before any work: a 20,000 s run at 30 fps is 600,000 frames
        part = "replay a part of it (span=(start, end); --span START,END on the command line)"
        raise ParameterError(
            "fps",
            f"give at most {MAX_FRAMES:,} frames over the {t1 - t0:.6g} s replayed (it would take "
            f"{frames:,.0f}): "
            + (
                f"lower it to {MAX_FRAMES / (t1 - t0):.3g} or less, or {part}"
                if MAX_FRAMES / (t1 - t0) >= 1
                else f"a recording holds at most {MAX_FRAMES:,} s at 1 frame per second: {part}"
            ),
            fps,
        )
    n = max(2, int(np.floor(frames)) + 1)
    tf = t0 + np.arange(n) / fps
    tf = tf[tf <= t1 + 1e-12]
    qfs = [np.stack([np.interp(tf, r.t, r.q[:, j]) for j in range(r.q.shape[1])], axis=1) for r in results]
    window = RecordingWindow()
    viewer = meshcat.Visualizer(window=window)
    geom, missing = robot.visuals()
    if missing:  # in Python and the notebooks as on the CLI (which prints it as its one warning line)
        message = f"{len(missing)} mesh(es) of {robot.name} not found, drawing the rest: " + "; ".join(missing[:3])
        warnings.warn(message + (" ..." if len(missing) > 3 else ""), MissingMeshWarning, stacklevel=4)
    vizs = []
    for k in range(len(results)):
        viz = MeshcatVisualizer(robot.model, None, geom)  # visuals only: the meshes once, not again as collisions
        viz.initViewer(viewer=viewer, open=False, loadModel=False)
        viz.loadViewerModel(rootNodeName="ftsmc" if k == 0 else f"ftsmc_run{k + 1}")
        viz.display(robot.configuration(qfs[k][0]))
        vizs.append(viz)
    if path_line:
        points = desired_path(results[0], robot)
        if points is not None:
            import meshcat.geometry as mg

            viewer["/ftsmc_desired_path"].set_object(
                mg.Line(
                    mg.PointsGeometry(points.T.astype(np.float32)), mg.LineBasicMaterial(color=0x2E8B57, linewidth=2)
                )
            )
    floor = floor_height(robot, geom)
    if floor < 0.0:  # an arm on a pedestal: the floor beneath the pedestal, not at the mount
        viewer["/Grid"].set_transform(meshcat.transformations.translation_matrix([0.0, 0.0, floor]))
    motion = np.concatenate(qfs) if span is None else np.concatenate([r.q for r in results])
    centre, radius = swept_volume(robot, motion, floor)
    view = _view(camera, centre, radius)
    anim = Animation(default_framerate=fps)
    for i in range(len(tf)):
        with anim.at_frame(viewer, i) as frame:
            for viz, qf in zip(vizs, qfs):
                viz.viewer = frame
                viz.display(robot.configuration(qf[i]))
    for viz in vizs:
        viz.viewer = viewer
    viewer.set_animation(anim, play=True, repetitions=repetitions)
    legend = []
    if len(results) > 1:
        names = labels or [_label(r) for r in results]
        legend = [
            {
                "label": str(nm),
                "color": [0.6, 0.6, 0.6] if k == 0 else list(TINTS[(k - 1) % len(TINTS)]),
                "opaque": k == 0,
            }
            for k, nm in enumerate(names)
        ]
    for k, viz in enumerate(vizs[1:], start=1):
        legend[k]["path"] = ["meshcat", viz.viewerRootNodeName] if legend else None
    return window, float(tf[-1] - tf[0]), view, legend


#: what a JSON value embedded in a ``<script>`` element must not contain literally: ``</script>``
#: (or ``<!--``) ends or breaks the element, ``&`` matters in XHTML, U+2028/2029 end a line in
#: older JavaScript; each becomes its JSON ``\\uXXXX`` escape, which decodes to the same string
_SCRIPT_UNSAFE = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026", "\u2028": "\\u2028", "\u2029": "\\u2029"}
_SCRIPT_UNSAFE_RE = re.compile("[<>&\u2028\u2029]")


def _script_json(value: Any) -> str:
    """``value`` as JSON safe to place inside a ``<script>`` element: labels and scenario names come
    from files a user may have been sent (untrusted), and ``json.dumps`` alone keeps ``</script>``."""
    return _SCRIPT_UNSAFE_RE.sub(lambda m: _SCRIPT_UNSAFE[m.group(0)], json.dumps(value))


def _legend_html(legend: list[dict[str, Any]]) -> str:
    if not legend:
        return ""
    rows = []
    for item in legend:
        r, g, b = (int(255 * c) for c in item["color"])
        style = f"background: rgb({r},{g},{b}); opacity: {1.0 if item['opaque'] else 0.6}"
        rows.append(
            f'<div><span style="{style}"></span>{_html.escape(item["label"])}'
            f"{'' if item['opaque'] else ' (translucent)'}</div>"
        )
    return '<div id="ftsmc-legend">' + "".join(rows) + "</div>"


def recording_html(
    result,
    robot: Robot | None = None,
    fps: float = 30.0,
    title: str = "ftsmc replay",
    camera: Any = None,
    labels: list[str] | None = None,
    span: tuple[float, float] | None = None,
    path_line: bool = False,
) -> str:
    """A self-contained HTML page that plays ``result`` (or several runs of one arm side by side;
    meshes inlined, no network), framed on the motion (``camera``: a view name of :data:`VIEWS`,
    default ``"iso"``, or ``{"position": [x, y, z], "target": [x, y, z]}`` in metres); ``span =
    (start, end)`` [s] plays that part of the run only."""
    window, duration, view, legend = build_scene(result, robot, fps, camera, labels, span=span, path_line=path_line)
    t_start = run_span(list(result) if isinstance(result, (list, tuple)) else [result], span)[0]
    import gzip
    import struct

    blob = b"".join(struct.pack("<I", len(c)) + c for c in window.commands())
    scene = _script_json(base64.b64encode(gzip.compress(blob, compresslevel=6, mtime=0)).decode("ascii"))
    anim = _script_json(base64.b64encode(window.animation).decode("ascii")) if window.animation else "null"
    return _page().format(
        title=_html.escape(title),
        viewer_js=_viewer_js(),
        scene=scene,
        animation=anim,
        duration=_script_json(duration),
        t0=_script_json(t_start),
        fps=_script_json(float(fps)),
        title_js=_script_json(title),
        view=_script_json(view),
        legend=_legend_html(legend),
        legend_js=_script_json(
            [
                {
                    "text": i["label"] + ("" if i["opaque"] else " (translucent)"),
                    "color": i["color"],
                    "opaque": i["opaque"],
                }
                for i in legend
            ]
        ),
        runs=_script_json(max(1, len(legend))),
        tints=_script_json(
            [{"path": i["path"], "color": i["color"], "opacity": _OPACITY} for i in legend if not i["opaque"]]
        ),
    )


def desired_path(result, robot: Robot, most: int = 4000) -> np.ndarray | None:
    """The positions [m] (world) the run's reference puts its frame at, at most ``most`` of them, where the run
    follows a Cartesian path (``reference.kind = "cartesian"``); else ``None``."""
    import pinocchio as pin

    from ..robots.model import frame_id

    if (result.meta.get("reference") or {}).get("kind") != "cartesian":
        return None
    frame = (result.meta.get("reference_plan") or {}).get("frame") or robot.end_effector
    if not robot.model.existFrame(frame):
        return None
    fid = frame_id(robot.model, frame)
    data = robot.model.createData()
    step = max(1, len(result.t) // most)
    out = []
    for q in result.qd[::step]:
        pin.framesForwardKinematics(robot.model, data, robot.configuration(q))
        out.append(data.oMf[fid].translation.copy())
    return np.array(out)


#: the legend's name of the reference drawn as a ghost arm (:func:`with_reference`)
REFERENCE_LABEL = "reference q_d"


def with_reference(results: list, labels: list[str] | None = None) -> tuple[list, list[str]]:
    """``(runs, labels)`` with the first run's reference ``q_d(t)`` added as one more run, drawn as a ghost
    arm (translucent and tinted, as the second and later runs of a comparison are), named
    :data:`REFERENCE_LABEL` in the legend: where the arm should be beside where it is."""
    import dataclasses

    if not results:
        raise ParameterError("result", "be a run or a non-empty list of runs", results)
    first = results[0]
    ghost = dataclasses.replace(first, q=np.array(first.qd, copy=True), dq=np.array(first.dqd, copy=True))
    names = list(labels) if labels is not None else [_label(r) for r in results]
    return [*results, ghost], [*names, REFERENCE_LABEL]


def _as_results(result) -> list:
    from ..results import Result

    items = list(result) if isinstance(result, (list, tuple)) else [result]
    return [r if isinstance(r, Result) else Result.load(r) for r in items]


def record(
    result,
    path: str | os.PathLike,
    robot: Robot | None = None,
    fps: float = 30.0,
    title: str = "ftsmc replay",
    camera: Any = None,
    labels: list[str] | None = None,
    span: tuple[float, float] | None = None,
    reference: bool = False,
) -> Path:
    """Write :func:`recording_html` to ``path`` atomically. Needs no server and opens no port.
    ``reference``: draw the first run's reference as a ghost arm (:func:`with_reference`), and a Cartesian path's
    desired line (:func:`desired_path`)."""
    results = _as_results(result)
    if reference:
        results, labels = with_reference(results, labels)
    html = recording_html(
        results if len(results) > 1 else results[0], robot, fps, title, camera, labels, span, path_line=reference
    )
    return atomic_write_text(path, html)


class Replay:
    """A recording of one run, or of several runs of one arm side by side: shown inline in a
    notebook (an iframe holding the self-contained page), saved as HTML, or rendered headless to
    a video (:meth:`to_video`) or a still (:meth:`still`) by Chromium.

    Args:
        result: a :class:`~ftsmc.results.Result` or a ``run.npz`` path, or a list of them (the
            first drawn opaque, the others translucent and tinted, with a legend).
        robot: the robot to draw (default: the one the run names).
        fps: frames per second of the recording's animation, in [1, 240].
        camera: a view name of :data:`VIEWS` (default ``"iso"``: the whole motion and the floor in
            view, centred) or ``{"position": [x, y, z], "target": [x, y, z]}`` [m, world frame].
        labels: the legend's names of the runs (default: each run's controller).
        span: ``(start, end)`` [s]: record that part of the runs only (a long run's frames are capped
            at :data:`MAX_FRAMES`); the view still frames the whole motion.
        reference: also draw the first run's reference ``q_d(t)`` as a ghost arm (:func:`with_reference`), and,
            for a Cartesian path, the path its reference puts the frame on as a line (:func:`desired_path`).
    """

    def __init__(
        self,
        result,
        robot: Robot | None = None,
        fps: float = 30.0,
        height: int = 420,
        camera: Any = None,
        labels: list[str] | None = None,
        span: tuple[float, float] | None = None,
        reference: bool = False,
    ) -> None:
        self.results = _as_results(result)
        if reference:
            self.results, labels = with_reference(self.results, labels)
        self.fps = fps
        self.html = recording_html(
            self.results if len(self.results) > 1 else self.results[0],
            robot,
            fps,
            camera=camera,
            labels=labels,
            span=span,
            path_line=reference,
        )
        self.height = int(height)
        self.t0, t1 = run_span(self.results, span)
        self.duration = t1 - self.t0

    def _repr_html_(self) -> str:
        return (
            f'<iframe srcdoc="{_html.escape(self.html, quote=True)}" style="width: 100%; '
            f'height: {self.height}px; border: none"></iframe>'
        )

    def save(self, path: str | os.PathLike) -> Path:
        return atomic_write_text(path, self.html)

    def to_video(
        self,
        path: str | os.PathLike,
        *,
        size: tuple[int, int] = (800, 600),
        fps: float | None = None,
        speed: float = 1.0,
        camera: Any = None,
        progress: bool = False,
        antialias: bool = False,
        timeout: float = 60.0,
    ) -> Path:
        """Render the recording to ``path`` (``.mp4``, ``.webm`` or ``.gif``) headless: frame ``k``
        shows run time ``t0 + k · speed / fps`` exactly (the timeline is seeked, not filmed);
        ``round(duration / speed · fps)`` frames. ``camera`` overrides the recording's view;
        ``antialias`` renders with multisampling (about 3x slower in software WebGL)."""
        from . import render

        fps = self.fps if fps is None else fps
        _check_rate("fps", fps, 1, 120, "frames per second")
        _check_rate("speed", speed, 0.01, 100, "× real time")
        check_video(path)
        view = self._camera(camera)
        times = render.frame_times(self.t0, self.duration, fps, speed)
        _check_rate("timeout", timeout, 1, 86400, "s")
        return render.encode(
            render.render_pngs(self.html, times, size, view, progress, antialias, timeout=timeout), path, fps
        )

    def still(
        self,
        path: str | os.PathLike,
        at: float = 0.0,
        *,
        size: tuple[int, int] = (800, 600),
        camera: Any = None,
        antialias: bool = False,
        timeout: float = 60.0,
    ) -> Path:
        """A PNG of the recording at run time ``at`` [s] (within the run), rendered headless."""
        from .._io import atomic_write_bytes
        from . import render

        check_still(path, at, self.t0, self.t0 + self.duration)
        render.check_size(size)
        _check_rate("timeout", timeout, 1, 86400, "s")
        frames = render.render_pngs(
            self.html, [float(at)], size, self._camera(camera), antialias=antialias, timeout=timeout
        )
        return atomic_write_bytes(path, next(iter(frames)))

    def _camera(self, camera: Any) -> dict[str, Any] | None:
        if camera is None:
            return None
        view = json.loads(self.html.split("view: ", 1)[1].split(",\n", 1)[0])
        return _view(camera, view["center"], view["radius"])


def check_still(path: str | os.PathLike, at: Any, t0: float, t1: float) -> None:
    """A still's file name (``.png``) and instant (within the run, ``[t0, t1]`` [s]), checked before
    anything is built."""
    if isinstance(at, bool) or not isinstance(at, (int, float)) or not (t0 - 1e-9 <= at <= t1 + 1e-9):
        raise ParameterError("at", f"lie in [{t0:g}, {t1:g}] s (the run)", at)
    if Path(path).suffix.lower() != ".png":
        raise ParameterError("still", "end in .png", str(path))


def check_video(path: str | os.PathLike) -> None:
    """A video's file name: one of the formats :mod:`ftsmc.viz.render` encodes."""
    from . import render

    if Path(path).suffix.lower() not in render.VIDEO_FORMATS:
        raise ParameterError("video", f"end in one of {', '.join(render.VIDEO_FORMATS)}", str(path))


def _check_rate(name: str, v: Any, lo: float, hi: float, unit: str) -> None:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo <= v <= hi):
        raise ParameterError(name, f"lie in [{lo:g}, {hi:g}] {unit}", v)


def still(result, path: str | os.PathLike, at: float = 0.0, **kw: Any) -> Path:
    """A PNG of ``result`` (a run, a ``run.npz`` path, or a list of runs of one arm) at time ``at``;
    of a long run, only the second around ``at`` is recorded (:func:`still_span`)."""
    opts = {k: kw.pop(k) for k in ("size", "antialias", "timeout") if k in kw}
    results = _as_results(result)
    check_still(path, at, *run_span(results))
    kw.setdefault("span", still_span(results, at, kw.get("fps", 30.0)))
    return Replay(results, **kw).still(path, at, **opts)


def video(result, path: str | os.PathLike, **kw: Any) -> Path:
    """A video of ``result`` (see :meth:`Replay.to_video`)."""
    opts = {k: kw.pop(k) for k in ("size", "speed", "progress", "antialias") if k in kw}
    fps = kw.pop("fps", 30.0)
    return Replay(result, fps=fps, **kw).to_video(path, fps=fps, **opts)


# ----------------------------------------------------------------------------- live viewer
class LiveServer:
    """meshcat's server in a child process bound to 127.0.0.1 only (web and command ports).

    Stopped by :meth:`close`, at interpreter exit, on SIGTERM / Ctrl-C (via the caller's
    handlers), and by itself when its parent process disappears.
    """

    def __init__(self, timeout: float = 20.0) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "ftsmc.viz._loopback_server", str(os.getpid())],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
            text=True,
        )
        atexit.register(self.close)
        self.zmq_url = self.web_url = None
        deadline = time.monotonic() + timeout
        try:
            while time.monotonic() < deadline and (self.zmq_url is None or self.web_url is None):
                line = self.proc.stdout.readline()  # type: ignore[union-attr]
                if not line:
                    break
                if line.startswith("zmq_url="):
                    self.zmq_url = line.strip().split("=", 1)[1]
                elif line.startswith("web_url="):
                    self.web_url = line.strip().split("=", 1)[1]
        except BaseException:
            self.close()
            raise
        if self.zmq_url is None or self.web_url is None:
            self.close()
            raise FtsmcError("the meshcat server did not start")

    def close(self) -> None:
        p = getattr(self, "proc", None)
        if p is None or p.poll() is not None:
            return
        try:
            os.killpg(p.pid, signal.SIGTERM)
            p.wait(timeout=5)
        except (ProcessLookupError, PermissionError):
            pass
        except subprocess.TimeoutExpired:  # pragma: no cover
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        finally:
            if p.stdout:
                p.stdout.close()

    def __enter__(self) -> "LiveServer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def replay_live(
    result,
    robot: Robot | None = None,
    fps: float = 30.0,
    server: LiveServer | None = None,
    span: tuple[float, float] | None = None,
):
    """Show ``result`` in a live meshcat viewer on loopback; returns ``(server, viewer)``
    (``span = (start, end)`` [s]: that part of the run only).

    The animation is sent once; open ``server.web_url`` in a browser to watch it.
    """
    import meshcat
    import umsgpack

    from ..results import Result

    if not isinstance(result, Result):
        result = Result.load(result)
    # looped: a browser that connects, or loads the meshes, after the motion began still sees all of it
    window, _, view, _ = build_scene(result, robot, fps, repetitions=1_000_000, span=span)
    # the page's orbit controls look at the world origin: put the camera on the view's direction
    d = np.asarray(view["direction"], float) / np.linalg.norm(view["direction"])
    dist = 1.08 * view["radius"] / np.sin(np.radians(37.5)) + float(np.linalg.norm(view["center"]))
    x, y, z = (dist * d).tolist()
    # three.js frame of meshcat's rotated camera: x right, y up (world z), z towards the viewer (world -y)
    meshcat.Visualizer(window=window)["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])
    server = server or LiveServer()
    try:
        viewer = meshcat.Visualizer(zmq_url=server.zmq_url)
        sock = viewer.window.zmq_socket
        for packed in window.commands() + ([window.animation] if window.animation else []):
            data = umsgpack.unpackb(packed)
            sock.send_multipart([data["type"].encode(), data["path"].encode(), packed])
            sock.recv()
    except BaseException:
        server.close()
        raise
    return server, viewer


__all__ = [
    "LiveServer",
    "RecordingWindow",
    "Replay",
    "TINTS",
    "VIEWS",
    "build_scene",
    "record",
    "recording_html",
    "replay_live",
    "robot_of",
    "still",
    "check_still",
    "check_video",
    "floor_height",
    "run_span",
    "still_span",
    "swept_volume",
    "video",
    "with_reference",
    "REFERENCE_LABEL",
]
