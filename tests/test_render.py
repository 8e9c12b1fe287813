"""Headless stills and videos of recordings: frames at exact instants, framing, comparison
scenes, and no Chromium left behind."""

import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from browser import Browser, chromium_path

import ftsmc
from ftsmc import FtsmcError, ParameterError
from ftsmc.viz import meshcat as mc
from ftsmc.viz import render

needs_browser = pytest.mark.skipif(
    chromium_path() is None and not os.environ.get("CI"),
    reason="chromium not installed (CI installs it and never skips)",
)
ENV = {**os.environ, "MPLBACKEND": "Agg"}


def _ours(*owners: int) -> list[int]:
    """Chromium processes started by this test process (or by ``owners``, processes it started):
    ftsmc names each profile folder ``ftsmc-chromium-<pid of the ftsmc process>-…``, so renders that
    other work runs on the machine at the same time are not counted."""
    pids = (os.getpid(), *owners)
    pattern = re.compile(r"user-data-dir=\S*ftsmc-chromium-(\d+)-")
    out = []
    for name in os.listdir("/proc"):
        if not name.isdigit() or int(name) == os.getpid():
            continue
        try:
            with open(f"/proc/{name}/cmdline", "rb") as fh:
                cmd = fh.read().replace(b"\0", b" ").decode(errors="replace")
            with open(f"/proc/{name}/stat") as fh:
                state = fh.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        m = pattern.search(cmd)
        if m and int(m.group(1)) in pids and state != "Z":
            out.append(int(name))
    return out


def _gone(timeout=10.0, *owners: int) -> bool:
    deadline = time.monotonic() + timeout
    while _ours(*owners):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


def _interrupted(cmd: list[str], env: dict[str, str]) -> tuple[int, str, int]:
    """Start the render ``cmd``, wait for its Chromium, send it SIGINT a second later: ``(exit code, stderr,
    pid)``."""
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not _ours(p.pid) and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        if p.poll() is not None:  # it ended before its Chromium was seen: its own words say why
            raise AssertionError(f"the render ended (exit code {p.returncode}) first: {p.communicate()[1]}")
        assert _ours(p.pid), "chromium never started"
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    return p.returncode, err, p.pid


def _png(data: bytes) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=float)


def _frames(path):
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3).astype(float) for f in gen]
    return meta, frames


@pytest.fixture(scope="module")
def runs(plant, nominal):
    ref = ftsmc.PaperExponential()
    a = ftsmc.simulate(plant, ftsmc.ANFNFSMC(nominal), ref, [2.0, 0.5], T=2.0, dt=1e-3, disturbance="paper")
    b = ftsmc.simulate(
        plant, ftsmc.make_controller("controller3", nominal), ref, [2.0, 0.5], T=2.0, dt=1e-3, disturbance="paper"
    )
    return a, b


@needs_browser
def test_video_frames_are_the_runs_instants(runs, tmp_path):
    rp = mc.Replay(runs[0])
    path = rp.to_video(tmp_path / "run.mp4", size=(320, 240), fps=15)
    meta, frames = _frames(path)
    assert len(frames) == round(rp.duration * 15) == 30 and meta["fps"] == pytest.approx(15)
    assert np.abs(frames[0] - frames[-1]).mean() > 1.0  # the arm moved
    # the first and last frames are the recording at those instants (up to the video's compression)
    first = _png(next(render.render_pngs(rp.html, [0.0], (320, 240))))
    last = _png(next(render.render_pngs(rp.html, [29 / 15], (320, 240))))
    assert np.abs(frames[0] - first).mean() < 4.0 and np.abs(frames[-1] - last).mean() < 4.0
    moved = np.abs(first - last).max(axis=2) > 40  # where the arm is at one instant and not the other
    assert moved.mean() > 0.002

    def err(a, b):
        return np.abs(a - b)[moved].mean()

    assert err(frames[0], first) < err(frames[0], last) / 3 and err(frames[-1], last) < err(frames[-1], first) / 3
    # speed 2: half the frames, the last one the run at 2 * 14 / 15 s
    _, fast = _frames(rp.to_video(tmp_path / "fast.gif", size=(160, 120), fps=15, speed=2.0))
    assert len(fast) == 15
    assert oct(os.stat(path).st_mode & 0o777) == oct(0o666 & ~_umask())
    assert _gone()


def _umask():
    m = os.umask(0)
    os.umask(m)
    return m


@needs_browser
def test_still_shows_the_pose_of_the_recording_seeked_there(runs, tmp_path):
    rp = mc.Replay(runs[0])
    still = _png(rp.still(tmp_path / "s.png", at=1.0, size=(900, 600)).read_bytes())
    other = _png(rp.still(tmp_path / "o.png", at=0.2, size=(900, 600)).read_bytes())
    page = tmp_path / "rec.html"
    rp.save(page)
    with Browser(page.as_uri() + "#render&t=1.0") as b:  # the same page a user opens, seeked to t = 1 s
        b.call("Emulation.setDeviceMetricsOverride", width=900, height=600, deviceScaleFactor=1, mobile=False)
        b.wait_for("window.ftsmc && window.ftsmc.ready === true")
        b.eval("document.querySelectorAll('.dg').forEach(function (e) { e.style.display = 'none'; })")
        time.sleep(1.0)
        shot = _png(b.screenshot())
    assert shot.shape == still.shape == (600, 900, 3)
    same, moved = np.abs(shot - still).mean(), np.abs(shot - other).mean()
    assert same < 1.0 and moved > 5 * same, (same, moved)


@needs_browser
def test_default_framing_holds_the_whole_motion_and_the_floor():
    s = ftsmc.Scenario(
        robot="panda",
        q0=[0.2, -0.5, 0.1, -2.0, 0.1, 1.6, 0.7],
        T=1.5,
        dt=2e-3,
        reference={
            "kind": "sinusoid",
            "amplitude": [0.3] * 7,
            "frequency": [0.4] * 7,
            "offset": [0.0, -0.3, 0.0, -1.8, 0.0, 1.6, 0.8],
        },
        disturbance={"kind": "none"},
    )
    rp = mc.Replay(s.run())
    # every mesh's bounding box, at several instants, projected by the page's camera: inside the picture
    js = """(function (t) { window.ftsmc.seek(t); viewer.render(); var out = [], cam = viewer.camera;
      viewer.scene.updateMatrixWorld(true);
      viewer.scene.traverse(function (o) {
        if (!o.isMesh || !o.visible || o.geometry.type === "PlaneGeometry") return;
        if (!o.geometry.boundingBox) o.geometry.computeBoundingBox();
        var b = o.geometry.boundingBox.clone().applyMatrix4(o.matrixWorld);
        [b.min, b.max].forEach(function (p) { var q = p.clone().project(cam); out.push([q.x, q.y]); });
      });
      var floor = viewer.camera.position.clone().set(0, 0, 0).project(cam);  // the base, on the floor
      return {corners: out, base: [floor.x, floor.y]}; })"""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        page = Path(d) / "p.html"
        page.write_text(rp.html)
        with render.Chromium((800, 600)) as b:
            b.open(page.as_uri() + "#render", render._READY)
            for t in (0.0, 0.75, 1.5):
                got = b.eval(f"{js}({t})")
                xy = np.array(got["corners"])
                assert len(xy) > 20 and np.abs(xy).max() <= 1.0, (t, np.abs(xy).max(axis=0))
                assert abs(got["base"][0]) < 1 and abs(got["base"][1]) < 1
            # centred: the motion's extent is balanced about the middle of the picture
            assert abs(xy[:, 0].min() + xy[:, 0].max()) < 0.5
    assert _gone()


@needs_browser
def test_comparison_scene_holds_one_robot_per_run_and_refuses_another_arm(runs, tmp_path):
    one = tmp_path / "one.html"
    two = tmp_path / "two.html"
    mc.record(runs[0], one)
    mc.record(list(runs), two, labels=["ANFNFSMC", "Controller 3"])
    html = two.read_text()
    assert "ANFNFSMC" in html and "Controller 3 (translucent)" in html
    counts = []
    for p in (one, two):
        with Browser(p.as_uri()) as b:
            b.wait_for("window.ftsmc && window.ftsmc.ready === true")
            counts.append(b.eval("window.ftsmc.meshes"))
            if p == two:  # the second arm is tinted and translucent, the first untouched
                alpha = b.eval("""(function () { var a = [];
                    viewer.scene.traverse(function (o) {
                      if (o.isMesh && o.material.transparent) a.push(o.material.opacity); });
                    return a; })()""")
    assert counts[1] == 2 * counts[0] and len(alpha) == counts[0] and set(alpha) == {0.35}
    ur5 = ftsmc.Scenario(
        robot="ur5",
        q0=[0.1] * 6,
        reference={"kind": "constant", "value": [0.0] * 6},
        T=0.05,
        dt=1e-3,
        disturbance={"kind": "none"},
    ).run()
    with pytest.raises(
        FtsmcError, match="run 2 cannot share a scene with run 1: robot 'two_link' has 2 joints but the run has 6"
    ):
        mc.record([runs[0], ur5], tmp_path / "x.html")
    with pytest.raises(ParameterError, match=r"labels must be 2 names, one per run"):
        mc.record(list(runs), tmp_path / "x.html", labels=["a"])


def test_bad_render_options_are_refused(runs, tmp_path):
    rp = mc.Replay(runs[0])
    with pytest.raises(
        ParameterError,
        match=r"size must be \(width, height\), even numbers of pixels in "
        r"\[64, 3840\]; got \(801, 600\)",
    ):
        rp.still(tmp_path / "s.png", size=(801, 600))
    with pytest.raises(ParameterError, match=r"at must lie in \[0, 2\] s \(the run\); got 5"):
        rp.still(tmp_path / "s.png", at=5)
    with pytest.raises(ParameterError, match=r"video must end in one of .mp4, .webm, .gif; got .*x.avi"):
        rp.to_video(tmp_path / "x.avi")
    with pytest.raises(ParameterError, match=r"camera must be one of iso, front, side, top, back"):
        mc.Replay(runs[0], camera="below")
    with pytest.raises(ParameterError, match=r"camera.position must be three finite numbers \[m\]"):
        mc.Replay(runs[0], camera={"position": [1, 2]})
    assert not list(tmp_path.iterdir())


def test_missing_chromium_is_one_clear_line(runs, tmp_path):
    path = tmp_path / "run.npz"
    runs[0].save(path)
    env = {**ENV, "PATH": "/nonexistent"}
    env.pop("FTSMC_CHROMIUM", None)
    p = subprocess.run(
        [sys.executable, "-m", "ftsmc.cli", "replay", str(path), "--still", str(tmp_path / "s.png")],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        "ftsmc: error: rendering a video or a still needs Chromium, and none is on PATH: install it (Debian/Ubuntu: "
        "apt-get install chromium) or set FTSMC_CHROMIUM to its executable"
    ]
    assert not (tmp_path / "s.png").exists()


@needs_browser
def test_no_chromium_left_after_an_error_or_sigint(runs, tmp_path, monkeypatch):
    def broken(self, url, ready, timeout=None):
        raise render.BrowserError("the page broke")

    monkeypatch.setattr(render.Chromium, "open", broken)
    with pytest.raises(render.BrowserError, match="the page broke"):
        mc.Replay(runs[0]).to_video(tmp_path / "x.mp4", size=(160, 120))
    assert _gone() and not list(tmp_path.glob("*.mp4")) and not list(tmp_path.glob(".*"))
    monkeypatch.undo()
    path = tmp_path / "run.npz"
    runs[0].save(path)
    cmd = [sys.executable, "-m", "ftsmc.cli", "replay", str(path), "--video", str(tmp_path / "v.mp4")]
    code, err, pid = _interrupted([*cmd, "--fps", "60", "--antialias", "--no-progress"], ENV)
    assert code == 130, err
    assert _gone(10.0, pid), _ours(pid)
    assert not (tmp_path / "v.mp4").exists() and not list(tmp_path.glob(".v.mp4*"))


@needs_browser
def test_a_render_leaves_nothing_in_the_temporary_folder(runs, tmp_path, request):
    """Chromium's own scratch (``org.chromium.Chromium.*``, its singleton socket) goes inside the
    profile ftsmc removes, finished or interrupted; before, every render left a folder in ``$TMPDIR``.
    (A short ``$TMPDIR``: the socket's path must fit a Unix socket address.)"""
    path = tmp_path / "run.npz"
    runs[0].save(path)
    scratch = Path(tempfile.mkdtemp(prefix="ft-"))
    request.addfinalizer(lambda: shutil.rmtree(scratch, ignore_errors=True))
    env = {**ENV, "TMPDIR": str(scratch)}
    cmd = [sys.executable, "-m", "ftsmc.cli", "replay", str(path), "--no-progress"]
    done = subprocess.run(
        [*cmd, "--still", str(tmp_path / "s.png"), "--at", "1.0"], env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "s.png").stat().st_size > 0
    assert sorted(p.name for p in scratch.iterdir()) == []
    code, err, pid = _interrupted([*cmd, "--video", str(tmp_path / "v.mp4")], env)
    assert code == 130, err
    assert _gone(10.0, pid)
    assert sorted(p.name for p in scratch.iterdir()) == []
    # a $TMPDIR too long for Chromium's socket under it made Chromium abort ("exited while rendering (exit
    # code -6)"), leaving its folder there: its scratch goes to /tmp instead
    long = tmp_path / ("x" * (render.SOCKET_PATH_MAX - len(str(tmp_path))))
    long.mkdir()
    done = subprocess.run(
        [*cmd, "--still", str(tmp_path / "l.png")], env={**ENV, "TMPDIR": str(long)}, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in long.iterdir()) == []


@needs_browser
def test_a_part_of_a_run_recorded_alone_shows_the_same_instant(runs, tmp_path):
    """A span's recording seeks run time: its still at t equals the whole run's (same camera)."""
    cam = {"position": [1.5, -2.5, 1.5], "target": [0.0, 0.0, 0.3]}
    whole = _png(mc.Replay(runs[0], camera=cam).still(tmp_path / "w.png", at=1.3, size=(320, 240)).read_bytes())
    part = mc.Replay(runs[0], camera=cam, span=(1.0, 1.6))
    assert (part.t0, part.duration) == (1.0, pytest.approx(0.6))
    cut = _png(part.still(tmp_path / "p.png", at=1.3, size=(320, 240)).read_bytes())
    other = _png(mc.Replay(runs[0], camera=cam).still(tmp_path / "o.png", at=0.4, size=(320, 240)).read_bytes())
    assert np.abs(whole.astype(int) - cut.astype(int)).max() <= 2  # the same pose
    assert np.abs(whole.astype(int) - other.astype(int)).max() > 50  # another instant looks different
    with pytest.raises(ftsmc.ParameterError, match=r"span must be \(start, end\) with 0 <= start < end <= 2 s"):
        mc.Replay(runs[0], span=(1.0, 3.0))


@needs_browser
def test_a_chromium_that_dies_at_its_first_start_is_started_again_for_a_video_and_a_still(runs, tmp_path):
    """Debian's Chromium exits at start-up now and then; a still was started once more, a video failed ("Chromium
    exited while rendering"): both now start it again, once."""
    count = tmp_path / "starts"
    flaky = tmp_path / "chromium"
    flaky.write_text(
        f'#!/bin/sh\necho started >> {count}\n[ "$(wc -l < {count})" -eq 1 ] && exit 3\nexec {chromium_path()} "$@"\n'
    )
    flaky.chmod(0o755)
    path = runs[0].save(tmp_path / "run.npz")
    env = {**ENV, "FTSMC_CHROMIUM": str(flaky)}
    cmd = [sys.executable, "-m", "ftsmc.cli", "replay", str(path), "--no-progress", "--size", "160x120"]
    done = subprocess.run([*cmd, "--video", str(tmp_path / "v.mp4")], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert count.read_text().count("started") == 2
    meta, frames = _frames(tmp_path / "v.mp4")
    assert len(frames) == 60
    count.unlink()
    done = subprocess.run([*cmd, "--still", str(tmp_path / "s.png")], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert count.read_text().count("started") == 2 and (tmp_path / "s.png").stat().st_size > 0
