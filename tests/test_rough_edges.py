"""Rough edges a new user hits: file modes, mixed output folders, error formats, CLI conveniences."""

import os
import stat
import subprocess
import sys
import time

import numpy as np
import pytest

import ftsmc
from ftsmc._io import replace_marked_section, staged_folder


def _cli(*args, cwd=None, umask=None):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    pre = (lambda: os.umask(umask)) if umask is not None else None
    return subprocess.run(
        [sys.executable, "-m", "ftsmc.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        cwd=cwd,
        preexec_fn=pre,
    )


def test_output_files_respect_the_umask(tmp_path):
    p = _cli("simulate", "--T", "0.1", "--dt", "1e-3", "--out", str(tmp_path / "run"), "--no-progress", umask=0o027)
    assert p.returncode == 0, p.stderr
    for name in ("run.npz", "metrics.json", "scenario.toml", "run.png"):
        assert stat.S_IMODE((tmp_path / "run" / name).stat().st_mode) == 0o640, name
    readme = tmp_path / "README.md"
    readme.write_text("a\n<!-- x:begin -->\nold\n<!-- x:end -->\nb\n")
    readme.chmod(0o644)
    replace_marked_section(readme, "x", "new")
    assert stat.S_IMODE(readme.stat().st_mode) == 0o644 and "new" in readme.read_text()


def test_an_interrupted_run_leaves_the_old_outputs_whole(tmp_path):
    out = tmp_path / "D"
    out.mkdir()
    (out / "run.npz").write_text("old")
    (out / "run.png").write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with staged_folder(out) as st:
            (st / "run.npz").write_text("new")
            raise KeyboardInterrupt
    assert sorted(p.name for p in out.iterdir()) == ["run.npz", "run.png"]
    assert (out / "run.npz").read_text() == "old" and (out / "run.png").read_text() == "old"
    with staged_folder(out) as st:
        (st / "run.npz").write_text("new")
        (st / "run.png").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == ["run.npz", "run.png"]
    assert {(out / n).read_text() for n in ("run.npz", "run.png")} == {"new"}


def test_paper_readme_with_only_is_refused_before_any_work(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("x\n<!-- paper:begin -->\nold\n<!-- paper:end -->\n")
    t0 = time.monotonic()
    p = _cli("paper", "--only", "fig1", "--readme", str(readme), "--out", str(tmp_path / "o"))
    assert p.returncode == 2 and "cannot be combined with --only" in p.stderr
    assert "old" in readme.read_text() and not (tmp_path / "o").exists()
    (tmp_path / "plain.md").write_text("no markers\n")
    p = _cli("paper", "--readme", str(tmp_path / "plain.md"), "--out", str(tmp_path / "o"))
    assert p.returncode == 2 and "has no '<!-- paper:begin -->'" in p.stderr and not (tmp_path / "o").exists()
    assert time.monotonic() - t0 < 60


def test_replay_of_a_file_that_is_not_a_run(tmp_path):
    png = tmp_path / "run.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + b"0" * 100)
    p = _cli("replay", str(png), "--html", str(tmp_path / "x.html"))
    assert p.returncode == 2
    assert p.stderr.strip() == (
        f"ftsmc: error: {png} is not an ftsmc result: not an .npz archive (a run.npz written "
        "by ftsmc simulate, ftsmc paper or Result.save)"
    )


def test_one_error_format_version_and_any_case_controller(tmp_path):
    p = _cli("simulate", "--T", "x")
    assert p.returncode == 2 and p.stderr.startswith("ftsmc: error: argument --T: --T must be a number; got 'x'")
    p = _cli("--version")
    assert p.returncode == 0 and p.stdout.strip() == f"ftsmc {ftsmc.__version__}"
    p = _cli(
        "simulate", "--controller", "ANFNFSMC", "--T", "0.1", "--dt", "1e-3", "--out", str(tmp_path), "--no-progress"
    )
    assert p.returncode == 0, p.stderr
    assert "ur5" in _cli("simulate", "--help").stdout
    p = _cli("simulate", "--out", str(tmp_path / "run.png" / "x"), "--T", "0.1", "--dt", "1e-3", "--no-progress")
    assert p.returncode == 2 and ".tmp" not in p.stderr and "ftsmc-staging" not in p.stderr


def test_messages_and_result_summary(plant, nominal):
    ur5 = ftsmc.load_robot("ur5")
    with pytest.raises(
        ftsmc.ShapeError,
        match=r"^controller: expected a controller for 2 joints \(the plant's\), got "
        r"one for 6$",
    ):
        ftsmc.simulate(plant, ftsmc.ANFNFSMC(ur5), ftsmc.PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-3)
    with pytest.raises(ftsmc.ShapeError, match=r"^reference: expected 2 joints \(the plant's\), got one of 6$"):
        ftsmc.simulate(plant, ftsmc.ANFNFSMC(nominal), ftsmc.Constant([0.1] * 6), [2.0, 0.5], T=0.01, dt=1e-3)
    # a Python law of the wrong form is named, with the form it must have, before anything runs
    with pytest.raises(
        ftsmc.ParameterError,
        match=r"^law must be callable as law\(t, q, dq, ref\) -> tau, ref = \(qd, dqd, ddqd\); "
        r"got .*<lambda>\(t, q, dq\)$",
    ):
        ftsmc.simulate(plant, lambda t, q, dq: -q, ftsmc.PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-3)

    def with_state(t, q, dq, ref):
        return -q

    with_state.n_states = 1
    with pytest.raises(ftsmc.ParameterError, match=r"law\(t, q, dq, ref, x\) -> \(tau, dx\).*as its n_states = 1 says"):
        ftsmc.simulate(plant, with_state, ftsmc.PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-3)
    # *args laws and builtins are let through
    ftsmc.simulate(plant, lambda *a: -a[1], ftsmc.PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-3)
    res = ftsmc.simulate(plant, ftsmc.ANFNFSMC(nominal), ftsmc.PaperExponential(), [2.0, 0.5], T=0.1, dt=1e-3)
    assert (
        repr(res) == "Result(anfnfsmc on 'two_link': 101 samples over t = [0, 0.1] s, nv = 2, 2 warning(s))"
    )  # not settled in 0.1 s
    df = res.to_pandas()
    assert df.index.name == "t" and len(df) == 101
    assert {"q_1", "q_2", "tau_2", "a0_hat", "a2_hat"} <= set(df.columns)
    np.testing.assert_array_equal(df["e_1"].to_numpy(), res.e[:, 0])


def test_a_result_archive_with_an_unknown_compression_is_refused_clearly(tmp_path):
    res = ftsmc.Scenario(T=0.01, dt=1e-3).run()
    path = res.save(tmp_path / "run.npz")
    data = bytearray(path.read_bytes())
    at = data.find(b"PK\x01\x02")  # the central directory's first entry: its compression method
    data[at + 10 : at + 12] = (99).to_bytes(2, "little")
    path.write_bytes(bytes(data))
    with pytest.raises(
        ftsmc.ResultFileError,
        match=r"run.npz is not an ftsmc result archive: "
        r"That compression method is not supported",
    ):
        ftsmc.Result.load(path)


def test_the_run_figure_explains_itself():
    import matplotlib

    matplotlib.use("Agg")
    from ftsmc.viz.plots import plot_result

    res = ftsmc.Scenario(
        T=0.5, dt=1e-3, mass_scale=1.2, payload=2.0, torque_limit=[400.0, 150.0], control_period=2e-3
    ).run()
    fig = plot_result(res)
    axes = fig.axes
    title = fig._suptitle.get_text()
    assert (
        "anfnfsmc on two_link" in title and "mass x1.2" in title and "payload 2.0 kg" in title and "ZOH 2 ms" in title
    )
    for a in axes:  # legends beside the panels, never on the curves
        leg = a.get_legend()
        assert leg.get_bbox_to_anchor().transformed(a.transAxes.inverted()).x0 >= 1.0
    assert "desired q_d" in [t.get_text() for t in axes[0].get_legend().get_texts()]
    dotted = [ln for ln in axes[3].get_lines() if ln.get_linestyle() == ":" and len(ln.get_ydata()) == 2]
    assert sorted({abs(float(ln.get_ydata()[0])) for ln in dotted}) == [150.0, 400.0] and len(dotted) == 4
    assert [t.get_text() for t in axes[4].get_legend().get_texts()] == [
        "a0_hat [rad/s²]",
        "a1_hat [1/s²]",
        "a2_hat [1/rad]",
    ]
    # a first spike does not flatten the torque panel: the range follows the rest, the peak is written
    spiky = ftsmc.Result(
        **{k: getattr(res, k).copy() for k in ("t", "q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc")},
        meta=dict(res.meta),
    )
    spiky.tau[1, 0] = 1e5
    a = plot_result(spiky).axes[3]
    assert a.get_ylim()[1] < 1e4 and any("off scale" in t.get_text() and "1e+05" in t.get_text() for t in a.texts)


def test_cli_numbers_and_replay_names_are_checked_before_any_work(tmp_path):
    p = _cli("simulate", "--param", "alpha1=nan", "--out", str(tmp_path / "o"))
    assert p.returncode == 2 and "--param alpha1: expected a finite number, got 'nan'" in p.stderr
    p = _cli("simulate", "--T", "0.05", "--dt", "1e-3", "--out", str(tmp_path / "r"), "--no-progress")
    assert p.returncode == 0, p.stderr
    run = str(tmp_path / "r" / "run.npz")
    for args, message in (
        (["--still", str(tmp_path / "x.jpg")], "still must end in .png; got"),
        (["--still", str(tmp_path / "x.png"), "--at", "99"], "at must lie in [0, 0.05] s (the run); got 99.0"),
        (["--video", str(tmp_path / "x.avi")], "video must end in one of .mp4, .webm, .gif"),
    ):
        p = _cli("replay", run, *args)
        assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr, p.stderr


def test_a_params_files_sensing_reaches_the_run_and_a_flag_over_it_says_so(tmp_path):
    """Issue 36, 4: --params-file BEST --velocity fixed_time errored 'sensing.lipschitz must be given' though
    best.toml's [sensing] held it (the estimator switch dropped it); --sensing lipschitz=100 replaced the
    tuned value without a word."""
    best = tmp_path / "best.toml"
    best.write_text('controller = "anfnfsmc"\n[params]\nadaptation_rate = 10.0\n[sensing]\nlipschitz = 340.18\n')
    base = ["simulate", "--T", "0.02", "--dt", "1e-3", "--control-period", "1e-3", "--velocity", "fixed_time",
            "--params-file", str(best), "--no-progress"]  # fmt: skip
    p = _cli(*base, "--out", str(tmp_path / "a"))
    assert p.returncode == 0, p.stderr
    assert ftsmc.Result.load(tmp_path / "a" / "run.npz").meta["sensing"]["lipschitz"] == 340.18
    p = _cli(*base, "--sensing", "lipschitz=100", "--out", str(tmp_path / "b"))
    assert p.returncode == 0, p.stderr
    assert "--sensing lipschitz=100.0 overrides the tuned lipschitz = 340.18 of" in p.stderr
    assert ftsmc.Result.load(tmp_path / "b" / "run.npz").meta["sensing"]["lipschitz"] == 100.0


def test_simulate_takes_a_disturbance(tmp_path):
    """Issue 36, 7: simulate had no --disturbance."""
    p = _cli("simulate", "--robot", "ur5", "--T", "0.3", "--dt", "1e-3", "--disturbance",
             "step:amplitude=5,t0=0.1,duration=0.05", "--out", str(tmp_path / "r"), "--no-progress")  # fmt: skip
    assert p.returncode == 0, p.stderr
    d = ftsmc.Result.load(tmp_path / "r" / "run.npz").meta["disturbance"]
    assert d["kind"] == "step" and d["t0"] == 0.1
    p = _cli(
        "simulate", "--robot", "ur5", "--T", "0.3", "--disturbance", "step:amplitude", "--out", str(tmp_path / "x")
    )
    assert p.returncode == 2 and "--disturbance fields must be NAME=NUMBER" in p.stderr


@pytest.mark.parametrize("arm", ["panda", "ur5"])
def test_a_short_runs_default_move_keeps_within_the_arms_limits(arm):
    """Issue 36, 6: simulate --robot ARM --T 0.1 squeezed the default 0.3 rad move into 0.05 s (1259 N·m on a
    39 N·m joint). The move is shortened until the quintic keeps half the velocity limits and a quarter of the
    effort limits beyond gravity; the default 6 s run's move is the 0.3 rad it was."""
    from ftsmc.scenarios import MOVE_EFFORT_SHARE, MOVE_VELOCITY_SHARE, default_motion

    robot = ftsmc.load_robot(arm)
    lim = robot.limits()
    _, long = default_motion(robot, 6.0)
    assert np.allclose(np.subtract(long["goal"], long["start"]), 0.3)
    q0, short = default_motion(robot, 0.1)
    ref = ftsmc.reference_from_dict(short)
    step = np.subtract(short["goal"], short["start"])
    assert np.all(step > 0) and np.all(step < 0.3)
    worst_v, worst_tau = 0.0, 0.0
    for t in np.linspace(0.0, 0.05, 201):
        q, dq, ddq = ref(t)
        worst_v = max(worst_v, float(np.max(np.abs(dq) / np.array(lim["velocity"]))))
        extra = robot.inverse_dynamics(q, dq, ddq) - robot.gravity(q)
        worst_tau = max(worst_tau, float(np.max(np.abs(extra) / np.array(lim["effort"]))))
    assert worst_v <= MOVE_VELOCITY_SHARE * 1.001 and worst_tau <= MOVE_EFFORT_SHARE * 1.001
    # shortened no more than one 0.8 step beyond what fits
    assert worst_v > 0.8 * 0.8 * MOVE_VELOCITY_SHARE or worst_tau > 0.8 * 0.8 * MOVE_EFFORT_SHARE


def test_full_state_gains_under_an_estimated_velocity_are_named(tmp_path):
    """Issue 36: the Gen3's best.toml run with --velocity fixed_time ended 37 rad off and nothing said its
    gains were tuned for measured velocities. best.toml records [tuned_for]; simulate warns."""
    from ftsmc.tomlfiles import load_tuned_for

    best = tmp_path / "best.toml"
    best.write_text(
        'controller = "anfnfsmc"\n[params]\nadaptation_rate = 10.0\n'
        '[tuned_for]\nvelocity = "measured"\nestimating_cases = 0\ncases = 10\n'
    )
    assert ftsmc.Scenario.load(best).params == {"adaptation_rate": 10.0}  # still a scenario file as is
    base = ["simulate", "--T", "0.02", "--dt", "1e-3", "--params-file", str(best), "--no-progress"]
    p = _cli(*base, "--control-period", "1e-3", "--velocity", "fixed_time", "--sensing", "lipschitz=100",
             "--out", str(tmp_path / "a"))  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert (
        f"ftsmc: warning: {best} holds gains tuned with measured velocities (none of its 10 search cases "
        "estimated q̇); this run estimates q̇ (fixed_time)" in p.stderr
    )
    p = _cli(*base, "--out", str(tmp_path / "b"))  # measured q̇: nothing to say
    assert p.returncode == 0 and "warning: " + str(best) not in p.stderr, p.stderr
    best.write_text(best.read_text().replace('velocity = "measured"', 'velocity = "sometimes"'))
    with pytest.raises(ftsmc.ScenarioError, match=r"tuned_for.velocity: expected measured, estimated or mixed"):
        load_tuned_for(best)


def test_ftsmc_plot_draws_runs_against_their_limits(tmp_path):
    """Issue 36: plots across runs. Two runs of the UR5 (one with gains that break its velocity limit) in one
    figure: a panel per joint and signal, the limits drawn, the broken one marked; bad input named."""
    from ftsmc.viz.plots import plot_runs

    robot = ftsmc.load_robot("ur5")
    ref = ftsmc.Quintic(start=robot.home(), goal=robot.home() + 0.2, duration=0.2)
    runs = {}
    for label, kp in (("soft $gains$", 100.0), ("stiff", 1e5)):
        law = ftsmc.ComputedTorque(robot, kp=kp, kd=2 * kp**0.5)
        res = ftsmc.simulate(robot, law, ref, robot.home() + 0.3, T=0.3, dt=5e-4, torque_limit="urdf")
        runs[label] = res
        res.save(tmp_path / f"{label.split()[0]}.npz")
    fig = plot_runs(runs)
    axes = fig.axes
    assert len(axes) == 4 * robot.nv
    texts = [t.get_text() for a in axes for t in a.texts]
    fast = [w for w in runs["stiff"].warnings if w["kind"] == "velocity_limit"]
    assert fast and any(t.startswith("stiff: peak ") and "> limit" in t for t in texts)  # marked, with its run
    dotted = [ln for ln in axes[3 * robot.nv - robot.nv].get_lines() if ln.get_linestyle() == ":"]
    assert len(dotted) == 2  # the torque panel's ±limit
    assert fig.legends[0].get_texts()[0].get_text() == r"soft \$gains\$"  # shown as written, above the panels
    import matplotlib.pyplot as plt

    plt.close(fig)
    out = tmp_path / "figs" / "both.png"
    p = _cli("plot", str(tmp_path / "soft.npz"), str(tmp_path / "stiff.npz"), "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    p = _cli("plot", str(tmp_path / "soft.npz"), "--out", str(out))  # overwrites its own figure
    assert p.returncode == 0, p.stderr
    for args, message in (
        ([str(tmp_path / "soft.npz"), "--out", str(tmp_path / "x.txt")], "--out must end in .png, .svg, .pdf"),
        ([str(tmp_path / "soft.npz"), "--label", "a", "--label", "b", "--out", str(out)], "--label given 2 time"),
        ([str(tmp_path / "missing.npz"), "--out", str(out)], "missing.npz"),
    ):
        p = _cli("plot", *args)
        assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr, p.stderr
    two = ftsmc.simulate(
        ftsmc.load_robot("two_link"), lambda t, q, dq, r: -q, ftsmc.Constant([0.0, 0.0]), [0.1, 0.1], T=0.01, dt=1e-3
    )
    two.save(tmp_path / "two.npz")
    p = _cli("plot", str(tmp_path / "soft.npz"), str(tmp_path / "two.npz"), "--out", str(out))
    assert p.returncode == 2 and "has 2 joints" in p.stderr and "plot runs of one arm together" in p.stderr
