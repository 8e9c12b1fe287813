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
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_text
from ..errors import FtsmcError, ParameterError, UnknownNameError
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


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>{viewer_js}</script>
<script>
(function () {{
  function bytes(b64) {{
    var s = atob(b64), a = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) a[i] = s.charCodeAt(i);
    return a;
  }}
  var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  window.viewer = viewer;
  var scene = {commands};
  var anim = {animation};
  for (var i = 0; i < scene.length; i++) viewer.handle_command_bytearray(bytes(scene[i]));
  var api = {{ready: false, duration: {duration}, fps: {fps}, meshes: 0, title: {title_js},
             seek: function (t) {{ viewer.animator.pause(); viewer.animator.seek(t); viewer.set_dirty(); }}}};
  window.ftsmc = api;
  function countMeshes() {{
    var n = 0;
    viewer.scene.traverse(function (o) {{ if (o.isMesh) n++; }});
    return n;
  }}
  function start() {{
    api.meshes = countMeshes();
    if (anim) viewer.handle_command_bytearray(bytes(anim));
    var m = /[#&]t=([0-9.eE+-]+)/.exec(window.location.hash);
    if (m) api.seek(parseFloat(m[1]));
    api.ready = true;
  }}
  // geometry is parsed synchronously by handle_command; wait one frame so it is on the GPU too
  requestAnimationFrame(function () {{ requestAnimationFrame(start); }});
  window.addEventListener("hashchange", function () {{
    var m = /[#&]t=([0-9.eE+-]+)/.exec(window.location.hash);
    if (m) api.seek(parseFloat(m[1]));
  }});
}})();
</script>
</body>
</html>
"""


def _frames(result, fps: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(result.t)
    n = max(2, int(np.floor((t[-1] - t[0]) * fps)) + 1)
    tf = t[0] + np.arange(n) / fps
    tf = tf[tf <= t[-1] + 1e-12]
    q = np.stack([np.interp(tf, t, result.q[:, j]) for j in range(result.q.shape[1])], axis=1)
    return tf, q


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
            raise FtsmcError(f"{os.fspath(robot)} has no joint {exc.name!r}, which the run locked; the run's joints "
                             f"are {result.meta.get('joint_names')} (give --lock-joint / lock_joints for this "
                             "description)") from None
    nv = result.q.shape[1]
    if robot.nv != nv:
        raise FtsmcError(f"robot {robot.name!r} has {robot.nv} joints but the run has {nv}")
    names = result.meta.get("joint_names")
    if isinstance(names, list) and names != robot.joint_names:
        raise FtsmcError(f"robot {robot.name!r} has joints {robot.joint_names} but the run's are {names}")
    return robot


def _camera(viewer, robot: Robot) -> None:
    """Frame the arm: a view from the side (−y), a little above, at ~2.2 × the arm's reach."""
    import pinocchio as pin

    m, d = robot.model, robot.data
    pin.framesForwardKinematics(m, d, pin.neutral(m))
    reach = max([np.linalg.norm(f.translation) for f in d.oMf] + [0.5])
    # three.js frame of meshcat's rotated camera: x right, y up, z towards the viewer (world −y)
    viewer["/Cameras/default/rotated/<object>"].set_property("position", [0.45 * reach, 0.65 * reach, 1.5 * reach])


def build_scene(result, robot: Robot | None = None, fps: float = 30.0):
    """``(window, duration)``: the scene of a recording, with the animation, in a RecordingWindow."""
    import meshcat
    from meshcat.animation import Animation
    from pinocchio.visualize import MeshcatVisualizer

    if not (isinstance(fps, (int, float)) and 1 <= fps <= 240):
        raise ParameterError("fps", "lie in [1, 240] frames per second", fps)
    robot = robot_of(result, robot)
    window = RecordingWindow()
    viewer = meshcat.Visualizer(window=window)
    geom, _ = robot.visuals()
    viz = MeshcatVisualizer(robot.model, geom, geom)
    viz.initViewer(viewer=viewer, open=False, loadModel=False)
    viz.loadViewerModel(rootNodeName="ftsmc")
    tf, qf = _frames(result, fps)
    viz.display(robot.configuration(qf[0]))
    _camera(viewer, robot)
    anim = Animation(default_framerate=fps)
    for i, q in enumerate(qf):
        with anim.at_frame(viewer, i) as frame:
            viz.viewer = frame
            viz.display(robot.configuration(q))
    viz.viewer = viewer
    viewer.set_animation(anim, play=True, repetitions=1)
    return window, float(tf[-1] - tf[0])


def recording_html(result, robot: Robot | None = None, fps: float = 30.0, title: str = "ftsmc replay") -> str:
    """A self-contained HTML page that plays ``result`` (meshes inlined, no network)."""
    window, duration = build_scene(result, robot, fps)
    cmds = [base64.b64encode(c).decode("ascii") for c in window.commands()]
    anim = json.dumps(base64.b64encode(window.animation).decode("ascii")) if window.animation else "null"
    return _PAGE.format(title=title.replace("<", "&lt;"), viewer_js=_viewer_js(), commands=json.dumps(cmds),
                        animation=anim, duration=json.dumps(duration), fps=json.dumps(float(fps)),
                        title_js=json.dumps(title))


def record(result, path: str | os.PathLike, robot: Robot | None = None, fps: float = 30.0,
           title: str = "ftsmc replay") -> Path:
    """Write :func:`recording_html` to ``path`` atomically. Needs no server and opens no port."""
    from ..results import Result

    if not isinstance(result, Result):
        result = Result.load(result)
    return atomic_write_text(path, recording_html(result, robot, fps, title))


class Replay:
    """A recording for notebooks: displays inline (an iframe holding the self-contained page)."""

    def __init__(self, result, robot: Robot | None = None, fps: float = 30.0, height: int = 420) -> None:
        self.html = recording_html(result, robot, fps)
        self.height = int(height)

    def _repr_html_(self) -> str:
        import html as _html

        return (f'<iframe srcdoc="{_html.escape(self.html, quote=True)}" style="width: 100%; '
                f'height: {self.height}px; border: none"></iframe>')

    def save(self, path: str | os.PathLike) -> Path:
        return atomic_write_text(path, self.html)


# ----------------------------------------------------------------------------- live viewer
class LiveServer:
    """meshcat's server in a child process bound to 127.0.0.1 only (web and command ports).

    Stopped by :meth:`close`, at interpreter exit, on SIGTERM / Ctrl-C (via the caller's
    handlers), and by itself when its parent process disappears.
    """

    def __init__(self, timeout: float = 20.0) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "ftsmc.viz._loopback_server", str(os.getpid())],
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, start_new_session=True,
                                     text=True)
        atexit.register(self.close)
        self.zmq_url = self.web_url = None
        deadline = time.monotonic() + timeout
        try:
            while time.monotonic() < deadline and (self.zmq_url is None or self.web_url is None):
                line = self.proc.stdout.readline()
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


def replay_live(result, robot: Robot | None = None, fps: float = 30.0, server: LiveServer | None = None):
    """Show ``result`` in a live meshcat viewer on loopback; returns ``(server, viewer)``.

    The animation is sent once; open ``server.web_url`` in a browser to watch it.
    """
    import meshcat
    import umsgpack

    from ..results import Result

    if not isinstance(result, Result):
        result = Result.load(result)
    window, duration = build_scene(result, robot, fps)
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


__all__ = ["LiveServer", "RecordingWindow", "Replay", "build_scene", "record", "recording_html", "replay_live",
           "robot_of"]
