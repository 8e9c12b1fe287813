import json
import subprocess
import sys

import numpy as np
import pytest

from ftsmc import Result
from ftsmc.cli import main


def _run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "ftsmc.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def test_simulate_writes_run_metrics_and_plots(tmp_path, capsys):
    scn = tmp_path / "s.toml"
    scn.write_text(
        'robot = "two_link"\nq0 = [2.0, 0.5]\nT = 0.5\ndt = 0.001\n[reference]\nkind = "paper_exponential"\n'
        'k = 1.25\n[disturbance]\nkind = "paper"\n'
    )
    assert main(["simulate", str(scn), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "IAE [rad·s]" in out
    r = Result.load(tmp_path / "out" / "run.npz")
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    np.testing.assert_allclose(m["iae"], r.metrics().iae)
    assert (tmp_path / "out" / "run.png").stat().st_size > 20_000
    assert r.meta["scenario"]["T"] == 0.5


def test_simulate_flags_override_the_file(tmp_path):
    assert (
        main(
            [
                "simulate",
                "--controller",
                "controller3",
                "--T",
                "0.2",
                "--dt",
                "1e-3",
                "--q0",
                "1,1",
                "--torque-limit",
                "300",
                "--out",
                str(tmp_path),
                "--no-progress",
            ]
        )
        == 0
    )
    r = Result.load(tmp_path / "run.npz")
    assert r.meta["controller"]["kind"] == "controller3" and r.meta["q0"] == [1.0, 1.0]
    assert np.max(np.abs(r.tau)) <= 300


@pytest.mark.parametrize(
    "content,msg",
    [
        ("T = -1\n", "T: T must be > 0; got -1"),
        ("[[[", "malformed TOML"),
        ('robot = "nowhere.urdf"\n', "robot: expected one of"),
    ],
)
def test_bad_scenario_file_is_one_clear_error_and_nothing_runs(tmp_path, content, msg):
    f = tmp_path / "bad.toml"
    f.write_text(content)
    p = _run("simulate", str(f), "--out", str(tmp_path / "out"))
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("ftsmc: error: ") and msg in lines[0], p.stderr
    assert not (tmp_path / "out").exists()


def test_malformed_urdf_and_missing_mesh_via_cli(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    p = _run("simulate", "--robot", str(bad), "--out", str(tmp_path / "o"))
    assert p.returncode == 2 and "malformed URDF" in p.stderr and "Traceback" not in p.stderr
    # a missing visual mesh does not block simulation; the replay names it and draws the rest
    mesh = tmp_path / "mesh.urdf"
    mesh.write_text(
        '<robot name="m"><link name="b"><visual><geometry><mesh filename="package://x/y.stl"/>'
        '</geometry></visual></link><link name="c"><inertial><mass value="1"/><inertia ixx="0.1" '
        'iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial><visual><geometry><box size="0.1 0.1 '
        '0.1"/></geometry></visual></link><joint name="j" type="revolute"><parent link="b"/><child '
        'link="c"/><axis xyz="0 0 1"/><limit effort="10" velocity="1" lower="-3" upper="3"/></joint>'
        "</robot>"
    )
    p = _run("simulate", "--robot", str(mesh), "--T", "0.2", "--out", str(tmp_path / "o"), "--no-progress")
    assert p.returncode == 0, p.stderr
    p = _run("replay", str(tmp_path / "o" / "run.npz"), "--html", str(tmp_path / "o" / "r.html"))
    assert p.returncode == 0, p.stderr
    assert "1 mesh(es) of mesh not found, drawing the rest: package://x/y.stl: package 'x' not found" in p.stderr
    assert (tmp_path / "o" / "r.html").stat().st_size > 1000


def test_simulate_another_arm_by_name(tmp_path):
    p = _run("simulate", "--robot", "ur5", "--T", "0.4", "--out", str(tmp_path), "--no-progress")
    assert p.returncode == 0, p.stderr
    assert Result.load(tmp_path / "run.npz").nv == 6
    p = _run("simulate", "--robot", "ur55", "--out", str(tmp_path / "x"))
    assert (
        p.returncode == 2
        and "robot: expected one of double_pendulum, panda, panda_bare, two_link" in p.stderr
        and "got 'ur55'" in p.stderr
    )


def test_a_robot_file_given_by_a_relative_path_is_saved_so_the_run_reruns_from_anywhere(tmp_path, monkeypatch):
    """``--robot arms/ARM.toml`` (an arm file, relative to the current folder) runs that arm, and the
    run's scenario.toml names it so that ``ftsmc simulate OUT/scenario.toml`` from another folder
    (where a scenario's relative paths are its own folder's) runs it again, to the bit."""
    (tmp_path / "arms").mkdir()
    (tmp_path / "arms" / "ur5_rotors.toml").write_text('urdf = "ur5"\narmature = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n')
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--robot", "arms/ur5_rotors.toml", "--T", "0.02", "--out", "out", "--no-progress"]) == 0
    first = Result.load(tmp_path / "out" / "run.npz")
    assert first.meta["plant"]["name"] == "ur5_rotors"
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    assert main(["simulate", str(tmp_path / "out" / "scenario.toml"), "--out", "again", "--no-progress"]) == 0
    again = Result.load(tmp_path / "elsewhere" / "again" / "run.npz")
    np.testing.assert_array_equal(first.q, again.q)
    np.testing.assert_array_equal(first.tau, again.tau)


def test_bad_flags_exit_2(tmp_path):
    p = _run("paper", "--dt", "-1")
    assert p.returncode == 2 and "--dt must be a finite number > 0; got '-1'" in p.stderr
    p = _run("paper", "--only", "9.9")
    assert p.returncode == 2 and "invalid choice: '9.9'" in p.stderr
    p = _run("replay", str(tmp_path / "none.npz"), "--html", str(tmp_path / "x.html"))
    assert p.returncode == 2 and "result file not found" in p.stderr


def test_paper_cli_short(tmp_path):
    p = _run(
        "paper",
        "--only",
        "fig1",
        "--only",
        "5.4",
        "--T",
        "0.3",
        "--dt",
        "1e-3",
        "--out",
        str(tmp_path),
        "--no-progress",
        "--workers",
        "1",
    )
    assert p.returncode == 0, p.stderr
    assert "claims:" in p.stdout and (tmp_path / "table1.csv").is_file() and (tmp_path / "fig01.png").is_file()
    assert not (tmp_path / "fig02.png").exists()


def test_replay_html_cli(tmp_path):
    assert main(["simulate", "--T", "0.5", "--dt", "1e-3", "--out", str(tmp_path), "--no-progress"]) == 0
    p = _run("replay", str(tmp_path / "run.npz"), "--html", str(tmp_path / "r.html"), "--fps", "10")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "r.html").stat().st_size > 100_000
