"""``ftsmc export``: a law leaves Python as a C library made from its one definition.

Checked here: for every built-in law and the example plug-in (examples/slotine_li.py) on the two-link arm, the
UR5, the Panda and the xArm7, the library called from C (a program with no Python in its process) and from
Python gives Controller.step's numbers to 1e-12 relative on 10⁴ random states, and a closed-loop run through
ExportedLaw ends within 1e-9 rad of the run with the built-in law; no heap call during 10⁵ steps (a counting
malloc shim preloaded); the safety layer's clipping, rate limit, safe torque and errors; and the refusals.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ftsmc
from ftsmc.controllers import REGISTRY, load_plugin
from ftsmc.errors import ParameterError, UnknownNameError
from ftsmc.export import ExportedLaw, ExportError, check_against, export
from ftsmc.export.native import ALLOWED_SYMBOLS

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "export"
PLUGIN = str(ROOT / "examples" / "slotine_li.py")
ARMS = ["two_link", "ur5", "panda", "xarm7"]
BUILTIN = ["anfnfsmc", "nfnfsmc", "controller1", "controller2", "controller3", "computed_torque"]
#: per law, parameters that reach its other branches on the arms (the tuned kind of ANFNFSMC)
VARIANTS = {"anfnfsmc_torque": ("anfnfsmc", {"adaptation": "torque", "integral_rate": 5.0, "boundary_layer": 0.01})}

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")


def _cc() -> str:
    return os.environ.get("CC") or "cc"


@pytest.fixture(scope="session")
def export_root(tmp_path_factory):
    return tmp_path_factory.mktemp("exports")


@pytest.fixture(scope="session")
def exported(export_root):
    """``exported(kind, arm, **params)``: the export folder of that law on that arm (made once a session)."""
    load_plugin(PLUGIN)
    made: dict = {}

    def get(name: str, arm: str):
        key = (name, arm)
        if key not in made:
            kind, params = VARIANTS.get(name, (name, {}))
            out = export_root / f"{name}-{arm}"
            plugins = [PLUGIN] if kind == "slotine_li" else []
            export(kind, out, arm=arm, params=params, plugins=plugins, checks=200)
            made[key] = out
        return made[key]

    return get


@pytest.fixture(scope="session")
def driver(export_root, exported):
    """tests/data/export/law_driver.c built against an export (any: the header is the same), linked per run."""
    return DATA / "law_driver.c"


def _build(src: Path, folder: Path, exe: Path) -> Path:
    """``src`` compiled and linked against the export ``folder``'s library into ``exe``."""
    subprocess.run(
        [_cc(), "-std=c11", "-O2", str(src), "-I", str(folder / "include"), "-L", str(folder / "lib"), "-lftsmc_law",
         f"-Wl,-rpath,{folder / 'lib'}", "-lm", "-o", str(exe)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    return exe


def _no_python_env() -> dict[str, str]:
    return {"PATH": "/usr/bin:/bin", "LC_ALL": "C"}


def _controller(name: str, arm: str) -> ftsmc.Controller:
    kind, params = VARIANTS.get(name, (name, {}))
    return REGISTRY[kind](ftsmc.load_robot(arm, nominal=True), **params)


LAWS = BUILTIN + ["slotine_li", "anfnfsmc_torque"]


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("name", LAWS)
def test_exported_library_equals_controller_step_from_c_and_python(name, arm, exported, driver, tmp_path):
    folder = exported(name, arm)
    ctrl = _controller(name, arm)
    law = ExportedLaw(folder)
    # from Python (ctypes): 10⁴ random states
    found = check_against(ctrl, law, count=10_000, seed=1)
    assert found["max_rel_diff"] <= 1e-12, found
    assert found["finite_states"] >= 9_000
    # from C, in a process with no Python: the same states through law_driver eval
    from ftsmc.export import _random_inputs

    t, Y, R = _random_inputs(ctrl, np.random.default_rng(2), 10_000)
    rows = np.concatenate([t[:, None], Y, R.reshape(len(t), -1)], axis=1)
    (tmp_path / "in.bin").write_bytes(np.ascontiguousarray(rows).tobytes())
    exe = _build(driver, folder, tmp_path / "law_driver")
    assert b"libpython" not in subprocess.run(["ldd", str(exe)], capture_output=True).stdout
    proc = subprocess.run(
        [str(exe), "eval", str(folder / "model.txt"), str(tmp_path / "in.bin"), str(tmp_path / "out.bin")],
        capture_output=True, text=True, env=_no_python_env(), check=True,
    )  # fmt: skip
    assert json.loads(proc.stdout)["rows"] == 10_000
    got = np.frombuffer((tmp_path / "out.bin").read_bytes()).reshape(10_000, -1)
    want = np.stack([ctrl.step(float(t[k]), Y[k], R[k]).copy() for k in range(10_000)])
    ok = np.isfinite(want)
    assert np.array_equal(ok, np.isfinite(got))
    rel = np.abs(got[ok] - want[ok]) / np.maximum(1.0, np.abs(want[ok]))
    assert rel.max() <= 1e-12


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("name", LAWS)
def test_closed_loop_through_the_exported_law_matches_the_built_in_law(name, arm, exported):
    folder = exported(name, arm)
    plant = ftsmc.load_robot(arm)
    ctrl = _controller(name, arm)
    law = ExportedLaw(folder)
    n = plant.nv
    q0 = np.full(n, 0.05)
    ref = ftsmc.Constant(q0 + 0.1)
    kw = dict(q0=q0, T=0.2, dt=1e-3, torque_limit="urdf" if arm != "two_link" else None)
    a = ftsmc.simulate(plant, ctrl, ref, **kw)
    b = ftsmc.simulate(plant, law, ref, **kw)
    assert a.q.shape == b.q.shape
    assert np.max(np.abs(a.q - b.q)) <= 1e-9
    assert np.max(np.abs(a.tau - b.tau)) <= 1e-9 * max(1.0, np.max(np.abs(a.tau)))


def test_no_heap_call_during_1e5_steps(exported, driver, tmp_path):
    folder = exported("anfnfsmc", "panda")
    exe = _build(driver, folder, tmp_path / "law_driver")
    shim = tmp_path / "count_alloc.so"
    subprocess.run([_cc(), "-shared", "-fPIC", "-O2", str(DATA / "count_alloc.c"), "-o", str(shim)], check=True)
    env = _no_python_env() | {"LD_PRELOAD": str(shim)}
    out = json.loads(
        subprocess.run(
            [str(exe), "steps", str(folder / "model.txt"), "100000"],
            capture_output=True,
            text=True,
            env=env,
            check=True,
        ).stdout  # fmt: skip
    )
    assert out["counted"] == 1 and out["steps"] == 100_000 and out["errors"] == 0
    assert out["alloc_calls"] == 0
    # the shim counts what it should: create allocates (a run without the loop's own calls would be 0 anyway)
    assert subprocess.run([str(exe)], capture_output=True, env=env).returncode == 2


def test_the_shipped_c_example_builds_and_runs_without_python(exported, tmp_path):
    folder = exported("anfnfsmc", "ur5")
    exe = _build(folder / "example" / "example.c", folder, tmp_path / "example")
    proc = subprocess.run([str(exe), str(folder / "model.txt"), "2000"], capture_output=True, text=True,
                          env=_no_python_env(), check=True)  # fmt: skip
    line = json.loads(proc.stdout)
    assert line["law"]["law"]["kind"] == "anfnfsmc" and line["steps"] == 2000 and line["errors"] == 0
    assert 0 < line["latency_us"]["p50"] <= line["latency_us"]["p99"] <= line["latency_us"]["max"]
    assert len(line["tau_last"]) == 6 and all(np.isfinite(line["tau_last"]))
    # its demo state converges as a tracking arm's would: no joint ends at its effort limit (round 5, 22)
    assert line["flags_seen"] & 1 == 0 and "decaying" in line["state"]
    # paced at 1 kHz: 200 steps take at least 0.2 s (each waits for its deadline); overruns are counted
    import time

    t0 = time.perf_counter()
    paced = subprocess.run([str(exe), str(folder / "model.txt"), "200", "1e-3", "paced"], capture_output=True,
                           text=True, env=_no_python_env(), check=True)  # fmt: skip
    assert time.perf_counter() - t0 >= 0.199
    line = json.loads(paced.stdout)
    assert line["paced"] is True and 0 <= line["overruns"] <= 200 and line["errors"] == 0


@pytest.mark.skipif(shutil.which("cmake") is None, reason="no cmake")
def test_find_package_builds_the_example(exported, tmp_path):
    folder = exported("computed_torque", "two_link")
    build = tmp_path / "build"
    subprocess.run(["cmake", "-S", str(folder / "example"), "-B", str(build), f"-DCMAKE_PREFIX_PATH={folder}"],
                   check=True, capture_output=True)  # fmt: skip
    subprocess.run(["cmake", "--build", str(build)], check=True, capture_output=True)
    proc = subprocess.run([str(build / "example"), str(folder / "model.txt"), "100"], capture_output=True, text=True,
                          check=True)  # fmt: skip
    assert json.loads(proc.stdout)["law"]["law"]["kind"] == "computed_torque"


def test_manifest_says_what_was_exported_and_checked(exported):
    folder = exported("anfnfsmc", "xarm7")
    m = json.loads((folder / "manifest.json").read_text())
    assert m["law"]["kind"] == "anfnfsmc" and m["arm"]["nv"] == 7 and m["abi_version"] == 1
    assert m["ftsmc_version"] == ftsmc.__version__
    assert m["checks"]["against_controller_step"]["max_rel_diff"] <= 1e-12
    assert m["target"]["cpu"] and m["target"]["triple"].startswith(("x86_64", "aarch64"))
    assert set(m["target"]["needs"]) <= ALLOWED_SYMBOLS
    assert "alpha1" in m["law"]["settable"] and "r1" not in m["law"]["settable"]  # r1 has derived values
    for f in m["files"]:
        assert (folder / f).is_file(), f
    text = (folder / "model.txt").read_text()
    import hashlib

    assert hashlib.sha256(text.encode()).hexdigest() == m["arm"]["model_sha256"]


def test_safety_layer(exported):
    folder = exported("computed_torque", "ur5")
    law = ExportedLaw(folder)
    n = law.nv
    effort = np.array(law.manifest["arm"]["effort_limits"], dtype=float)
    q, dq, z = np.zeros(n), np.zeros(n), np.zeros(n)
    # a large error: every torque clipped at its effort limit
    tau, status, flags = law.control(0.0, q, dq, z + 3.0, z, z)
    assert status == 0 and "torque_clipped" in flags
    assert np.all(np.abs(tau) <= effort + 1e-12) and np.any(np.isclose(np.abs(tau), effort))
    # non-finite input: error code, the last good torque
    bad = q.copy()
    bad[2] = np.nan
    tau2, status, flags = law.control(1e-3, bad, dq, z + 3.0, z, z)
    assert status == 4 and flags == ["safe_torque"] and np.array_equal(tau2, tau)
    # time must increase
    _, status, _ = law.control(0.0, q, dq, z + 3.0, z, z)
    assert status == 5
    # the torque-rate limit from zero after a reset: at most rate × period per joint at the first step
    law.reset()
    law.set_rate_limit(1000.0)
    tau3, status, flags = law.control(0.0, q, dq, z + 3.0, z, z)
    assert status == 0 and "rate_limited" in flags and np.all(np.abs(tau3) <= 1000.0 * 1e-3 + 1e-12)
    tau4, status, _ = law.control(2e-3, q, dq, z + 3.0, z, z)
    assert np.all(np.abs(tau4 - tau3) <= 1000.0 * 2e-3 + 1e-12)
    with pytest.raises(ParameterError, match="rate"):
        law.set_rate_limit(-1.0)


def test_states_are_held_and_integrated_at_the_call_period(exported):
    folder = exported("anfnfsmc", "two_link")
    law = ExportedLaw(folder)
    ctrl = _controller("anfnfsmc", "two_link")
    q, dq = np.array([0.3, -0.2]), np.zeros(2)
    ref = (np.zeros(2), np.zeros(2), np.zeros(2))
    x0 = ctrl.initial_state(0.0, q, dq, ref)
    _, status, _ = law.control(0.0, q, dq, *ref)
    x, s = law.state()
    assert status == 0 and np.array_equal(x, x0)
    out = ctrl.step(0.0, np.concatenate([q, dq, x0]), np.stack(ref)).copy()
    assert np.allclose(s, out[2:4], rtol=0, atol=0)
    law.control(2e-3, q, dq, *ref)  # the states advance by 2 ms at the first step's rates (zero-order hold)
    x1, _ = law.state()
    assert np.allclose(x1, x0 + 2e-3 * out[4:], rtol=1e-15, atol=1e-15)
    lo, hi = ctrl.state_bounds()
    assert np.all(lo == 0) and np.all(np.isinf(hi))
    # states set by the caller: the next step (at any t) evaluates at them, the one after advances from there
    law.set_state([1.0, 2.0, 3.0])
    law.control(0.5, q, dq, *ref)
    x2, _ = law.state()
    assert np.array_equal(x2, [1.0, 2.0, 3.0])
    rates = ctrl.step(0.5, np.concatenate([q, dq, x2]), np.stack(ref)).copy()[4:]
    law.control(0.501, q, dq, *ref)
    assert np.allclose(law.state()[0], x2 + 1e-3 * rates, rtol=1e-14, atol=1e-15)
    with pytest.raises(ParameterError, match="state bounds"):
        law.set_state([-1.0, 0.0, 0.0])  # an adaptive bound below 0


def test_set_param_only_where_no_value_is_derived(exported):
    law = ExportedLaw(exported("anfnfsmc", "two_link"))
    law.set_param("alpha2", 3.0)
    assert law.params["alpha2"] == 3.0
    with pytest.raises(ParameterError, match="set after export"):
        law.set_param("r1", 2.5)
    with pytest.raises(ParameterError, match="alpha2"):
        law.set_param("alpha2", -1.0)


def test_a_model_file_of_another_arm_is_refused(exported, tmp_path):
    a, b = exported("computed_torque", "ur5"), exported("computed_torque", "panda")
    mixed = tmp_path / "mixed"
    shutil.copytree(a, mixed)
    shutil.copyfile(b / "model.txt", mixed / "model.txt")
    with pytest.raises(ExportError, match="not the arm the law was exported for"):
        ExportedLaw(mixed)


def test_exported_law_is_a_controller_for_batches_and_process_pools(exported):
    import pickle

    law = ExportedLaw(exported("controller2", "two_link"))
    again = pickle.loads(pickle.dumps(law))
    assert again.path == law.path and again.kind == "controller2"
    plant = ftsmc.paper_two_link(nominal=False)
    runs = ftsmc.simulate_batch(plant, [law, again], ftsmc.Constant([0.2, 0.1]), q0s=[[0.0, 0.0], [0.1, 0.0]], T=0.1,
                                dt=1e-3)  # fmt: skip
    assert len(runs) == 2 and all(np.all(np.isfinite(r.q)) for r in runs)


# ----------------------------------------------------------------------------- refusals
def test_a_kernel_that_allocates_is_refused_naming_what_it_calls(tmp_path):
    plugin = tmp_path / "heap_law.py"
    plugin.write_text(
        "from dataclasses import dataclass\nimport numpy as np\nfrom numba import njit\n"
        "from ftsmc.controllers import JIT, Controller, Params, gain\n\n"
        "@dataclass(frozen=True)\nclass HeapParams(Params):\n    k: float = gain(5.0)\n\n"
        "@njit(**JIT)\ndef heap_kernel(t, y, r, p, m, out):\n    n = r.shape[1]\n    e = np.empty(n)\n"
        "    for i in range(n):\n        e[i] = y[i] - r[0, i]\n        out[i] = -p[0] * e[i]\n"
        "        out[n + i] = e[i]\n\n"
        "class HeapLaw(Controller):\n    kind = 'heap_law'\n    Params = HeapParams\n    kernel = heap_kernel\n"
        "    form = 'torque'\n"
    )
    with pytest.raises(ExportError, match=r"allocates on the heap .*NRT_MemInfo_alloc"):
        export("heap_law", tmp_path / "out", plugins=[str(plugin)])
    assert not (tmp_path / "out").exists()


def test_refusals_name_the_parameter(tmp_path):
    with pytest.raises(UnknownNameError, match="python"):
        export("python", tmp_path / "o")
    with pytest.raises(UnknownNameError, match="target"):
        export("anfnfsmc", tmp_path / "o", target="pentium")
    with pytest.raises(ParameterError, match="period"):
        export("anfnfsmc", tmp_path / "o", period=0.0)
    best = tmp_path / "best.toml"
    best.write_text('controller = "controller1"\n[params]\nell1 = 2.0\n')
    with pytest.raises(ParameterError, match="params_file"):
        export("anfnfsmc", tmp_path / "o", params_file=best)
    assert not (tmp_path / "o").exists()


def test_cli_export_from_a_tune_best_toml(tmp_path):
    best = tmp_path / "best.toml"
    best.write_text('controller = "anfnfsmc"\n[params]\nalpha1 = 2.0\nadaptation = "torque"\n')
    out = tmp_path / "law"
    proc = subprocess.run(
        [sys.executable, "-m", "ftsmc.cli", "export", "--controller", "anfnfsmc", "--params-file", str(best),
         "--arm", "ur5", "--out", str(out)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "checked against Controller.step on 1000 random states" in proc.stdout
    m = json.loads((out / "manifest.json").read_text())
    assert m["law"]["params"]["alpha1"] == 2.0 and m["law"]["params"]["adaptation"] == "torque"
    proc = subprocess.run(
        [sys.executable, "-m", "ftsmc.cli", "export", "--controller", "anfnfsmc", "--out", str(out), "--target", "p4"],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2 and "target" in proc.stderr and "x86-64-v3" in proc.stderr


def test_a_scenario_runs_an_export_folder_checked_against_its_robot(exported, tmp_path):
    folder = exported("anfnfsmc", "two_link")
    shutil.copytree(folder, tmp_path / "law")
    (tmp_path / "s.toml").write_text('export = "law"\nT = 0.2\ndt = 1e-3\n')
    scn = ftsmc.Scenario.load(tmp_path / "s.toml")
    assert scn.export == str(tmp_path / "law")
    a = scn.run()
    b = ftsmc.Scenario(T=0.2, dt=1e-3).run()
    assert np.max(np.abs(a.q - b.q)) <= 1e-9
    with pytest.raises(ftsmc.ScenarioError, match=r"exported for 'two_link'.*robot 'ur5'"):
        ftsmc.Scenario(export=str(tmp_path / "law"), robot="ur5", T=0.2, dt=1e-3).build()
    with pytest.raises(ftsmc.ScenarioError, match="holds a 'anfnfsmc' law; set controller"):
        ftsmc.Scenario(export=str(tmp_path / "law"), controller="controller1")
    with pytest.raises(ftsmc.ScenarioError, match="gains are its library's"):
        ftsmc.Scenario(export=str(tmp_path / "law"), params={"alpha1": 2.0})
    with pytest.raises(ftsmc.ScenarioError, match="not an export folder"):
        ftsmc.Scenario(export=str(tmp_path))


def _probed_settable(ctrl):
    """The test oracle of ``Params.settable``: the fields whose change, the law rebuilt, moves only its own slot of
    the kernel's parameter vector (what export probed before the law declared it)."""
    import dataclasses

    P = type(ctrl.params)
    names, base, out = P.names(), ctrl._p, set()
    for name, rng in P._ranges():
        if isinstance(rng.lo, str) or isinstance(rng.hi, str):
            continue
        v = float(getattr(ctrl.params, name))
        moved = None
        for cand in (v * 1.001 + 1e-6, v * 0.999 - 1e-6, v * 1.1 + 0.01, v * 0.9):
            try:
                moved = type(ctrl)(ctrl.nominal, dataclasses.replace(ctrl.params, **{name: cand}))._p
                break
            except Exception:  # noqa: BLE001 - a candidate outside the range: the next
                continue
        own = moved is not None and moved.shape == base.shape
        if own and list(np.flatnonzero(moved != base)) == [names.index(name)]:
            out.add(name)
    return out


@pytest.mark.parametrize("kind", sorted(ftsmc.controllers.CONTROLLERS))
def test_a_laws_settable_fields_are_the_ones_that_move_their_own_slot_only(kind):
    """Issue 44: what an exported library may set is the law's declaration (``Params.settable``), no longer found
    by rebuilding controllers; the probe, kept here as the oracle, finds the same fields for every built-in law
    and ANFNFSMC's torque variant."""
    robot = ftsmc.paper_two_link(True)
    law = ftsmc.controllers.CONTROLLERS[kind]
    variants = [law(robot)] + ([law(robot, adaptation="torque")] if kind == "anfnfsmc" else [])
    for ctrl in variants:
        assert set(type(ctrl.params).settable()) == _probed_settable(ctrl), kind
