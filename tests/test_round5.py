"""Hostile round 5 (issue 43): each class a test that would have caught it. MuJoCo's engine and the user's
MJCF (threads, gear, applied torque, constraints, joints, the record, non-physical plants), descriptions
(SRDF blocks, URDF joint dynamics)."""

import json
import threading
from pathlib import Path

import numpy as np
import pytest

import ftsmc
from ftsmc.errors import RobotLoadError

pytest.importorskip("mujoco")

DATA = Path(__file__).resolve().parent / "data" / "mjcf_arm"
ARM = DATA / "arm.urdf"

#: a one-joint arm: a 1 kg point at 0.3 m on a hinge about y, gravity along −z
ONE = """<mujoco model="one"><option timestep="0.001"/><worldbody><body name="l" pos="0 0 0">
<inertial pos="0.3 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>
<joint name="{jname}" type="{jtype}" axis="0 1 0" damping="{damping}" armature="{armature}"/></body></worldbody>
{extra}</mujoco>"""
ONE_URDF = """<robot name="one"><link name="base"/><link name="l"><inertial><origin xyz="0.3 0 0"/><mass value="1"/>
<inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j" type="revolute"><parent link="base"/><child link="l"/><axis xyz="0 1 0"/>
<limit effort="100" velocity="10" lower="-3" upper="3"/></joint></robot>"""


def _one(tmp_path: Path, name: str = "one.xml", jname: str = "j", jtype: str = "hinge", damping: str = "0",
         armature: str = "0.01", extra: str = "") -> Path:  # fmt: skip
    p = tmp_path / name
    p.write_text(ONE.format(jname=jname, jtype=jtype, damping=damping, armature=armature, extra=extra))
    return p


def _one_robot(tmp_path: Path) -> ftsmc.Robot:
    urdf = tmp_path / "one.urdf"
    urdf.write_text(ONE_URDF)
    return ftsmc.load_robot(urdf)


def _run(robot, mjcf, T=0.3, q0=None, law=None, **kw):
    ref = ftsmc.Constant(tuple((robot.home() + 0.4).tolist()))
    return ftsmc.simulate(robot, law or ftsmc.ANFNFSMC(robot), ref, q0=robot.home() if q0 is None else q0, T=T, dt=1e-3,
                          engine="mujoco", mujoco={"mjcf": str(mjcf), **kw})  # fmt: skip


def test_mujoco_runs_in_threads_equal_the_same_runs_alone_bitwise(tmp_path):
    arm = ftsmc.load_robot(ARM)
    one = _one_robot(tmp_path)
    mj1, mj2 = DATA / "arm.xml", _one(tmp_path)
    alone = [_run(arm, mj1, T=0.5), _run(one, mj2, T=0.5)]
    got: list = [None, None]
    errors: list = []

    def worker(i, robot, mjcf):
        try:
            got[i] = _run(robot, mjcf, T=0.5)
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    for _ in range(2):
        threads = [
            threading.Thread(target=worker, args=(0, arm, mj1)),
            threading.Thread(target=worker, args=(1, one, mj2)),
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert not errors
        for a, b in zip(alone, got):
            np.testing.assert_array_equal(a.q, b.q)
            np.testing.assert_array_equal(a.tau, b.tau)


def test_an_actuators_gear_scales_its_range_to_the_joint_and_the_log_holds_the_applied_torque(tmp_path):
    robot = _one_robot(tmp_path)
    geared = _one(tmp_path, "geared.xml", extra='<actuator><motor joint="j" gear="10" forcerange="-4 4"/></actuator>')
    plain = _one(tmp_path, "plain.xml", extra='<actuator><motor joint="j" forcerange="-40 40"/></actuator>')
    law = ftsmc.ComputedTorque(robot, kp=2500.0, kd=100.0)  # asks for far more than 40 N·m at first
    a, b = _run(robot, geared, law=law), _run(robot, plain, law=law)
    assert a.meta["torque_limit"] == [40.0] == b.meta["torque_limit"]
    np.testing.assert_array_equal(a.q, b.q)
    assert np.abs(a.tau).max() > 4.0  # the joint got more than the ungeared 4 N·m
    # a force range tighter than the law asks: the log holds what the plant applied, and the run says so
    tight = _one(tmp_path, "tight.xml", extra='<actuator><motor joint="j" forcerange="-0.001 0.001"/></actuator>')
    c = _run(robot, tight)
    assert np.abs(c.tau).max() <= 0.001 + 1e-15
    assert any(w["kind"] == "torque_saturated" for w in c.warnings), [w["kind"] for w in c.warnings]
    # a motor's control range bounds its force too (gain × ctrlrange × gear)
    ctrl = _one(tmp_path, "ctrl.xml", extra='<actuator><motor joint="j" gear="2" ctrlrange="-3 3"/></actuator>')
    assert _run(robot, ctrl, T=0.01).meta["torque_limit"] == [6.0]
    skew = _one(tmp_path, "skew.xml", extra='<actuator><motor name="m" joint="j" forcerange="-4 5"/></actuator>')
    with pytest.raises(RobotLoadError, match=r"actuator 'm' has the asymmetric force range \[-4, 5\]"):
        _run(robot, skew, T=0.01)


def test_constraints_on_the_arm_are_refused_by_name_and_a_grippers_are_left_out_and_said(tmp_path):
    arm = ftsmc.load_robot(ARM)
    text = (DATA / "arm.xml").read_text()
    coupled = tmp_path / "coupled.xml"
    coupled.write_text(
        text.replace(
            "</mujoco>", '<equality><joint name="cpl" joint1="shoulder_lift" joint2="elbow"/></equality></mujoco>'
        )
    )
    with pytest.raises(RobotLoadError, match=r"<equality> 'cpl' \(joint\) constrains the arm's joints"):
        _run(arm, coupled, T=0.01)
    tendon = tmp_path / "tendon.xml"
    tendon.write_text(text.replace("</mujoco>", '<tendon><fixed name="tt"><joint joint="elbow" coef="1"/>'
                                   '<joint joint="shoulder_lift" coef="1"/></fixed></tendon></mujoco>'))  # fmt: skip
    with pytest.raises(RobotLoadError, match=r"<tendon> 'tt' acts on the arm's joints"):
        _run(arm, tendon, T=0.01)
    finger = tmp_path / "finger.xml"  # a gripper's tendon, coupling and actuator: left out, and said
    finger.write_text(text.replace("</mujoco>", '<tendon><fixed name="split"><joint joint="finger" coef="1"/></fixed>'
                                   '</tendon></mujoco>'))  # fmt: skip
    res = _run(arm, finger, T=0.01)
    assert "<tendon> 'split' of locked joints left out" in res.meta["mjcf_plant"]["notes"]


def test_joints_pair_strictly_and_a_pairing_by_order_is_said(tmp_path, capsys):
    one = _one_robot(tmp_path)
    with pytest.raises(RobotLoadError, match=r"joint 'j' is a slide joint where the robot's 'j' is revolute"):
        _run(one, _one(tmp_path, "slide.xml", jtype="slide"), T=0.01)
    two = ftsmc.load_robot("two_link")
    with pytest.raises(
        RobotLoadError, match=r"its 4 joints .* cannot stand for the robot's 2 .* there are more of them"
    ):
        _run(two, DATA / "arm.xml", T=0.01, q0=[0.1, 0.1])
    arm = ftsmc.load_robot(ARM)
    text = (DATA / "arm.xml").read_text()
    no_elbow = tmp_path / "noelbow.xml"
    no_elbow.write_text(text.replace('"elbow"', '"elbow_x"').replace('"finger"', '"wrist_passive"'))
    with pytest.raises(RobotLoadError, match=r"the robot's joint 'arm_elbow' pairs with no joint of the MJCF by name"):
        _run(arm, no_elbow, T=0.01)
    ordered = _one(tmp_path, "ordered.xml", jname="hinge_a")  # Menagerie's joint1… against Drake's iiwa_joint_1…
    res = _run(one, ordered, T=0.01)
    assert res.meta["mjcf_plant"]["pairing"] == "order"
    from ftsmc.cli.simulate import _plant_line

    assert "joints paired by order: j ↔ hinge_a" in _plant_line(res)


def test_the_record_holds_the_mjcfs_own_joint_dynamics(tmp_path):
    one = _one_robot(tmp_path)
    urdf = tmp_path / "one.urdf"
    urdf.write_text(ONE_URDF.replace("<limit effort", '<dynamics damping="0.5"/><limit effort'))
    described = ftsmc.load_robot(urdf)
    assert described.damping[0] == 0.5
    mj = _one(tmp_path, "undamped.xml", damping="0", armature="0.02")
    res = _run(described, mj, T=0.01)
    jd = res.meta["joint_dynamics"]
    assert jd["damping"] == [0.0] and jd["armature"] == [0.02]
    assert jd["sources"]["armature"] == f"{mj} <joint armature>"
    del one


def test_non_physical_mjcf_plants_are_refused(tmp_path):
    one = _one_robot(tmp_path)
    with pytest.raises(RobotLoadError, match=r"joint 'j' has armature inf; it must be finite and >= 0"):
        _run(one, _one(tmp_path, "inf.xml", armature="inf"), T=0.01)
    zero = tmp_path / "zero.xml"
    zero.write_text(ONE.format(jname="j", jtype="hinge", damping="0", armature="0.01", extra="")
                    .replace('mass="1" diaginertia="0.001 0.001 0.001"', 'mass="0" diaginertia="0 0 0"'))  # fmt: skip
    with pytest.raises(RobotLoadError, match=r"(carries no mass|mass and inertia)"):
        _run(one, zero, T=0.01)
    neg = tmp_path / "neg.xml"
    neg.write_text(
        ONE.format(jname="j", jtype="hinge", damping="0", armature="0.01", extra="").replace('mass="1"', 'mass="-1"')
    )
    with pytest.raises(RobotLoadError):
        _run(one, neg, T=0.01)


def test_every_srdf_rotor_params_block_is_applied(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(ARM.read_text())
    urdf.with_suffix(".srdf").write_text(
        '<robot name="arm"><rotor_params><joint name="arm_shoulder_pan" mass="0.001" gear_ratio="10"/></rotor_params>'
        '<rotor_params><joint name="arm_elbow" mass="0.002" gear_ratio="10"/></rotor_params></robot>'
    )
    np.testing.assert_allclose(ftsmc.load_robot(urdf).armature, [0.1, 0.0, 0.2])


@pytest.mark.parametrize("value", ["nan", "inf", "stiff", "-1"])
def test_urdf_joint_dynamics_name_the_joint_and_the_attribute(tmp_path, value):
    urdf = tmp_path / "one.urdf"
    urdf.write_text(ONE_URDF.replace("<limit effort", f'<dynamics damping="{value}"/><limit effort'))
    with pytest.raises(RobotLoadError, match=r"joint 'j' .*damping"):
        ftsmc.load_robot(urdf)


def test_a_velocity_flag_wins_over_a_params_files_estimator_and_says_so(tmp_path, capsys):
    """Item 12 (a regression of round 4's fix): --velocity levant with a best.toml whose [sensing] is fixed_time
    ran fixed_time without a word."""
    from ftsmc.cli import main

    best = tmp_path / "best.toml"
    best.write_text(
        'controller = "anfnfsmc"\n[params]\nc1 = 1.0\n[sensing]\nvelocity = "fixed_time"\nlipschitz = 300.0\n'
    )
    out = tmp_path / "run"
    assert main(["simulate", "--params-file", str(best), "--velocity", "levant", "--sensing", "lipschitz=100",
                 "--control-period", "1e-3", "--T", "0.05", "--out", str(out), "--no-progress"]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "--velocity levant overrides" in err and "velocity = 'fixed_time'" in err and "lipschitz" in err
    scn = ftsmc.Scenario.load(out / "scenario.toml")
    assert scn.sensing["velocity"] == "levant" and scn.sensing["lipschitz"] == 100.0


def test_missing_visual_meshes_of_an_mjcf_are_left_out_and_said(tmp_path):
    """Item 15: Menagerie's assets/*.obj not fetched refused the file with MuJoCo's relative path."""
    one = _one_robot(tmp_path)
    text = ONE.format(jname="j", jtype="hinge", damping="0", armature="0.01", extra="")
    text = text.replace('<mujoco model="one">', '<mujoco model="one"><compiler meshdir="assets"/><asset>'
                        '<mesh name="link" file="link_0.obj"/></asset>')  # fmt: skip
    shown = tmp_path / "shown.xml"
    shown.write_text(text.replace("</body>", '<geom type="mesh" mesh="link" contype="0" conaffinity="0"/></body>'))
    res = _run(one, shown, T=0.01)
    assert any(
        "missing mesh" in n and str(tmp_path / "assets" / "link_0.obj") in n for n in res.meta["mjcf_plant"]["notes"]
    )
    # a body that takes its inertia from the missing mesh: refused, naming the file as it was looked for
    implicit = tmp_path / "implicit.xml"
    implicit.write_text(text.replace('<inertial pos="0.3 0 0" mass="1" diaginertia="0.001 0.001 0.001"/>', "")
                        .replace("</body>", '<geom type="mesh" mesh="link"/></body>'))  # fmt: skip
    with pytest.raises(
        RobotLoadError, match=r"assets/link_0\.obj is not found, and body 'l' takes its inertia from it"
    ):
        _run(one, implicit, T=0.01)


def test_a_divergence_from_a_plant_model_mismatch_names_it_before_the_step(tmp_path):
    """Item 14: an MJCF without the rotor inertia the law's model has diverges, and was diagnosed as "a motion
    too fast for RK4 at this step"."""
    import re

    arm_file = tmp_path / "heavy.toml"
    arm_file.write_text(f'urdf = "{ARM}"\narmature = [1.0, 1.0, 1.0]\n')
    nominal = ftsmc.load_robot(arm_file)
    bare = tmp_path / "bare.xml"
    bare.write_text(re.sub(r"<actuator>.*?</actuator>", "", (DATA / "arm.xml").read_text(), flags=re.S))
    ref = ftsmc.Constant(tuple((nominal.home() + 0.3).tolist()))
    expected = r"the MJCF plant and the law's model differ: joint 'arm_\w+''s inertia at q = .* \(the start\)"
    with pytest.raises(ftsmc.SimulationDivergedError, match=expected) as info:
        ftsmc.simulate(nominal, ftsmc.ComputedTorque(nominal, kp=2500.0, kd=400.0), ref, nominal.home(), T=0.2,
                       dt=1e-3, engine="mujoco", mujoco={"mjcf": str(bare)})  # fmt: skip
    assert "a smaller dt does not help" in str(info.value)


def test_export_never_overwrites_a_users_folder_and_replaces_an_earlier_export_whole(tmp_path):
    """Item 9: --out naming a folder of the user's overwrote their model.txt and manifest.json; exporting over an
    earlier export left stale files beside the new ones; --out '' was accepted."""
    import os

    from ftsmc.export import export

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "model.txt").write_text("my notes")
    with pytest.raises(ftsmc.ParameterError, match=r"out must be a new or empty folder, or an earlier export"):
        export("computed_torque", mine)
    assert (mine / "model.txt").read_text() == "my notes" and sorted(os.listdir(mine)) == ["model.txt"]
    with pytest.raises(ftsmc.ParameterError, match=r"out must name the export folder"):
        export("computed_torque", "")
    out = tmp_path / "law"
    export("computed_torque", out)
    (out / "lib" / "libftsmc_old.so").write_bytes(b"stale")
    umask = os.umask(0o027)
    try:
        export("computed_torque", out, params={"kp": 30.0})
    finally:
        os.umask(umask)
    assert not (out / "lib" / "libftsmc_old.so").exists()
    assert json_of(out)["law"]["params"]["kp"] == 30.0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".law.")]  # no staging folder left
    assert (out / "manifest.json").stat().st_mode & 0o777 == 0o640  # the user's umask


def json_of(folder):
    import json

    return json.loads((folder / "manifest.json").read_text())


def test_a_best_toml_records_its_arm_and_export_takes_it_or_refuses_another(tmp_path, capsys):
    """Item 8: export --params-file best.toml without --arm exported a 2-joint law for the paper's arm from a
    7-joint arm's gains; best.toml did not record the arm; a [tuned_for] of garbage was accepted."""
    from ftsmc.cli import main
    from ftsmc.compare import arm_identity

    best = tmp_path / "best.toml"
    head = 'controller = "computed_torque"\n[params]\nkp = 30.0\n[tuned_for]\nvelocity = "measured"\n'
    head += "estimating_cases = 0\ncases = 10\n"
    best.write_text(head + f'arm = "ur5"\narm_model = "{arm_identity("ur5")}"\nnv = 6\n')
    out = tmp_path / "law"
    assert main(["export", "--controller", "computed_torque", "--params-file", str(best), "--out", str(out)]) == 0
    assert "--arm ur5 (the arm" in capsys.readouterr().err
    assert json_of(out)["arm"]["nv"] == 6 and json_of(out)["arm"]["name"] == "ur5"
    assert main(["export", "--controller", "computed_torque", "--params-file", str(best), "--arm", "two_link",
                 "--out", str(tmp_path / "other")]) == 2  # fmt: skip
    assert "holds gains tuned on ur5" in capsys.readouterr().err and not (tmp_path / "other").exists()
    best.write_text(head + 'colour = "blue"\n')
    with pytest.raises(ftsmc.ScenarioError, match=r"tuned_for\.colour: is not a key ftsmc tune writes"):
        from ftsmc.tomlfiles import load_tuned_for

        load_tuned_for(best)


def test_a_tune_validates_on_the_users_own_mjcf(tmp_path):
    """Item 20: --validate-engine mujoco built MuJoCo from ftsmc's robot; the user's MJCF could not be the
    validation's plant. Cases that keep the plant validate on it; those that scale the model stay on ftsmc's."""
    import importlib

    tn = importlib.import_module("ftsmc.tune")
    r = tn.tune("computed_torque", str(ARM), tmp_path / "t", budget=2, T=0.3, dt=2e-3, validate_dt=1e-3,
                cases=["nominal"], heldout=["mass +15 %, 1 kg payload"], progress=False, workers=1,
                validate_mjcf=str(DATA / "arm.xml"))  # fmt: skip
    assert r.settings["validate_engine"] == "mujoco" and r.settings["validate_mjcf"] == str(DATA / "arm.xml")
    assert "(the MJCF arm.xml for the cases that keep the plant" in tn.report(r)
    with pytest.raises(ftsmc.ParameterError, match=r"validate_mjcf must be the path of an existing MJCF file"):
        tn.tune("computed_torque", str(ARM), tmp_path / "u", budget=2, validate_mjcf=str(tmp_path / "none.xml"),
                progress=False)  # fmt: skip


def test_an_export_is_a_folder_one_can_copy_to_a_machine_without_the_environment(tmp_path):
    """Item 10: libftsmc_law.so carried an absolute RUNPATH into site-packages; copied elsewhere (or with the venv
    gone) it no longer loaded. Now it bundles what it loads ($ORIGIN), and the copied export builds and runs with
    the Python environment's libraries hidden (a mount namespace over the pin wheel's lib folder)."""
    import shutil
    import subprocess

    from ftsmc.export import _pinocchio_lib, export

    out = tmp_path / "law"
    export("computed_torque", out, arm="ur5")
    elf = subprocess.run(["readelf", "-d", str(out / "lib" / "libftsmc_law.so")], capture_output=True, text=True).stdout
    assert "[$ORIGIN]" in elf and "site-packages" not in elf
    robot_pc = tmp_path / "elsewhere" / "law"
    shutil.copytree(out, robot_pc)
    shutil.rmtree(out)
    ldd = subprocess.run(["ldd", str(robot_pc / "lib" / "libftsmc_law.so")], capture_output=True, text=True).stdout
    for line in ldd.splitlines():
        if "pinocchio" in line or "boost" in line:
            assert str(robot_pc / "lib") in line, line
    assert "not found" not in ldd
    assert "BSD-2-Clause" in (robot_pc / "lib" / "THIRD_PARTY.txt").read_text()
    if shutil.which("cmake") is None or shutil.which("unshare") is None:
        pytest.skip("no cmake or unshare to build the example with the environment hidden")
    hidden = _pinocchio_lib()
    script = (
        f"mount -t tmpfs none {hidden} && cmake -S {robot_pc / 'example'} -B {tmp_path / 'b'} "
        f"-DCMAKE_PREFIX_PATH={robot_pc} >/dev/null && cmake --build {tmp_path / 'b'} >/dev/null && "
        f"ls {hidden} | wc -l && {tmp_path / 'b' / 'example'} {robot_pc / 'model.txt'} 100"
    )
    proc = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script], capture_output=True,
                          text=True, env={"PATH": "/usr/bin:/bin"})  # fmt: skip
    if proc.returncode != 0 and "unshare" in proc.stderr and "ermission" in proc.stderr:
        pytest.skip(f"no mount namespace here: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[0].strip() == "0"  # the environment's libraries were hidden
    assert json.loads(lines[-1])["law"]["law"]["kind"] == "computed_torque"


def test_export_for_a_cpu_this_machine_lacks_and_a_plugin_that_raises_are_said(tmp_path, monkeypatch, capsys):
    """Item 13: --target x86-64-v4 on a host without AVX-512 died with SIGILL in the load-back check; a plug-in law
    raising during export printed a traceback."""
    from ftsmc import export as ex
    from ftsmc.cli import main

    monkeypatch.setattr(ex, "host_flags", lambda: {"sse4_2", "avx", "avx2"})  # a machine without AVX-512
    assert "avx512f" in ex.host_lacks("x86-64-v4") and ex.host_lacks("host") == []
    m = ex.export("computed_torque", tmp_path / "v4", target="x86-64-v4")
    assert m["checks"]["against_controller_step"] is None and "cannot run x86-64-v4 code" in m["checks"]["skipped"]
    assert (tmp_path / "v4" / "lib" / "libftsmc_law.so").is_file()
    plug = tmp_path / "badlaw.py"
    src = (Path(__file__).resolve().parents[1] / "examples" / "slotine_li.py").read_text()
    src = src.replace('"slotine_li"', '"slotine_bad"').replace(
        "class SlotineLi(Controller):", "class SlotineBad(Controller):"
    )
    src = src.replace('__all__ = ["SlotineLi", ', '__all__ = ["SlotineBad", ')
    broken = '\n    def state_bounds(self):\n        raise ValueError("my bounds are broken")\n'
    src = src.replace('    model_terms = ("M", "C", "g")\n', '    model_terms = ("M", "C", "g")\n' + broken, 1)
    plug.write_text(src)
    assert main(["export", "--controller", "slotine_bad", "--plugin", str(plug), "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert (
        "the plug-in law 'slotine_bad'" in err and "ValueError: my bounds are broken" in err and "Traceback" not in err
    )


def test_a_damaged_kernel_cache_is_rebuilt_and_said(tmp_path, monkeypatch):
    """Item 18: cache files cut to 10 bytes (a kill, a full disk) failed every later export with a JSONDecodeError
    or UnicodeDecodeError traceback until removed by hand."""
    from ftsmc.export import export

    monkeypatch.setenv("FTSMC_CACHE_DIR", str(tmp_path / "cache"))
    export("computed_torque", tmp_path / "a")
    entries = list((tmp_path / "cache").rglob("kernel.json"))
    assert entries
    for damage in ("kernel.json", "kernel.o"):
        for entry in (tmp_path / "cache").rglob(damage):
            entry.write_bytes(entry.read_bytes()[:10] if damage == "kernel.json" else b"\xff" * 10)
        with pytest.warns(UserWarning, match=r"cached 'computed_torque' kernel .* is damaged .* built again"):
            export("computed_torque", tmp_path / "a")
        assert json_of(tmp_path / "a")["checks"]["against_controller_step"]["max_rel_diff"] == 0.0


def test_an_exported_law_believes_its_library_not_an_edited_manifest(tmp_path):
    """Item 11: ExportedLaw reported what manifest.json said (kind, gains) while the library ran its own; n_states
    edited made the library write past a buffer; a library cut to 6 kB died with SIGBUS inside dlopen; a re-export
    into a folder this process had loaded reported the new law and ran the old one."""
    import json

    from ftsmc.export import ExportedLaw, export
    from ftsmc.export.native import ExportError

    out = tmp_path / "law"
    export("computed_torque", out, params={"kp": 25.0})
    first = ExportedLaw(out)
    m = json.loads((out / "manifest.json").read_text())
    for section, key, value in (("law", "kind", "anfnfsmc"), ("law", "n_states", 3), ("arm", "nv", 7)):
        edited = json.loads(json.dumps(m))
        edited[section][key] = value
        (out / "manifest.json").write_text(json.dumps(edited))
        with pytest.raises(ExportError, match=rf"says {section}\.{key} = .* but its library says"):
            ExportedLaw(out)
    edited = json.loads(json.dumps(m))
    edited["law"]["params"]["kp"] = 99.0
    (out / "manifest.json").write_text(json.dumps(edited))
    with pytest.raises(ExportError, match=r"says law\.params = .* but its library says"):
        ExportedLaw(out)
    (out / "manifest.json").write_text(json.dumps(m))
    lib = out / "lib" / "libftsmc_law.so"
    whole = lib.read_bytes()
    lib.write_bytes(whole[:6000])
    with pytest.raises(ExportError, match=r"is not the library its manifest describes"):
        ExportedLaw(out)
    lib.write_bytes(whole)
    export("computed_torque", out, params={"kp": 40.0})  # again into the folder this process loaded
    second = ExportedLaw(out)
    assert first.params["kp"] == 25.0 and second.params["kp"] == 40.0
    y, r = np.zeros(2 * second.nv), np.zeros((3, second.nv))
    r[0] += 0.1
    t1, t2 = first.step(0.0, y, r)[: first.nv].copy(), second.step(0.0, y, r)[: second.nv].copy()
    assert not np.allclose(t1, t2)  # the new gains run, not the old library's
    with pytest.raises(TypeError, match=r"path must be an export folder"):
        ExportedLaw(None)  # type: ignore[arg-type]


def test_a_horizon_too_short_for_the_default_motion_names_what_the_user_gave(capsys, tmp_path):
    """Item 19: --T 1e-3 was refused with "duration … got 0.0005" (the default reference's T/2, never given)."""
    from ftsmc.cli import main

    assert main(["simulate", "--robot", "ur5", "--T", "1e-3", "--dt", "1e-4", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "T: is 0.001 s: the default motion (a quintic over T / 2) needs T >= 0.002 s" in err and "0.0005" not in err


def test_a_tune_too_short_for_cma_es_says_what_it_did(tmp_path):
    """Item 22: a 20-trial tune said "CMA-ES after 35 random"."""
    import importlib

    tn = importlib.import_module("ftsmc.tune")
    r = tn.tune("computed_torque", "two_link", tmp_path / "t", budget=3, T=0.2, dt=2e-3, validate_dt=1e-3,
                cases=["nominal"], heldout=[], progress=False, workers=1)  # fmt: skip
    text = tn.report(r)
    assert "all random: CMA-ES would have begun after" in text and "CMA-ES after" not in text


def test_tune_judge_refuses_a_negative_late_rms_rather_than_call_it_perfect():
    """Item 19: tune.judge took a negative late RMS as perfect tracking."""
    import importlib

    tn = importlib.import_module("ftsmc.tune")
    with pytest.raises(ftsmc.ParameterError, match=r"rows must hold an RMS >= 0 as case 'nominal'"):
        tn.judge([{"status": "ok", "rms_error_late": -1.0, "name": "nominal"}])


def test_differentiate_says_when_its_estimate_diverges():
    """Item 19: differentiate with a huge period returned NaN estimates without an error."""
    with pytest.raises(ftsmc.ParameterError, match=r"sample_period must be short enough for the 'fixed_time'"):
        ftsmc.differentiate(np.sin(np.linspace(0, 1, 50)), 1e6, "fixed_time", lipschitz=1.0)


def test_run_warnings_on_a_tampered_meta_names_the_entry():
    """Item 19: verdict.run_warnings on a tampered meta raised TypeError/ValueError from deep inside."""
    import copy

    from ftsmc.errors import ResultFileError
    from ftsmc.verdict import run_warnings

    ur5 = ftsmc.load_robot("ur5")
    res = ftsmc.simulate(ur5, ftsmc.ANFNFSMC(ur5), ftsmc.Constant((0.1,) * 6), [0.0] * 6, T=0.05, dt=1e-3)
    bad = copy.copy(res)
    bad.meta = {**res.meta, "torque_limit": "big"}
    with pytest.raises(ResultFileError, match=r"meta torque_limit is 'big', expected none or 6 limits"):
        run_warnings(bad)
    assert run_warnings(res) == res.warnings


def test_a_staging_folder_named_after_a_pid_now_another_live_process_is_removed(tmp_path):
    """Item 19: a staging folder named after a PID (no start time: an older ftsmc's) that now belongs to a live
    process was never removed; a live process's own is kept."""
    import os

    from ftsmc._io import staged_folder

    out = tmp_path / "out"
    out.mkdir()
    old = out / ".ftsmc-staging-1-abc"  # PID 1 is alive, but this folder is older than it
    old.mkdir()
    (old / "run.npz").write_text("half")
    os.utime(old, (1.0, 1.0))  # made in 1970: before PID 1 started, so not PID 1's
    mine = out / f".ftsmc-staging-{os.getpid()}-xyz"
    mine.mkdir()
    with staged_folder(out) as stage:
        (stage / "a.txt").write_text("new")
    assert not old.exists() and mine.exists() and (out / "a.txt").read_text() == "new"


def test_ftsmc_plot_of_a_run_with_huge_or_infinite_values_draws_the_rest_and_says_so(tmp_path, capsys):
    """Item 18: ftsmc plot of a run with huge or infinite values ended in a matplotlib traceback."""
    import warnings

    from ftsmc.cli import main

    ur5 = ftsmc.load_robot("ur5")
    res = ftsmc.simulate(ur5, ftsmc.ANFNFSMC(ur5), ftsmc.Constant((0.1,) * 6), [0.0] * 6, T=0.05, dt=1e-3)
    res.tau[5:10, 1] = np.inf
    res.tau[20, 2] = 1e308
    res.e[30, 0] = np.nan
    run = res.save(tmp_path / "run.npz")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["plot", str(run), "--out", str(tmp_path / "fig.png")]) == 0
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    from ftsmc.viz.plots import plot_runs

    fig = plot_runs({"run": res})
    texts = [t.get_text() for a in fig.axes for t in a.texts]
    assert any("5 non-finite or huge sample(s) not drawn" in t for t in texts)


def test_a_command_logged_to_a_file_draws_no_progress_bar(tmp_path):
    """Item 22: a non-TTY log kept a frozen `0%| | 0/20000` bar before "wrote …"."""
    import subprocess
    import sys

    log = tmp_path / "log.txt"
    with open(log, "w") as fh:
        proc = subprocess.run([sys.executable, "-m", "ftsmc.cli", "simulate", "--robot", "ur5", "--T", "0.2", "--dt",
                               "1e-3", "--out", str(tmp_path / "o")], stdout=fh, stderr=subprocess.STDOUT)  # fmt: skip
    assert proc.returncode == 0
    text = log.read_text()
    assert "wrote " in text and "%|" not in text and "it/s" not in text


def test_ftsmc_plot_says_which_run_broke_a_limit_and_keeps_the_legend_off_the_panels():
    """Item 22: a limit annotation did not say which run broke it; the legend sat over the panels."""
    from ftsmc.viz.plots import plot_runs

    ur5 = ftsmc.load_robot("ur5")
    a = ftsmc.simulate(ur5, ftsmc.ANFNFSMC(ur5), ftsmc.Constant((0.1,) * 6), [0.0] * 6, T=0.05, dt=1e-3)
    b = ftsmc.simulate(ur5, ftsmc.ANFNFSMC(ur5), ftsmc.Constant((0.1,) * 6), [0.0] * 6, T=0.05, dt=1e-3)
    b.dq[10, 0] = 10.0  # beyond the UR5's 3.15 rad/s
    fig = plot_runs({"calm": a, "wild": b})
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert any(t.startswith("wild: peak 10 > limit") for t in texts), texts
    assert fig.legends and not any(ax.get_legend() for ax in fig.axes)


def test_exported_law_control_names_a_bad_argument(tmp_path):
    """Item 18: law.control('zero', …) raised a TypeError from deep inside."""
    from ftsmc.export import ExportedLaw, export

    export("computed_torque", tmp_path / "law")
    law = ExportedLaw(tmp_path / "law")
    z = np.zeros(law.nv)
    with pytest.raises(TypeError, match=r"t must be a time \[s\] \(a number\); got str 'zero'"):
        law.control("zero", z, z, z, z, z)
    with pytest.raises(TypeError, match=r"dq must be 2 real numbers; got str 'fast'"):
        law.control(0.0, z, "fast", z, z, z)


def test_a_journal_of_the_same_names_over_another_range_is_refused_in_one_line(tmp_path, capsys):
    """Item 19: deleting tune.json beside a journal of another space gave Optuna's "Cannot set different log
    configuration" traceback."""
    from ftsmc.cli import main

    base = ["tune", "--arm", "two_link", "--controller", "computed_torque", "--budget", "2", "--T", "0.2", "--dt",
            "2e-3", "--validate-dt", "1e-3", "--cases", "nominal", "--heldout", "none", "--workers", "1", "--out",
            str(tmp_path / "t"), "--no-progress"]  # fmt: skip
    assert main(base) == 0
    (tmp_path / "t" / "tune.json").unlink()
    capsys.readouterr()
    assert main([*base, "--space", "kp=1:5"]) == 2
    err = capsys.readouterr().err
    assert "holds a study that searched kp in [1, 10000] (log), not this tune's [1, 5] (linear)" in err
    assert "Traceback" not in err


def test_a_chromium_that_dies_is_named_and_a_still_tried_once_more(tmp_path, monkeypatch, capsys):
    """Item 19: ftsmc replay --still exited 141 with no message when Chromium died (its pipe's BrokenPipeError was
    taken for a closed stdout)."""
    from ftsmc.cli import main

    dying = tmp_path / "chromium"
    count = tmp_path / "starts"
    dying.write_text(f"#!/bin/sh\necho started >> {count}\nexit 3\n")
    dying.chmod(0o755)
    monkeypatch.setenv("FTSMC_CHROMIUM", str(dying))
    ur5 = ftsmc.load_robot("ur5")
    run = ftsmc.simulate(ur5, ftsmc.ANFNFSMC(ur5), ftsmc.Constant((0.1,) * 6), [0.0] * 6, T=0.05,
                         dt=1e-3).save(tmp_path / "run.npz")  # fmt: skip
    code = main(["replay", str(run), "--still", str(tmp_path / "s.png"), "--at", "0.01"])
    err = capsys.readouterr().err
    assert code == 2 and "Chromium exited while rendering" in err and "tried again" in err, (code, err)
    assert count.read_text().count("started") == 2 and not (tmp_path / "s.png").exists()


def test_the_c_apis_destroy_called_twice_frees_nothing_twice(tmp_path):
    """Item 13: ftsmc_law_destroy called twice aborted with a double free. Run in a child process: an abort there
    is the failure, not this test process's."""
    import subprocess
    import sys

    from ftsmc.export import export

    export("computed_torque", tmp_path / "law")
    code = (
        "import ctypes\n"
        "from ftsmc.export import ExportedLaw\n"
        f"law = ExportedLaw({str(tmp_path / 'law')!r})\n"
        "h = ctypes.c_void_p()\n"
        f"assert law._lib.ftsmc_law_create({str(tmp_path / 'law' / 'model.txt')!r}.encode(), ctypes.byref(h)) == 0\n"
        "law._lib.ftsmc_law_destroy(h)\n"
        "law._lib.ftsmc_law_destroy(h)\n"
        "law._lib.ftsmc_law_destroy(ctypes.c_void_p(12345))\n"
        "law._lib.ftsmc_law_destroy(None)\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_errors_on_a_read_only_folder_name_the_output_not_a_temporary_file(tmp_path):
    """Item 18: errors named temporary files (`ro/.p.png.PID-….tmp`) instead of --out / --html. A read-only
    file system in a mount namespace of the child only (root passes a folder's permissions)."""
    import shutil
    import subprocess
    import sys

    if shutil.which("unshare") is None:
        pytest.skip("no unshare")
    ur5 = ftsmc.load_robot("ur5")
    run = ftsmc.simulate(ur5, ftsmc.ANFNFSMC(ur5), ftsmc.Constant((0.1,) * 6), [0.0] * 6, T=0.05,
                         dt=1e-3).save(tmp_path / "run.npz")  # fmt: skip
    ro = tmp_path / "ro"
    ro.mkdir()
    cli = f"{sys.executable} -m ftsmc.cli"
    script = (f"mount -t tmpfs -o ro none {ro} && {cli} plot {run} --out {ro}/p.png; "
              f"{cli} replay {run} --html {ro}/g.html; true")  # fmt: skip
    proc = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c", script], capture_output=True,
                          text=True)  # fmt: skip
    if "mount:" in proc.stderr or "unshare:" in proc.stderr:
        pytest.skip(f"no mount namespace here: {proc.stderr.strip()[:200]}")
    assert f"ftsmc: error: Read-only file system: {ro}/p.png" in proc.stderr
    assert f"ftsmc: error: Read-only file system: {ro}/g.html" in proc.stderr
    assert ".tmp" not in proc.stderr


@pytest.mark.parametrize(
    "flag, key, value", [("--sensing", "lipschitz", "150"), ("--encoder-counts", "encoder_counts", "4096")]
)
def test_each_overridable_sensing_field_the_flag_wins_and_says_so(tmp_path, capsys, flag, key, value):
    """Item 12, a test per overridable field: a params file's [sensing] value under a flag of the same field."""
    from ftsmc.cli import main

    best = tmp_path / "best.toml"
    best.write_text('controller = "anfnfsmc"\n[params]\nc1 = 1.0\n[sensing]\nvelocity = "fixed_time"\n'
                    "lipschitz = 300.0\nencoder_counts = 16384\n")  # fmt: skip
    given = [flag, f"{key}={value}"] if flag == "--sensing" else [flag, value]
    out = tmp_path / "run"
    assert main(["simulate", "--params-file", str(best), "--velocity", "fixed_time", *given, "--control-period",
                 "1e-3", "--T", "0.05", "--out", str(out), "--no-progress"]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert f"overrides the tuned {key}" in err
    assert float(ftsmc.Scenario.load(out / "scenario.toml").sensing[key]) == float(value)
