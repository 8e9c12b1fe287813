import os
import re
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from browser import Browser, chromium_path

import ftsmc
from ftsmc.viz import meshcat as mc
from ftsmc.viz.plots import plot_result


@pytest.fixture(scope="module")
def run(plant, nominal):
    return ftsmc.simulate(
        plant, ftsmc.ANFNFSMC(nominal), ftsmc.PaperExponential(), [2.0, 0.5], T=2.0, dt=1e-3, disturbance="paper"
    )


def test_plot_result_writes_png(run, tmp_path):
    p = plot_result(run, tmp_path / "run.png")
    assert p.stat().st_size > 20_000


def test_recording_is_self_contained_and_opens_no_port(run, tmp_path, monkeypatch):
    opened = []
    real_bind = socket.socket.bind

    def spy(self, addr):
        opened.append(addr)
        return real_bind(self, addr)

    monkeypatch.setattr(socket.socket, "bind", spy)
    path = mc.record(run, tmp_path / "rec.html")
    assert opened == []
    html = path.read_text()
    assert "MeshCat.Viewer" in html and "window.ftsmc" in html
    # no network: nothing is fetched from elsewhere
    assert not re.search(r"""(src|href)=["']https?://""", html)
    assert "fetch(" not in html.rsplit("<script>", 1)[1]  # the page's own script (the last one)
    assert [p.name for p in tmp_path.iterdir()] == ["rec.html"]


def test_recording_of_ur5_has_meshes(tmp_path):
    nominal = ftsmc.load_robot("ur5")
    ref = ftsmc.Quintic(start=nominal.neutral(), goal=[0.5, -1.0, 1.0, -0.5, 0.5, 0.2], duration=1.0)
    r = ftsmc.simulate(nominal, ftsmc.ComputedTorque(nominal), ref, nominal.neutral(), T=1.0, dt=2e-3)
    window, duration, view, legend = mc.build_scene(r, fps=10)
    assert duration == pytest.approx(1.0)
    assert len(window.objects) >= 7 and window.animation is not None and legend == [] and view["radius"] > 0.3


def test_replay_object_embeds_inline(run):
    rep = mc.Replay(run, fps=10)
    h = rep._repr_html_()
    assert h.startswith("<iframe srcdoc=") and "MeshCat" in h


def _ports_of(pid):
    out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if f"pid={pid}," in line]


def test_live_server_binds_loopback_only_and_cleans_up(run):
    server = mc.LiveServer()
    try:
        mc.replay_live(run, fps=10, server=server)
        lines = _ports_of(server.proc.pid)
        assert len(lines) >= 2, lines
        for line in lines:
            local = line.split()[3]
            assert local.startswith("127.0.0.1:"), line
    finally:
        server.close()
    assert server.proc.poll() is not None
    assert _ports_of(server.proc.pid) == []


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_live_cli_cleans_up_on_signal(tmp_path, run, sig):
    import signal

    path = run.save(tmp_path / "run.npz")
    p = subprocess.Popen(
        [sys.executable, "-m", "ftsmc.cli", "replay", str(path), "--live"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = ""
        deadline = time.monotonic() + 60
        while "loopback only" not in line:
            line = p.stdout.readline()
            assert line or p.poll() is None, p.stderr.read()
            assert time.monotonic() < deadline
        children = subprocess.run(
            ["pgrep", "-f", f"ftsmc.viz._loopback_server {p.pid}"], capture_output=True, text=True
        ).stdout.split()
        assert children
        p.send_signal(getattr(signal, sig))
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    time.sleep(0.5)
    for c in children:
        assert not os.path.exists(f"/proc/{c}") or open(f"/proc/{c}/stat").read().split()[2] == "Z"


needs_browser = pytest.mark.skipif(
    chromium_path() is None and not os.environ.get("CI"),
    reason="chromium not installed (CI installs it and never skips)",
)


@needs_browser
def test_recording_plays_in_a_real_browser(run, tmp_path):
    path = mc.record(run, tmp_path / "rec.html", fps=30)
    tip = """(function () { var m = []; viewer.scene.traverse(function (o) { if (o.isMesh) m.push(o); });
             var o = m[m.length - 1]; o.updateMatrixWorld(true);
             return Array.from(o.matrixWorld.elements).slice(12, 15); })()"""
    with Browser(path.as_uri()) as b:
        b.wait_for("window.ftsmc && window.ftsmc.ready === true")
        assert b.eval("window.ftsmc.meshes") >= 4
        assert b.eval("window.ftsmc.duration") == pytest.approx(2.0, abs=0.05)
        b.eval("window.ftsmc.seek(0.0)")
        time.sleep(0.3)
        p0 = np.array(b.eval(tip))
        s0 = b.screenshot()
        b.eval("window.ftsmc.seek(1.5)")
        time.sleep(0.3)
        p1 = np.array(b.eval(tip))
        s1 = b.screenshot()
    assert np.linalg.norm(p1 - p0) > 0.1, (p0, p1)
    assert s0[:8] == b"\x89PNG\r\n\x1a\n" and s0 != s1
    (tmp_path / "t0.png").write_bytes(s0)


@needs_browser
def test_url_fragment_seeks_and_pauses(run, tmp_path):
    path = mc.record(run, tmp_path / "rec.html", fps=30)
    with Browser(path.as_uri() + "#t=1.0") as b:
        b.wait_for("window.ftsmc && window.ftsmc.ready === true")
        t1 = b.eval("viewer.animator.actions[0].time")
        time.sleep(0.5)
        t2 = b.eval("viewer.animator.actions[0].time")
    assert t1 == pytest.approx(1.0, abs=1e-6) and t2 == t1


def test_recordings_are_compressed(tmp_path):
    s = ftsmc.Scenario(
        robot="panda",
        q0=[0.1, -0.4, 0.1, -2.0, 0.1, 1.7, 0.7],
        T=3.0,
        dt=2e-3,
        reference={"kind": "constant", "value": [0.1, -0.4, 0.1, -2.0, 0.1, 1.7, 0.7]},
        disturbance={"kind": "none"},
    )
    path = mc.record(s.run(), tmp_path / "panda.html")
    size = path.stat().st_size
    geom, _ = ftsmc.load_robot("panda").visuals()
    raw = sum(os.path.getsize(g.meshPath) for g in geom.geometryObjects if os.path.isfile(g.meshPath))
    assert size < 15e6 and size < 0.7 * raw, (size, raw)  # 29 MB before the scene was gzipped


@needs_browser
def test_a_comparison_of_two_ur5_runs_draws_both_arms(tmp_path):
    """The UR5's Collada meshes hold several materials: the second, tinted arm must be drawn too."""
    s = ftsmc.Scenario(robot="ur5", q0=[0.1] * 6, T=0.3, dt=1e-3, reference={"kind": "constant", "value": [0.3] * 6})
    a, b = s.run(), s.replace(params={"alpha1": 3.0}).run()
    path = mc.record([a, b], tmp_path / "pair.html", fps=10)
    count = """(function () { var n = 0, t = 0; viewer.scene.traverse(function (o) { if (!o.isMesh) return; n++;
                 var ms = Array.isArray(o.material) ? o.material : [o.material];
                 if (ms.some(function (m) { return m && m.transparent; })) t++; }); return [n, t]; })()"""
    with Browser(path.as_uri()) as br:
        br.wait_for("window.ftsmc && window.ftsmc.ready === true", timeout=60)
        n, tinted = br.eval(count)
    assert n >= 12 and tinted == n // 2  # every mesh of the second arm translucent and tinted


@needs_browser
def test_a_pedestal_arm_stands_on_the_floor_beneath_its_pedestal(tmp_path):
    """An arm mounted on a stand (a visual fixed to the world reaching 0.9 m below the mount, as
    Sawyer's pedestal): the floor is drawn at the stand's foot, not at the mount, and the view holds
    the stand."""
    inertial = (
        '<inertial><mass value="1"/><inertia ixx="0.02" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>'
    )
    urdf = tmp_path / "on_a_stand.urdf"
    urdf.write_text(
        '<robot name="on_a_stand"><link name="base"><visual><origin xyz="0 0 -0.45"/><geometry>'
        '<box size="0.3 0.3 0.9"/></geometry></visual></link>'
        f'<link name="arm">{inertial}<visual><origin xyz="0 0 0.2"/><geometry><box size="0.05 0.05 0.4"/>'
        '</geometry></visual></link><joint name="j" type="revolute"><parent link="base"/><child link="arm"/>'
        '<axis xyz="1 0 0"/><limit effort="50" velocity="3" lower="-2" upper="2"/></joint></robot>'
    )
    robot = ftsmc.load_robot(urdf)
    res = ftsmc.simulate(robot, ftsmc.ComputedTorque(robot), ftsmc.Constant([0.2]), [0.0], T=0.2, dt=1e-3)
    geom, _ = robot.visuals()
    assert mc.floor_height(robot, geom) == pytest.approx(-0.9)
    _, _, view, _ = mc.build_scene(res, robot, fps=10)
    assert view["center"][2] - view["radius"] < -0.9  # the stand in view
    path = mc.record(res, tmp_path / "stand.html", robot=robot, fps=10)
    with Browser(path.as_uri()) as br:
        br.wait_for("window.ftsmc && window.ftsmc.ready === true", timeout=60)
        z = br.eval('viewer.scene_tree.find(["Grid"]).object.matrix.elements[14]')
    assert z == pytest.approx(-0.9)
    # an arm without a stand keeps its floor at the mount
    assert mc.floor_height(ftsmc.load_robot("ur5"), ftsmc.load_robot("ur5").visuals()[0]) == pytest.approx(
        0.0, abs=0.02
    )


def test_a_comparisons_legend_names_each_run_once():
    from types import SimpleNamespace

    def run(kind, name, adaptation=None):
        params = {"adaptation": adaptation} if adaptation else {}
        return SimpleNamespace(meta={"controller": {"kind": kind, "params": params}, "scenario": {"name": name}})

    assert mc._label(run("anfnfsmc", "anfnfsmc on ur5")) == "anfnfsmc on ur5"  # not "anfnfsmc: anfnfsmc on ur5"
    assert mc._label(run("anfnfsmc", "paper 5.4")) == "anfnfsmc: paper 5.4"
    assert mc._label(run("anfnfsmc", "anfnfsmc on ur5", "torque")) == "anfnfsmc (torque): anfnfsmc on ur5"
    assert mc._label(run("computed_torque", "")) == "computed_torque"


def test_a_replay_draws_the_reference_as_a_ghost_arm(tmp_path):
    """Issue 36: replays draw the reference as a ghost arm (an option): one more arm, translucent and tinted,
    animated along q_d(t) and named in the legend; from the command line --ghost-reference."""
    nominal = ftsmc.load_robot("ur5")
    ref = ftsmc.Quintic(start=nominal.neutral(), goal=[0.5, -1.0, 1.0, -0.5, 0.5, 0.2], duration=1.0)
    law = ftsmc.ComputedTorque(nominal, kp=4.0, kd=4.0)
    r = ftsmc.simulate(nominal, law, ref, nominal.neutral() + 0.2, T=1.0, dt=2e-3)
    runs, labels = mc.with_reference([r])
    assert labels == [mc._label(r), mc.REFERENCE_LABEL] and np.array_equal(runs[1].q, r.qd)
    assert not np.allclose(runs[1].q, r.q)  # a soft law from a start off: the ghost is elsewhere
    window, _, _, legend = mc.build_scene(runs, fps=10, labels=labels)
    assert [i["label"] for i in legend] == labels and legend[1]["opaque"] is False
    assert legend[1]["path"] == ["meshcat", "ftsmc_run2"]
    html = mc.recording_html(runs, fps=10, labels=labels)
    assert "reference q_d (translucent)" in html
    r.save(tmp_path / "run.npz")
    from ftsmc.cli import main

    assert main(["replay", str(tmp_path / "run.npz"), "--html", str(tmp_path / "g.html"), "--ghost-reference"]) == 0
    assert "reference q_d (translucent)" in (tmp_path / "g.html").read_text()
    assert main(["replay", str(tmp_path / "run.npz"), "--live", "--ghost-reference"]) == 2
