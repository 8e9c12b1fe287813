"""The robustness benchmark: its scenarios follow one gain rule, its table and figures come from
the runs, and `ftsmc compare --quick` runs end to end."""

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ftsmc
from ftsmc import compare as cmp

ROOT = Path(__file__).resolve().parents[1]


def test_one_gain_rule_for_every_arm_and_case():
    scns = cmp.scenarios(["two_link", "panda"], ["nominal", "friction", "delay 2 ms"])
    assert len(scns) == 2 * 3 * len(cmp.GAINS)
    by_ctrl = {}
    for s in scns:
        arm, case, label = s.name.split(" | ")
        by_ctrl.setdefault(label, set()).add((s.controller, tuple(sorted(s.params.items()))))
    assert all(len(v) == 1 for v in by_ctrl.values()), by_ctrl  # the same law and gains everywhere
    panda = ftsmc.load_robot("panda")
    home = panda.home()
    lim = panda.limits()
    assert np.all(home - 0.25 > np.array(lim["lower"])) and np.all(home + 0.25 < np.array(lim["upper"]))
    fric = next(s for s in scns if s.name.startswith("panda | friction"))
    assert fric.friction["coulomb"] == pytest.approx([0.02 * e for e in lim["effort"]])  # 2 % of each motor
    assert cmp.torque_scale(ftsmc.load_robot("two_link")) == [50.0, 50.0]  # no real effort limit: the default
    with pytest.raises(ftsmc.ParameterError, match="cases must name cases of nominal; "):
        cmp.scenarios(["two_link"], ["windy"])


def test_the_friction_cases_are_smoothed_where_the_step_would_not_resolve_them():
    """The friction's smoothing is 0.01 rad/s, or wider where a joint needs it for RK4 at compare's step:
    each joint's slope over its inertia times dt at most half of RK4's limit (0.9 of it where the viscous
    part takes half), the verdict's stiff_friction silent; the bare xArm7's wrist (1.4e-4 kg·m², no rotor
    inertia) needs it, the two-link arm and the xArm7 with its motors do not."""
    from ftsmc.verdict import RK4_STABILITY

    for arm, widened in (("two_link", False), ("xarm7_bare", True), ("xarm7", False)):
        for case in ("friction", "friction + ZOH 1 kHz"):
            (s,) = cmp.scenarios([arm], [case], {"ct": ("computed_torque", {})})
            sm = s.friction["smoothing"]
            assert sm >= cmp.FRICTION_SMOOTHING
            r = s.replace(T=10 * s.dt).run()
            ratio = np.array(r.meta["friction_step"])
            assert ratio.max() <= 0.9 * RK4_STABILITY * (1 + 1e-9)
            assert not [w for w in r.warnings if w["kind"] == "stiff_friction"]
            if case == "friction":
                assert (sm > cmp.FRICTION_SMOOTHING) == widened
                if widened:  # the joint that asked for it sits at the bound
                    assert ratio.max() == pytest.approx(0.5 * RK4_STABILITY, rel=1e-9)


def test_compare_writes_a_table_and_figures_from_its_runs(tmp_path):
    plugin = str(ROOT / "examples" / "slotine_li.py")
    ftsmc.controllers.load_plugin(plugin)
    ctrls = {k: cmp.GAINS[k] for k in ("ANFNFSMC (paper)", "computed torque")}
    ctrls["slotine_li"] = ("slotine_li", {})  # a user's law beside the others
    rows = cmp.compare(
        tmp_path,
        arms=["two_link"],
        cases=["nominal", "impact 30 %, 20 ms"],
        controllers=ctrls,
        T=1.0,
        dt=1e-3,
        workers=1,
        progress=False,
        plugins=[plugin],
    )
    assert len(rows) == 6 and all(r["status"] == "ok" for r in rows)
    with open(tmp_path / "compare.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [r["controller"] for r in table] == [r["controller"] for r in rows]
    # the figures of the table are the runs' own: recompute one from its saved run
    r = rows[0]
    res = ftsmc.Result.load(tmp_path / "sweep" / "runs" / f"{r['run_id']}.npz")
    late = res.e[res.t >= 0.5]
    assert r["rms_error_late_rad"] == pytest.approx(np.sqrt(np.mean(late**2)), rel=1e-12)
    assert r["iae"] == pytest.approx(sum(res.metrics().iae), rel=1e-12)
    # the impact changes every law's error; the heat map and the hardest case's curves exist
    hit = {x["controller"]: x["rms_error_late_rad"] for x in rows if x["case"].startswith("impact")}
    calm = {x["controller"]: x["rms_error_late_rad"] for x in rows if x["case"] == "nominal"}
    assert all(hit[k] != calm[k] for k in hit)
    for name in ("heatmap_two_link.png", "worst_two_link.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (tmp_path / name).stat().st_size > 5000
    assert "| slotine_li |" in (tmp_path / "compare.md").read_text()


def test_compare_quick_from_the_command_line(tmp_path):
    p = subprocess.run(
        [sys.executable, "-m", "ftsmc.cli", "compare", "--quick", "--out", str(tmp_path), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert f"{2 * 4 * len(cmp.GAINS)} runs (0 failed)" in p.stdout and "**ur5**: RMS tracking error" in p.stdout
    assert {f.name for f in tmp_path.iterdir()} >= {
        "compare.csv",
        "compare.md",
        "heatmap_ur5.png",
        "worst_two_link.png",
        "sweep",
    }


def test_compare_runs_on_a_dask_cluster_with_the_same_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    kw = dict(
        arms=["two_link"],
        cases=["nominal", "friction"],
        controllers={k: cmp.GAINS[k] for k in ("ANFNFSMC (paper)", "Controller 3")},
        T=0.5,
        dt=1e-3,
        progress=False,
        figures=False,
    )
    local = cmp.compare(tmp_path / "local", workers=1, **kw)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None, silence_logs=40
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        remote = cmp.compare(tmp_path / "dask", executor=client.get_executor(), **kw)
    assert remote == local and len(local) == 4
    assert (tmp_path / "dask" / "compare.csv").read_text() == (tmp_path / "local" / "compare.csv").read_text()


def test_the_readme_block_is_regenerated_from_the_rows(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# x\n\n<!-- compare:begin -->\nold\n<!-- compare:end -->\ntail\n")
    ctrls = {k: cmp.GAINS[k] for k in ("ANFNFSMC (paper)", "NFNFSMC")}
    rows = cmp.compare(
        tmp_path / "out",
        arms=["two_link"],
        cases=["nominal", "noise"],
        controllers=ctrls,
        T=0.5,
        dt=1e-3,
        workers=1,
        progress=False,
    )
    cmp.update_readme(readme, rows, tmp_path / "out", "ftsmc compare --readme README.md", 12.0)
    text = readme.read_text()
    assert "old" not in text and text.endswith("<!-- compare:end -->\ntail\n")
    assert "Regenerated by `ftsmc compare --readme README.md` (4 runs in 0.2 min" in text
    assert "| ANFNFSMC (paper) |" in text and "**two_link**: smallest median error: " in text
    assert (tmp_path / "compare" / "heatmap_two_link.png").is_file()  # beside the page
    # the CLI checks the markers before it runs anything
    bad = tmp_path / "NOMARK.md"
    bad.write_text("# nothing\n")
    p = subprocess.run(
        [sys.executable, "-m", "ftsmc.cli", "compare", "--quick", "--out", str(tmp_path / "o2"), "--readme", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.returncode == 2 and "has no '<!-- compare:begin -->' … '<!-- compare:end -->' markers" in p.stderr
    assert not (tmp_path / "o2").exists()


def test_a_urdf_arm_is_labelled_by_its_name_not_its_path():
    from pathlib import Path

    import ftsmc
    from ftsmc import compare as cmp

    urdf = str(Path(ftsmc.robots.__file__).resolve().parents[3] / "robots" / "two_link" / "two_link.urdf")
    s = cmp.scenarios([urdf], ["nominal"], {"x": ("anfnfsmc", {})})[0]
    assert s.name == "two_link | nominal | x" and cmp.arm_label("panda") == "panda"


def test_a_heat_map_of_one_case_lays_out_without_a_warning(tmp_path):
    """Issue 36, 7: compare --cases nominal printed matplotlib's 'Tight layout not applied'."""
    import warnings

    rows = [
        {"arm": "ur5", "case": "nominal", "controller": label, "status": "ok", "rms_error_late_rad": 1e-3}
        for label in cmp.GAINS
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cmp._heatmap(rows, "ur5", tmp_path / "h.png")
    assert (tmp_path / "h.png").stat().st_size > 1000


def test_a_cells_mark_names_the_limit_and_the_joint():
    """Issue 36: a cell's `!` did not say which limit; it now names each limit by letter and the joint by number
    (the arm's joint order), with a legend under the table, and compare.csv holds the marks."""
    joints = ["joint_1", "joint_2", "joint_7"]
    warned = "chattering:joint_1; torque_saturated:joint_2; velocity_limit:joint_7; not_settled:joint_1"
    assert cmp.limit_marks(warned, joints) == "!e2,v3"
    assert cmp.limit_marks("position_limit:j; adaptive_runaway:a0_hat; adaptive_runaway:a1_hat_2", joints) == "!qj,a"
    assert cmp.limit_marks("chattering:joint_1; not_settled:joint_2", joints) == ""
    row = {"status": "ok", "rms_error_late_rad": 1.234e-4, "saturated_share": 0.0, "warnings": warned}
    assert cmp.cell(row, joints) == "1.23e-04 !e2,v3 ~"
    assert cmp.cell({**row, "limits": "!v7"}) == "1.23e-04 !v7 ~"  # compare's rows carry their marks
    rows = [{"arm": "a", "case": "nominal", "controller": "x", **row, "limits": "!e2,v3"}]
    md = cmp.markdown(rows)
    assert "| x | 1.23e-04 !e2,v3 ~ |" in md and cmp.LIMIT_LEGEND in md


def test_compare_csv_names_each_runs_limits(tmp_path):
    rows = cmp.compare(
        tmp_path,
        arms=["ur5"],
        cases=["nominal"],
        controllers={"computed torque": cmp.GAINS["computed torque"]},
        T=0.3,
        dt=1e-3,
        workers=1,
        progress=False,
        figures=False,
    )
    (r,) = rows
    with open(tmp_path / "compare.csv") as fh:
        (saved,) = list(csv.DictReader(fh))
    assert saved["limits"] == r["limits"] == cmp.limit_marks(r["warnings"], ftsmc.load_robot("ur5").joint_names)


def test_the_robustness_set_holds_the_start_and_the_model():
    """Issue 36: gains were tuned from one start 0.05 rad off and for one exact plant. The tune's default
    robustness set gains a start 0.3 rad off and the plant's rotor inertia ×0.5 and ×2 and damping ×2 (the
    plant's alone: the nominal model keeps the description's), its held-out set three more."""
    scns = {
        s.name.split(" | ")[1]: s
        for s in cmp.scenarios(
            ["panda"], list(cmp.ROBUSTNESS_CASES + cmp.HELDOUT_ROBUSTNESS_CASES), {"ct": cmp.GAINS["computed torque"]}
        )
    }
    robot = ftsmc.load_robot("panda")
    home = robot.home()
    assert np.allclose(scns["start 0.3 rad above"].q0, robot.within_limits(home + 0.3))
    assert np.allclose(scns["start 0.3 rad below"].q0, robot.within_limits(home - 0.3))
    alternating = robot.within_limits(home + 0.2 * np.array([1, -1, 1, -1, 1, -1, 1]))
    assert np.allclose(scns["start 0.2 rad, alternating"].q0, alternating)
    for case, scale in (("rotor inertia × 0.5", 0.5), ("rotor inertia × 2", 2.0)):
        plant, nominal = scns[case].robots()
        assert np.allclose(plant.armature, scale * robot.armature) and np.allclose(nominal.armature, robot.armature)
    plant, nominal = scns["damping × 2"].robots()
    assert np.allclose(plant.damping, 2 * robot.damping) and np.allclose(nominal.damping, robot.damping)
    plant, _ = scns["friction × 2, 1 kg payload"].robots()
    assert np.allclose(plant.coulomb_friction, 2 * robot.coulomb_friction)
    assert plant.total_mass() == pytest.approx(robot.total_mass() + 1.0)
