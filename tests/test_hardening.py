"""Every bad input ends in the toolkit's own error (a ValueError/TypeError subclass) naming what
was wrong; files are checked before use and written atomically; faults are survived."""

import dataclasses
import json
import math
import random
import signal
import subprocess
import sys
import time
import tracemalloc
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ftsmc
from ftsmc import (
    ANFNFSMCParams,
    ComputedTorqueParams,
    Controller1Params,
    Controller2Params,
    Controller3Params,
    FtsmcError,
    PaperExponential,
    Result,
    ResultFileError,
    RobotLoadError,
    Scenario,
    ScenarioError,
    SimulationDivergedError,
    simulate,
)

PLANT = ftsmc.paper_two_link(nominal=False)
NOMINAL = ftsmc.paper_two_link(nominal=True)
ROOT = Path(__file__).resolve().parents[1]

weird = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.booleans(),
    st.none(),
    st.text(max_size=5),
    st.lists(st.floats(-5, 5), max_size=3),
    st.complex_numbers(max_magnitude=5),
    st.sampled_from([0.0, -0.0, -1.0, 1e308, -1e308, 5e-324, float("nan"), float("inf"), 0.5, 1.0, 2.0]),
)


def _is_toolkit_error(exc: BaseException) -> bool:
    return isinstance(exc, FtsmcError) and isinstance(exc, (ValueError, TypeError))


PARAM_CLASSES = [ANFNFSMCParams, Controller1Params, Controller2Params, Controller3Params, ComputedTorqueParams]


@pytest.mark.parametrize("cls", PARAM_CLASSES, ids=lambda c: c.__name__)
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_params_accept_only_valid_values(cls, data):
    name = data.draw(st.sampled_from([f.name for f in dataclasses.fields(cls)]))
    value = data.draw(weird)
    try:
        p = cls(**{name: value})
    except Exception as exc:
        assert _is_toolkit_error(exc), repr(exc)
        assert name in str(exc) and "got" in str(exc)
        return
    # accepted: then it is a finite real (or one of a choice's options) and the controller gives finite torques
    v = getattr(p, name)
    options = next(f.metadata.get("choices") for f in dataclasses.fields(cls) if f.name == name)
    assert (v in options) if options else (isinstance(v, float) and math.isfinite(v))
    kind = {
        ANFNFSMCParams: ftsmc.ANFNFSMC,
        Controller1Params: ftsmc.Controller1,
        Controller2Params: ftsmc.Controller2,
        Controller3Params: ftsmc.Controller3,
        ComputedTorqueParams: ftsmc.ComputedTorque,
    }[cls]
    c = kind(NOMINAL, p)
    ref = PaperExponential()(0.2)
    q, dq = np.array([1.3, 0.2]), np.array([0.1, -0.4])
    tau, dxc = c(0.2, q, dq, ref, c.initial_state(0.0, q, dq, PaperExponential()(0.0)))
    assert np.all(np.isfinite(tau))


BAD_SIM_ARGS = {
    "T": [0, -1.0, float("nan"), float("inf"), "6", None, [1.0]],
    "dt": [0, -1e-3, float("nan"), float("inf"), "1e-3", 10.0, 0.3],
    "q0": [
        [],
        [1.0],
        [1.0, 2.0, 3.0],
        [[1.0, 2.0]],
        "ab",
        [float("nan"), 1.0],
        [1.0, float("inf")],
        [1 + 2j, 0],
        np.array(["a", "b"]),
        {"a": 1},
        np.zeros((0,)),
    ],
    "dq0": [[1.0], [float("nan"), 0.0], "xy"],
    "log_every": [0, -1, 1.5, True, "2"],
    "torque_limit": [0, -1.0, [1.0], [1.0, -2.0], float("nan"), "big"],
    "noise_std": [[-1.0, 0.0], [1.0], float("nan"), "n"],
    "control_period": [0, 1.5e-3, float("nan"), -1.0],
    "disturbance": ["wind", {"kind": "x"}],
    "seed": [-1, 1.5, "s"],
    "max_abs_state": [0, -1, float("nan")],
    "t0": [float("nan"), "0"],
}
CASES = [(k, v) for k, vs in BAD_SIM_ARGS.items() for v in vs]


@pytest.mark.parametrize("name,value", CASES, ids=[f"{k}={v!r}"[:40] for k, v in CASES])
def test_simulate_rejects_bad_arguments(name, value):
    kw = dict(T=0.01, dt=1e-3)
    args = {"q0": [2.0, 0.5]}
    if name in ("q0", "dq0"):
        args[name] = value
    else:
        kw[name] = value
    with pytest.raises(FtsmcError) as info:
        simulate(PLANT, ftsmc.ANFNFSMC(NOMINAL), PaperExponential(), args["q0"], args.get("dq0"), **kw)
    assert _is_toolkit_error(info.value)
    assert name.rstrip("0") in str(info.value) or name in str(info.value)


def test_simulate_rejects_wrong_objects():
    for plant, ctrl, ref in [
        ("two_link", ftsmc.ANFNFSMC(NOMINAL), PaperExponential()),
        (PLANT, "anfnfsmc", PaperExponential()),
        (PLANT, ftsmc.ANFNFSMC(NOMINAL), 3.0),
        (PLANT, ftsmc.ANFNFSMC(ftsmc.load_robot("ur5")), PaperExponential()),
        (PLANT, ftsmc.ANFNFSMC(NOMINAL), ftsmc.Constant([0.0] * 3)),
    ]:
        with pytest.raises(FtsmcError) as info:
            simulate(plant, ctrl, ref, [2.0, 0.5], T=0.01, dt=1e-3)
        assert _is_toolkit_error(info.value)


@settings(max_examples=200, deadline=None)
@given(q=st.one_of(st.lists(weird, max_size=4), weird), which=st.sampled_from(["q", "dq", "xc", "t"]))
def test_controller_calls_reject_bad_states(q, which):
    c = ftsmc.ANFNFSMC(NOMINAL)
    args = {"t": 0.1, "q": np.array([1.0, 0.5]), "dq": np.zeros(2), "xc": np.zeros(3)}
    args[which] = q
    try:
        tau, dxc = c(args["t"], args["q"], args["dq"], PaperExponential()(0.1), args["xc"])
    except Exception as exc:
        assert _is_toolkit_error(exc), repr(exc)
        return
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(dxc))


@settings(max_examples=200, deadline=None)
@given(name=st.text(max_size=30))
def test_unknown_robot_names(name):
    try:
        ftsmc.load_robot(name)
    except Exception as exc:
        assert isinstance(exc, (ftsmc.UnknownNameError, RobotLoadError)), repr(exc)


@settings(max_examples=60, deadline=None)
@given(q=st.lists(weird, max_size=8))
def test_robot_dynamics_reject_bad_q(q):
    r = PLANT
    for f in (r.mass_matrix, r.gravity):
        try:
            out = f(q)
        except Exception as exc:
            assert _is_toolkit_error(exc), repr(exc)
        else:
            assert np.all(np.isfinite(out))


# ----------------------------------------------------------------------------- files
URDF = (ROOT / "robots" / "two_link" / "two_link.urdf").read_text()


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, len(URDF) - 1), flip=st.integers(0, len(URDF) - 1))
def test_truncated_or_corrupted_urdf(tmp_path, cut, flip):
    for text in (URDF[:cut], URDF[:flip] + "<" + URDF[flip + 1 :]):
        p = tmp_path / "arm.urdf"
        p.write_text(text)
        try:
            r = ftsmc.load_robot(p)
        except Exception as exc:
            assert isinstance(exc, RobotLoadError), repr(exc)
        else:
            assert r.nv >= 1


SCENARIO_TOML = (ROOT / "examples" / "scenarios" / "ur5_payload.toml").read_text()


@settings(max_examples=150, deadline=None)
@given(cut=st.integers(0, len(SCENARIO_TOML)), junk=st.text(max_size=6))
def test_truncated_or_corrupted_scenario_toml(cut, junk):
    for text in (SCENARIO_TOML[:cut], SCENARIO_TOML[:cut] + junk + SCENARIO_TOML[cut:]):
        try:
            s = Scenario.from_toml(text)
        except Exception as exc:
            assert isinstance(exc, ScenarioError), repr(exc)
        else:
            assert isinstance(s, Scenario)


@pytest.fixture(scope="module")
def result_bytes(tmp_path_factory):
    r = simulate(PLANT, ftsmc.ANFNFSMC(NOMINAL), PaperExponential(), [2.0, 0.5], T=0.05, dt=1e-3)
    p = r.save(tmp_path_factory.mktemp("r") / "run.npz")
    return p.read_bytes()


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(0, 30000), pos=st.integers(0, 30000), byte=st.integers(0, 255))
def test_truncated_or_corrupted_npz(tmp_path, result_bytes, cut, pos, byte):
    data = bytearray(result_bytes)
    variants = [bytes(data[: cut % len(data)])]
    data[pos % len(data)] = byte
    variants.append(bytes(data))
    for v in variants:
        p = tmp_path / "x.npz"
        p.write_bytes(v)
        try:
            r = Result.load(p)
        except Exception as exc:
            assert isinstance(exc, ResultFileError), repr(exc)
        else:
            assert r.q.shape[1] == 2


def test_npz_with_pickles_or_wrong_shapes_is_refused(tmp_path):
    base = {k: np.zeros((3, 2)) for k in ("q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc")}
    np.savez(tmp_path / "a.npz", t=np.arange(3.0), meta_json=np.array("{}"), **{**base, "q": np.array([object()] * 3)})
    with pytest.raises(ResultFileError, match="pickled objects"):
        Result.load(tmp_path / "a.npz")
    np.savez(tmp_path / "b.npz", t=np.arange(3.0), meta_json=np.array("{}"), **{**base, "q": np.zeros((4, 2))})
    with pytest.raises(ResultFileError, match="array q has shape"):
        Result.load(tmp_path / "b.npz")
    np.savez(tmp_path / "c.npz", t=np.arange(3.0), meta_json=np.array("{not json"), **base)
    with pytest.raises(ResultFileError, match="malformed"):
        Result.load(tmp_path / "c.npz")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_cli_leaves_old_or_complete_files(tmp_path, sig):
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "ftsmc.cli",
        "simulate",
        "--T",
        "0.5",
        "--dt",
        "1e-3",
        "--out",
        str(out),
        "--no-progress",
    ]
    # The first run may compile (a cold numba cache); time a warm one, and keep the shortest
    # run seen, so the signal lands inside a run however fast this machine is today.
    wall = float("inf")
    for _ in range(2):
        t0 = time.monotonic()
        assert subprocess.run(cmd, capture_output=True, timeout=300).returncode == 0
        wall = min(wall, time.monotonic() - t0)
    rng = random.Random(1234 + int(sig))
    kills = tries = 0
    while tries < 8 or (kills < 3 and tries < 30):
        tries += 1
        t0 = time.monotonic()
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.05, 0.95) * wall)  # any moment of a run, writing included
        if p.poll() is None:
            p.send_signal(sig)
            kills += 1
        else:
            wall = min(wall, time.monotonic() - t0)
        p.wait(timeout=60)
        Result.load(out / "run.npz")
        json.loads((out / "metrics.json").read_text())
        Scenario.load(out / "scenario.toml")
        assert (out / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert not [f for f in out.iterdir() if f.name.endswith(".tmp")]
    assert kills >= 3


# ----------------------------------------------------------------------------- numerics
def test_stiff_case_diverges_with_remedy_and_runs_with_torque_limits():
    with pytest.raises(SimulationDivergedError, match=r"Remedy: use a smaller dt \(now 0.001 s\), set torque_limit"):
        simulate(PLANT, ftsmc.ANFNFSMC(NOMINAL), PaperExponential(), [6.0, 5.0], T=1.0, dt=1e-3, disturbance="paper")
    r = simulate(
        PLANT,
        ftsmc.ANFNFSMC(NOMINAL),
        PaperExponential(),
        [6.0, 5.0],
        T=6.0,
        dt=1e-3,
        disturbance="paper",
        torque_limit=300.0,
    )
    assert np.max(np.abs(r.tau)) <= 300.0 and np.max(np.abs(r.e[r.t > 4])) < 1e-3


def _peak(T):
    tracemalloc.start()
    try:
        simulate(PLANT, ftsmc.ANFNFSMC(NOMINAL), PaperExponential(), [2.0, 0.5], T=T, dt=1e-3, log_every=1000)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_decimated_logging_memory_is_flat_in_the_horizon():
    _peak(0.01)
    # both longer than a chunk of the loop (at most 8,192 steps sampled ahead): then flat
    short, long = _peak(10.0), _peak(60.0)
    assert long < short + 200_000, (short, long)  # + at most the decimated log itself
    assert short < 8e6, short  # a chunk's samples and their temporaries: bounded


def _run_in_child(spec):
    r = Scenario.from_dict(spec).run()
    return r.q, r.tau, r.xc


def test_bit_identical_across_runs_and_processes():
    s = Scenario(T=0.3, dt=1e-3, noise_std=(1e-4, 1e-3), seed=3)
    a, b = s.run(), s.run()
    with ProcessPoolExecutor(2) as ex:
        q, tau, xc = ex.submit(_run_in_child, s.to_dict()).result()
    for x, y in ((a.q, b.q), (a.q, q), (a.tau, tau), (a.xc, xc)):
        np.testing.assert_array_equal(x, y)


# ----------------------------------------------------------------------------- more entry points
BAD_FLAG_VALUES = ["nan", "-1", "0", "abc", "inf", "", "1e400"]
CLI_FLAGS = [
    ("paper", "--dt"),
    ("paper", "--workers"),
    ("simulate", "--T"),
    ("simulate", "--dt"),
    ("simulate", "--control-period"),
    ("simulate", "--mass-scale"),
    ("simulate", "--q0"),
    ("simulate", "--torque-limit"),
    ("sweep", "--workers"),
    ("replay", "--fps"),
    ("replay", "--exit-after"),
]


@pytest.mark.parametrize("cmd,flag", CLI_FLAGS, ids=[f"{c} {f}" for c, f in CLI_FLAGS])
def test_cli_bad_flag_values_exit_2(cmd, flag, tmp_path, capsys):
    from ftsmc.cli import main

    extra = {"sweep": ["x.toml"], "replay": ["x.npz", "--html", str(tmp_path / "x.html")]}.get(cmd, [])
    for value in BAD_FLAG_VALUES:
        if flag in ("--q0", "--torque-limit") and value in ("-1", "0"):
            continue  # numbers: checked where the scenario is built (below)
        with pytest.raises(SystemExit) as info:
            main(
                [cmd, *extra, flag, value, "--out", str(tmp_path / "o")]
                if cmd != "replay"
                else [cmd, *extra, flag, value]
            )
        assert info.value.code == 2
        err = capsys.readouterr().err
        assert "error:" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_cli_unwritable_output_is_one_clear_error(tmp_path, capsys):
    from ftsmc.cli import main

    (tmp_path / "file").write_text("x")
    rc = main(["simulate", "--T", "0.01", "--dt", "1e-3", "--out", str(tmp_path / "file" / "sub"), "--no-progress"])
    assert rc == 2
    assert capsys.readouterr().err.startswith("ftsmc: error: ")


@settings(max_examples=150, deadline=None)
@given(kind=st.sampled_from(["sinusoid", "quintic", "constant", "paper_exponential"]), data=st.data())
def test_references_reject_bad_fields(kind, data):
    fields = {
        "sinusoid": ["offset", "amplitude", "frequency", "phase"],
        "quintic": ["start", "goal", "duration", "t0"],
        "constant": ["value"],
        "paper_exponential": ["k"],
    }[kind]
    good = {
        "sinusoid": {"offset": [0.0, 1.0], "amplitude": [0.1, 0.2]},
        "quintic": {"start": [0.0, 0.0], "goal": [1.0, 1.0]},
        "constant": {"value": [0.5, 0.5]},
        "paper_exponential": {},
    }[kind]
    name = data.draw(st.sampled_from(fields))
    value = data.draw(weird)
    try:
        ref = ftsmc.reference_from_dict({"kind": kind, **good, name: value})
    except Exception as exc:
        assert _is_toolkit_error(exc), repr(exc)
        return
    out = ref.sample(np.linspace(0, 2, 5))
    assert out.shape == (5, 3, ref.nv) and np.all(np.isfinite(out))


@settings(max_examples=100, deadline=None)
@given(
    fn=st.sampled_from(["lemma3_tmax", "remark1_bound_35", "remark1_bound_40"]),
    args=st.lists(weird, min_size=4, max_size=4),
)
def test_bounds_reject_bad_parameters_fuzz(fn, args):
    try:
        v = getattr(ftsmc, fn)(*args)
    except Exception as exc:
        assert _is_toolkit_error(exc), repr(exc)
    else:
        assert math.isfinite(v) and v > 0


@settings(max_examples=100, deadline=None)
@given(x=weird, eps=weird)
def test_psi_functions_fuzz(x, eps):
    for f in (ftsmc.psi_eps, ftsmc.psi_ratio):
        try:
            y = f(x, eps)
        except Exception as exc:
            assert _is_toolkit_error(exc), repr(exc)
        else:
            assert np.all(np.isfinite(y)) or np.any(np.isinf(np.asarray(x, dtype=float)))


@settings(max_examples=60, deadline=None)
@given(
    key=st.sampled_from(["params.alpha2", "q0", "seed", "T", "nonexistent", "reference.k", "e0_norm"]),
    values=st.one_of(st.lists(weird, min_size=1, max_size=3), weird),
)
def test_sweep_grid_rejects_bad_axes(key, values):
    from ftsmc.sweep import Grid

    try:
        g = Grid(Scenario(T=0.01, dt=1e-3), {key: values})
        ss = g.scenarios()
    except Exception as exc:
        assert _is_toolkit_error(exc), repr(exc)
    else:
        assert all(isinstance(s, Scenario) for s in ss)


def test_recording_rejects_bad_input(tmp_path):
    from ftsmc.viz.meshcat import record

    r = simulate(PLANT, ftsmc.ANFNFSMC(NOMINAL), PaperExponential(), [2.0, 0.5], T=0.05, dt=1e-3)
    for fps in (0, -1, float("nan"), 1e6, "30"):
        with pytest.raises(FtsmcError, match="fps must lie in"):
            record(r, tmp_path / "x.html", fps=fps)
    with pytest.raises(ResultFileError):
        record(tmp_path / "none.npz", tmp_path / "x.html")
    with pytest.raises(FtsmcError, match="has 6 joints but the run has 2"):
        record(r, tmp_path / "x.html", robot=ftsmc.load_robot("ur5"))
    assert not list(tmp_path.iterdir())


SCENARIO_FIELDS = [f.name for f in dataclasses.fields(Scenario)]


@settings(max_examples=300, deadline=None)
@given(
    key=st.sampled_from(SCENARIO_FIELDS),
    value=st.one_of(weird, st.dictionaries(st.text(max_size=3), weird, max_size=2)),
)
def test_every_scenario_key_rejects_bad_values(key, value):
    try:
        s = Scenario.from_dict({**Scenario().to_dict(), key: value})
    except Exception as exc:
        assert isinstance(exc, ScenarioError) and isinstance(exc, ValueError), repr(exc)
        where = exc.path.split(".")[0].split("[")[0]
        coupled = ({"q0", "reference", "dq0"}, {"T", "dt", "control_period", "log_every"})  # log size: T/dt/log_every
        assert where == key or any({where, key} <= c for c in coupled), (exc.path, key)
    else:
        assert isinstance(s, Scenario)
