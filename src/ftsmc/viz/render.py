"""Stills and videos of recordings, rendered headless by Chromium (software WebGL).

A recording (:mod:`ftsmc.viz.meshcat`) is opened in a headless Chromium driven over the DevTools
protocol on a pipe (``--remote-debugging-pipe``: no port is opened). Each frame is taken at an
exact instant by seeking the recording's timeline (``window.ftsmc.seek(t)``) and waiting for the
render, never by wall-clock capture; frames are encoded by the ffmpeg binary that the
``imageio-ffmpeg`` wheel ships. Chromium is the only browser needed, and only here. Its whole
process group is killed when rendering ends, fails or is interrupted, and it dies with this
process (``PR_SET_PDEATHSIG``).
"""

from __future__ import annotations

import base64
import ctypes
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, Iterator, Sequence

from .._io import atomic_path, remove_stale
from ..errors import BrowserError, FtsmcError, ParameterError

#: what ``--video`` can write, by file extension
VIDEO_FORMATS = (".mp4", ".webm", ".gif")

_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
    "--hide-scrollbars",
    "--mute-audio",
    "--disable-extensions",
    "--remote-debugging-pipe",
]


def find_chromium() -> str:
    """The Chromium (or Chrome) executable: ``$FTSMC_CHROMIUM``, else the first of ``chromium``,
    ``chromium-browser``, ``google-chrome`` on PATH."""
    env = os.environ.get("FTSMC_CHROMIUM")
    if env:
        if not (os.path.isfile(env) and os.access(env, os.X_OK)):
            raise BrowserError(f"FTSMC_CHROMIUM={env!r} is not an executable file")
        return env
    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    raise BrowserError(
        "rendering a video or a still needs Chromium, and none is on PATH: install it "
        "(Debian/Ubuntu: apt-get install chromium) or set FTSMC_CHROMIUM to its executable"
    )


def _die_with_parent() -> None:  # runs in the child between fork and exec
    # the DevTools pipe on fds 3 and 4 (dup2 leaves them inheritable; Python's own fds are not,
    # so nothing else reaches Chromium), and death with this process
    a, b = (os.dup(fd) for fd in _die_with_parent.fds)  # type: ignore[attr-defined]  # off 3 and 4 first
    os.dup2(a, 3)
    os.dup2(b, 4)
    os.set_inheritable(3, True)
    os.set_inheritable(4, True)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


#: Chromium puts its singleton socket at ``$TMPDIR/org.chromium.Chromium.XXXXXX/SingletonSocket``; a Unix
#: socket's path holds at most 107 bytes, so a longer ``$TMPDIR`` makes Chromium abort at start
SOCKET_PATH_MAX = 107
_SOCKET_TAIL = len("/org.chromium.Chromium.XXXXXX/SingletonSocket")


def scratch_root() -> str:
    """The folder Chromium's own scratch goes in: the temporary folder (``$TMPDIR``), or ``/tmp`` where
    that one's path is too long for Chromium's socket under it (:data:`SOCKET_PATH_MAX`)."""
    for root in (tempfile.gettempdir(), "/tmp"):
        if len(os.fsencode(root)) + _SOCKET_TAIL <= SOCKET_PATH_MAX and os.access(root, os.W_OK | os.X_OK):
            return root
    raise BrowserError(
        f"the temporary folder {tempfile.gettempdir()} is {len(os.fsencode(tempfile.gettempdir()))} bytes long "
        f"and /tmp is not writable: Chromium's socket under it would exceed a Unix socket's "
        f"{SOCKET_PATH_MAX} bytes; set TMPDIR to a folder of at most {SOCKET_PATH_MAX - _SOCKET_TAIL} bytes"
    )


def remove_profile(profile: Path) -> None:
    """Remove a Chromium profile folder and the scratch folder Chromium made for it in ``$TMPDIR``
    (``org.chromium.Chromium.*``, holding the profile's singleton socket, which its ``SingletonSocket``
    link names): Chromium removes that folder only when it exits on its own, never when it is killed."""
    try:
        scratch = Path(os.readlink(profile / "SingletonSocket")).parent
    except OSError:
        scratch = None
    if scratch is not None and scratch.name.startswith("org.chromium.Chromium."):
        shutil.rmtree(scratch, ignore_errors=True)
    shutil.rmtree(profile, ignore_errors=True)


class Chromium:
    """One headless Chromium page, spoken to over the DevTools pipe. Use as a context manager."""

    def __init__(self, size: tuple[int, int] = (800, 600), timeout: float = 60.0) -> None:
        self.page_errors: list[str] = []
        exe = find_chromium()
        self.timeout = timeout
        remove_stale(Path(tempfile.gettempdir()), "ftsmc-chromium-", remove_profile)  # what a killed render left
        env = {**os.environ, "TMPDIR": scratch_root()}  # a $TMPDIR too long for its socket aborts it
        self.profile = tempfile.mkdtemp(prefix=f"ftsmc-chromium-{os.getpid()}-")
        cmd_r, cmd_w = os.pipe()  # we write commands, chromium reads fd 3
        res_r, res_w = os.pipe()  # chromium writes fd 4, we read
        _die_with_parent.fds = (cmd_r, res_w)  # type: ignore[attr-defined]
        self.proc = None
        try:
            self.proc = subprocess.Popen(
                [exe, *_FLAGS, f"--window-size={size[0]},{size[1]}", f"--user-data-dir={self.profile}", "about:blank"],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                close_fds=False,
                preexec_fn=_die_with_parent,
                start_new_session=True,
                env=env,
            )  # fds 3, 4 set up there
        finally:
            os.close(cmd_r)
            os.close(res_w)
        self._w = os.fdopen(cmd_w, "wb", buffering=0)
        self._r = os.fdopen(res_r, "rb", buffering=0)
        self._buf = b""
        self._id = 0
        self.session = None
        try:
            targets = self.call("Target.getTargets")["targetInfos"]
            page = next(t for t in targets if t.get("type") == "page")
            self.session = self.call("Target.attachToTarget", targetId=page["targetId"], flatten=True)["sessionId"]
            self.call("Page.enable")
            self.call("Runtime.enable")  # the page's own exceptions (Runtime.exceptionThrown) are kept
            self.call(
                "Emulation.setDeviceMetricsOverride",
                width=int(size[0]),
                height=int(size[1]),
                deviceScaleFactor=1,
                mobile=False,
            )
        except BaseException:
            self.close()
            raise

    # -- protocol --------------------------------------------------------------
    def _read_message(self, deadline: float) -> dict[str, Any]:
        import select

        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError(f"Chromium did not answer within {self.timeout:g} s")
            ready, _, _ = select.select([self._r], [], [], min(left, 1.0))
            if ready:
                chunk = os.read(self._r.fileno(), 1 << 20)
                if not chunk:
                    raise BrowserError(
                        "Chromium exited while rendering"
                        + (f" (exit code {self.proc.poll()})" if self.proc.poll() is not None else "")  # type: ignore[union-attr]
                    )
                self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params}
        if self.session is not None and not method.startswith("Target."):
            msg["sessionId"] = self.session
        try:
            self._w.write(json.dumps(msg).encode() + b"\0")
        except BrokenPipeError:  # Chromium died: its pipe's, not ftsmc's stdout (which main takes as "| head")
            code = self.proc.poll() if self.proc is not None else None
            raise BrowserError(
                "Chromium exited while rendering (its DevTools pipe closed"
                + (f", exit code {code}" if code is not None else "")
                + ")"
            ) from None
        deadline = time.monotonic() + self.timeout
        while True:
            reply = self._read_message(deadline)
            if reply.get("method") == "Runtime.exceptionThrown":
                d = reply.get("params", {}).get("exceptionDetails", {})
                self.page_errors.append(
                    str((d.get("exception") or {}).get("description") or d.get("text")).splitlines()[0]
                )
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise BrowserError(f"Chromium refused {method}: {reply['error'].get('message', reply['error'])}")
                return reply.get("result", {})

    def eval(self, expr: str) -> Any:
        r = self.call("Runtime.evaluate", expression=expr, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            detail = r["exceptionDetails"]
            raise BrowserError(
                f"the page failed: {detail.get('exception', {}).get('description') or detail.get('text')}"
            )
        return r["result"].get("value")

    def open(self, url: str, ready: str, timeout: float | None = None) -> None:
        """Navigate to ``url`` and wait until the JavaScript expression ``ready`` is true."""
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + (timeout or self.timeout)
        while not self.eval(ready):
            if time.monotonic() > deadline:
                raise BrowserError(
                    f"the page did not become ready within {timeout or self.timeout:g} s"
                    + (
                        f"; the page raised: {self.page_errors[0]}"
                        if self.page_errors
                        else " (raise it with --render-timeout)"
                    )
                )
            time.sleep(0.05)

    def screenshot(self) -> bytes:
        """A PNG of the page as it is now."""
        return base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])

    # -- life ------------------------------------------------------------------
    def close(self) -> None:
        for fh in (getattr(self, "_w", None), getattr(self, "_r", None)):
            if fh is not None:
                try:
                    fh.close()
                except OSError:
                    pass
        if self.proc is not None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:  # pragma: no cover
                pass
        remove_profile(Path(self.profile))

    def __enter__(self) -> "Chromium":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


# ----------------------------------------------------------------------------- options
def check_size(size: Any) -> tuple[int, int]:
    """``(width, height)`` in pixels, each in [64, 3840] and even (video encoders need it)."""
    try:
        w, h = (int(x) for x in size)
        ok = all(float(x) == int(x) for x in size)
    except (TypeError, ValueError):
        raise ParameterError("size", "be (width, height) in pixels", size) from None
    if not ok or not (64 <= w <= 3840 and 64 <= h <= 3840) or w % 2 or h % 2:
        raise ParameterError("size", "be (width, height), even numbers of pixels in [64, 3840]", tuple(size))
    return w, h


def frame_times(t0: float, duration: float, fps: float, speed: float) -> list[float]:
    """The run times of a video's frames: ``round(duration / speed · fps)`` frames (at least one),
    frame ``k`` showing ``t0 + k · speed / fps``."""
    n = max(1, int(round(duration / speed * fps)))
    return [t0 + k * speed / fps for k in range(n)]


# ----------------------------------------------------------------------------- rendering
_READY = "window.ftsmc && window.ftsmc.ready === true"


def _open_page(url: str, size: tuple[int, int], camera: dict[str, Any] | None, timeout: float) -> Chromium:
    """A Chromium showing the recording page ``url``, its controls hidden, at ``camera``'s view."""
    browser = Chromium(size, timeout=timeout)
    try:
        browser.open(url, _READY)
        browser.eval("document.querySelectorAll('.dg').forEach(function (e) { e.style.display = 'none'; })")
        if camera is not None:
            browser.eval(f"window.ftsmc.setView({json.dumps(camera)})")
    except BaseException:
        browser.close()
        raise
    return browser


def _ready_browser(url: str, size: tuple[int, int], camera: dict[str, Any] | None, timeout: float) -> Chromium:
    """:func:`_open_page`, started once more if Chromium dies before the page is up: Debian's Chromium exits at
    start-up now and then (about 1 start in 5 seen on a loaded machine), for a still and a video alike. A second
    death, or any other failure, is the caller's, and says it was tried again."""
    try:
        return _open_page(url, size, camera, timeout)
    except BrowserError as exc:
        if "exited while rendering" not in str(exc):
            raise
    try:
        return _open_page(url, size, camera, timeout)
    except BrowserError as exc:
        raise BrowserError(f"{exc} (twice: it was tried again)") from None


def render_pngs(
    html: str,
    times: Sequence[float],
    size: tuple[int, int],
    camera: dict[str, Any] | None = None,
    progress: Any = False,
    antialias: bool = False,
    browsers: int | None = None,
    timeout: float = 60.0,
) -> Iterator[bytes]:
    """PNG frames of the recording page ``html`` at the run times ``times``, in order, each
    rendered at its instant and read back from the canvas. ``browsers`` Chromium processes share
    the frames (default 1: software WebGL already uses every core); ``antialias`` renders with
    multisampling (about 3x slower); ``timeout`` bounds each wait on the browser [s]."""
    import queue
    import threading

    size = check_size(size)
    times = [float(t) for t in times]
    if browsers is None:
        browsers = 1  # SwiftShader already spreads one frame over the cores: a second browser gains little
    remove_stale(Path(tempfile.gettempdir()), "ftsmc-render-")
    with tempfile.TemporaryDirectory(prefix=f"ftsmc-render-{os.getpid()}-") as d:
        page = Path(d) / "recording.html"
        page.write_text(html, encoding="utf-8")
        url = page.as_uri() + ("" if antialias else "#render")
        done: "queue.Queue[tuple[int, bytes | BaseException]]" = queue.Queue()
        stop = threading.Event()

        def work(k: int) -> None:
            try:
                with _ready_browser(url, size, camera, timeout) as browser:
                    for i in range(k, len(times), browsers):
                        if stop.is_set():
                            return
                        url_png = browser.eval(f"window.ftsmc.frame({times[i]!r}, 'image/png')")
                        done.put((i, base64.b64decode(url_png.split(",", 1)[1])))
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                done.put((-1, exc))

        threads = [
            threading.Thread(target=work, args=(k,), daemon=True, name=f"ftsmc-render-{k}") for k in range(browsers)
        ]
        bar = None
        if progress and len(times) > 1:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(times), unit="frame", desc="ftsmc render")
        try:
            for th in threads:
                th.start()
            waiting: dict[int, bytes] = {}
            for i in range(len(times)):
                while i not in waiting:
                    j, got = done.get()
                    if isinstance(got, BaseException):
                        raise got
                    waiting[j] = got
                if bar is not None:
                    bar.update(1)
                yield waiting.pop(i)
        finally:
            stop.set()
            for th in threads:
                th.join(timeout=30)
            if bar is not None:
                bar.close()


def ffmpeg_exe() -> str:
    try:
        import imageio_ffmpeg
    except ImportError:  # pragma: no cover - a dependency
        raise FtsmcError("writing a video needs the imageio-ffmpeg package: pip install imageio-ffmpeg") from None
    return imageio_ffmpeg.get_ffmpeg_exe()


def _encoder_args(suffix: str) -> list[str]:
    if suffix == ".mp4":
        return [
            "-c:v",
            "libx264",
            "-pix_fmt",
            "yuv420p",
            "-preset",
            "veryfast",
            "-crf",
            "20",
            "-movflags",
            "+faststart",
            "-f",
            "mp4",
        ]
    if suffix == ".webm":
        return [
            "-c:v",
            "libvpx-vp9",
            "-pix_fmt",
            "yuv420p",
            "-b:v",
            "0",
            "-crf",
            "32",
            "-deadline",
            "realtime",
            "-cpu-used",
            "8",
            "-f",
            "webm",
        ]
    return [
        "-filter_complex",
        "[0:v]split[a][b];[a]palettegen=stats_mode=diff[p];[b][p]paletteuse",
        "-loop",
        "0",
        "-f",
        "gif",
    ]


def encode(pngs: Iterator[bytes], path: str | os.PathLike, fps: float) -> Path:
    """Encode PNG frames into the video ``path`` (its extension picks the format), atomically."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_FORMATS:
        raise ParameterError("video", f"end in one of {', '.join(VIDEO_FORMATS)}", str(path))
    exe = ffmpeg_exe()
    with atomic_path(path) as tmp:
        proc = subprocess.Popen(
            [
                exe,
                "-hide_banner",
                "-loglevel",
                "error",
                "-y",
                "-f",
                "image2pipe",
                "-framerate",
                repr(float(fps)),
                "-c:v",
                "png",
                "-i",
                "-",
                *_encoder_args(suffix),
                str(tmp),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            start_new_session=True,
        )
        try:
            broken = False
            try:
                for png in pngs:
                    proc.stdin.write(png)  # type: ignore[union-attr]
                proc.stdin.close()  # type: ignore[union-attr]
            except BrokenPipeError:  # ffmpeg stopped reading: its exit code and its message say why
                broken = True
            err = proc.stderr.read().decode(errors="replace")  # type: ignore[union-attr]
            if proc.wait() != 0 or broken:  # its message names the user's file, not the temporary one beside it
                err = err.replace(str(tmp), str(path)).replace(tmp.name, path.name)
                why = err.strip() or f"exit code {proc.returncode}" + (", before it read every frame" if broken else "")
                raise FtsmcError(f"ffmpeg could not write {path}: {why}")
        except BaseException:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            raise
        finally:
            for fh in (proc.stdin, proc.stderr):
                try:
                    fh.close()  # type: ignore[union-attr]
                except (OSError, ValueError):
                    pass
    return path


__all__ = [
    "BrowserError",
    "Chromium",
    "VIDEO_FORMATS",
    "check_size",
    "encode",
    "find_chromium",
    "frame_times",
    "render_pngs",
]
