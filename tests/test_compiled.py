"""The closed loop (ftsmc._loop, the only integrator) against the reference loop of
tests/reference_loop.py, written plainly in Python: the same results to the bit for every law (compiled
and Python), single and batched, continuous and sampled, with every option."""

import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import oracle
import pytest
import reference_loop
from numba import njit

import ftsmc
from ftsmc import PaperExponential, SimulationDivergedError, _compiled, simulate, simulate_batch
from ftsmc.controllers import Controller, Params, load_plugin
from ftsmc.controllers._jit import JIT
from ftsmc.options import ENGINES

ROOT = Path(__file__).resolve().parents[1]
FIELDS = ("t", "q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc", "dq_est")
OPTIONS = {
    "continuous": dict(disturbance="paper"),
    "sampled": dict(control_period=2e-3, torque_limit=[60.0, 30.0]),
    "noise": dict(
        control_period=1e-3,
        noise_std=(1e-3, 1e-2),
        seed=4,
        disturbance={"kind": "sinusoid", "amplitude": [3, 1], "frequency": 2},
    ),
    "delay_friction": dict(
        control_period=1e-3,
        delay=3,
        friction={"viscous": 0.4, "coulomb": [0.3, 0.1]},
        disturbance={"kind": "step", "amplitude": 5.0, "t0": 0.1, "duration": 0.05},
    ),
    "encoder": dict(control_period=1e-3, sensing={"encoder_counts": 4096}, noise_std=(1e-4, 1e-3), seed=3),
    "continuous_encoder": dict(sensing={"encoder_counts": 65536}, disturbance="paper"),
    "continuous_noise": dict(
        noise_std=(1e-4, 1e-3), seed=2, disturbance={"kind": "random", "std": 2.0, "bandwidth": 5.0}
    ),
    "levant": dict(
        control_period=1e-3,
        sensing={"encoder_counts": 16384, "velocity": "levant", "lipschitz": 200.0},
        noise_std=(1e-4, 0.0),
        seed=5,
    ),
    "fixed_time_every_step": dict(
        sensing={"velocity": "fixed_time", "lipschitz": 100.0, "beta": 2.0}, disturbance="paper"
    ),
    "difference_delay": dict(
        control_period=2e-3, delay=1, sensing={"encoder_counts": 65536, "velocity": "difference", "cutoff": 80.0}
    ),
    "motor": dict(
        control_period=1e-3, torque_limit=[60.0, 30.0], actuator={"bandwidth": [50.0, 80.0], "slew_rate": 2000.0}
    ),
    "motor_lag_every_step": dict(actuator={"bandwidth": 40.0}, disturbance="paper"),
    "slew": dict(control_period=2e-3, actuator={"slew_rate": [3000.0, 1000.0]}),
}


def _same(a, b, atol=0.0):
    for k in FIELDS:
        x, y = getattr(a, k), getattr(b, k)
        if x is None or y is None:
            assert x is None and y is None, k
            continue
        if atol:
            np.testing.assert_allclose(x, y, rtol=0, atol=atol, err_msg=k)
        else:
            np.testing.assert_array_equal(x, y, err_msg=k)
    assert a.warnings == b.warnings


def on_reference(f, *args, **kw):
    """``f(*args, **kw)`` (simulate or simulate_batch) run on the reference loop."""
    old = ENGINES["pinocchio"]
    ENGINES["pinocchio"] = reference_loop.ENGINE
    try:
        return f(*args, **kw)
    finally:
        ENGINES["pinocchio"] = old


def _both(*args, **kw):
    return on_reference(simulate, *args, **kw), simulate(*args, **kw)


@pytest.fixture(scope="module")
def slotine():
    return load_plugin(str(ROOT / "examples" / "slotine_li.py"))


@pytest.mark.parametrize("case", sorted(OPTIONS))
@pytest.mark.parametrize("kind", oracle.builtin_kinds() + ["slotine_li"])
def test_the_loop_equals_the_reference_loop(kind, case, plant, nominal, slotine):
    ctrl = ftsmc.make_controller(kind, nominal)
    a, b = _both(plant, ctrl, PaperExponential(), [1.2, -0.4], T=0.3, dt=5e-4, log_every=3, **OPTIONS[case])
    _same(a, b)
    assert np.all(np.isfinite(b.q))


def _pd(t, q, dq, ref):
    return 40.0 * (ref[0] - q) + 9.0 * (ref[1] - dq)


class _Integral:
    """A Python law with a state of its own (the integral of the error)."""

    n_states = 2

    def __call__(self, t, q, dq, ref, x):
        e = ref[0] - q
        return 40.0 * e + 9.0 * (ref[1] - dq) + 5.0 * x, e


@pytest.mark.parametrize("case", sorted(OPTIONS))
@pytest.mark.parametrize("law", [_pd, _Integral()], ids=["pd", "integral"])
def test_a_python_law_on_the_loop_equals_the_reference_loop(law, case, plant):
    a, b = _both(plant, law, PaperExponential(), [1.2, -0.4], T=0.2, dt=5e-4, log_every=3, **OPTIONS[case])
    _same(a, b)
    assert np.all(np.isnan(b.s)) and np.all(np.isfinite(b.q))


def test_a_disturbance_of_the_state_on_the_loop_equals_the_reference_loop(plant, nominal):
    """Called back from the loop in every RK4 stage, with a compiled law and a Python one, batched."""
    d = lambda t, q, dq: 0.5 * np.sin(q) - 0.2 * dq  # noqa: E731
    for law in (ftsmc.ANFNFSMC(nominal), _pd):
        kw = dict(T=0.2, dt=1e-3, disturbance=d, control_period=2e-3, noise_std=(1e-4, 1e-3), seeds=[1, 2])
        A = on_reference(simulate_batch, plant, law, PaperExponential(), [[1.2, -0.4], [0.3, 0.2]], **kw)
        B = simulate_batch(plant, law, PaperExponential(), [[1.2, -0.4], [0.3, 0.2]], **kw)
        for a, b in zip(A, B):
            _same(a, b)


@pytest.mark.parametrize("threads", [1, 2])
def test_a_batch_equals_the_reference_batch_and_single_runs(threads, plant, nominal):
    """Runs of different gains, some diverging, with noise, across threads: each run is the reference
    loop's, and the diverged ones raise the same error."""
    ctrls = [ftsmc.ANFNFSMC(nominal, alpha2=a) for a in (1.0, 2.0, 50.0, 3.0, 2.0)]
    q0s = [[0.5, -0.3], [1.0, 1.0], [50.0, -40.0], [0.1, 0.2], [3.0, -2.0]]
    kw = dict(
        T=0.4,
        dt=2e-3,
        control_period=4e-3,
        noise_std=(1e-3, 1e-3),
        seeds=[5, 6, 7, 8, 9],
        max_abs_state=1e3,
        threads=threads,
        disturbance="paper",
    )
    A = on_reference(simulate_batch, plant, ctrls, PaperExponential(), q0s, **kw)
    B = simulate_batch(plant, ctrls, PaperExponential(), q0s, **kw)
    diverged = [i for i, a in enumerate(A) if isinstance(a, SimulationDivergedError)]
    assert 2 in diverged and len(diverged) < 4
    for a, b in zip(A, B):
        if isinstance(a, SimulationDivergedError):
            assert isinstance(b, SimulationDivergedError)
            assert str(a) == str(b) and np.array_equal(a.state, b.state)
        else:
            _same(a, b)
    done = max(set(range(5)) - set(diverged))
    single = simulate(
        plant,
        ctrls[done],
        PaperExponential(),
        q0s[done],
        seed=kw["seeds"][done],
        **{k: v for k, v in kw.items() if k not in ("seeds", "threads")},
    )
    _same(single, B[done])


@pytest.mark.parametrize("case", ["continuous", "noise", "delay_friction"])
def test_results_do_not_depend_on_the_chunk_length(case, plant, nominal, monkeypatch):
    """Runs cut into chunks of 7 steps (so that chunks end between control instants and between
    logged samples) equal the same runs in one chunk, on both loops, single and batched."""
    ctrl = ftsmc.ANFNFSMC(nominal)
    kw = dict(T=0.1, dt=5e-4, log_every=3, **{k: v for k, v in OPTIONS[case].items() if k != "seed"})
    q0s = [[1.2, -0.4], [0.5, 0.5]]
    whole = simulate_batch(plant, ctrl, PaperExponential(), q0s, seeds=[4, 5], **kw)
    alone = simulate(plant, ctrl, PaperExponential(), q0s[1], seed=5, **kw)
    monkeypatch.setattr(_compiled, "CHUNK_MAX", 7)
    monkeypatch.setattr(_compiled, "CHUNK_MIN", 7)
    assert _compiled.chunk_steps(2, 2, True, 1) == 7
    for run in (lambda f, *a, **k: f(*a, **k), on_reference):
        cut = run(simulate_batch, plant, ctrl, PaperExponential(), q0s, seeds=[4, 5], **kw)
        for a, b in zip(whole, cut):
            _same(a, b)
        _same(alone, run(simulate, plant, ctrl, PaperExponential(), q0s[1], seed=5, **kw))


def test_compiled_loop_on_an_arm_with_continuous_joints():
    """Kinova (3 continuous joints: Pinocchio's (cos, sin) configuration) with a law that reads
    M0, C0 and g0 (the plugin) and one that reads M0 (Controller 1)."""
    path = ftsmc.robots._erd_share() / "example-robot-data/robots/kinova_description/robots/kinova.urdf"
    robot = ftsmc.load_robot(path)
    n = robot.nv
    ref = ftsmc.Sinusoid(offset=[0.5] * n, amplitude=[0.3] * n, frequency=0.5)
    for ctrl in (ftsmc.ANFNFSMC(robot, adaptation_rate=10.0), ftsmc.ComputedTorque(robot)):
        a, b = _both(robot.perturbed(1.1, 0.3), ctrl, ref, np.full(n, 0.6), T=0.3, dt=1e-3)
        _same(a, b)


def test_a_diverging_single_run_raises_the_same_error(plant, nominal):
    errs = []
    for run in (lambda f, *a, **k: f(*a, **k), on_reference):
        with pytest.raises(SimulationDivergedError) as e:
            run(
                simulate,
                plant,
                ftsmc.ANFNFSMC(nominal, alpha2=50.0),
                PaperExponential(),
                [50.0, -40.0],
                T=0.5,
                dt=2e-3,
                max_abs_state=1e3,
            )
        errs.append(e.value)
    assert str(errs[0]) == str(errs[1]) and np.array_equal(errs[0].state, errs[1].state)


@pytest.mark.parametrize("case", ["continuous", "sampled"])
def test_compiled_loop_on_panda_every_step_logged(case):
    robot = ftsmc.load_robot("panda")
    n = robot.nv
    ref = ftsmc.Sinusoid(offset=robot.neutral() + 0.2, amplitude=[0.2] * n, frequency=0.5)
    a, b = _both(
        robot.perturbed(1.1),
        ftsmc.ANFNFSMC(robot),
        ref,
        robot.neutral() + 0.3,
        T=0.05,
        dt=1e-3,
        **OPTIONS[case] if case == "continuous" else dict(control_period=2e-3),
    )
    _same(a, b)


# -- a kernel that raises: its own exception reaches the user ------------------------------------
@njit(**JIT)
def _raising_kernel(t, y, r, p, m, out):
    n = r.shape[1]
    for i in range(n):
        out[i] = 1.0 / (y[i] - r[0, i])  # ZeroDivisionError when a joint is exactly on its reference
        out[n + i] = 0.0


@dataclass(frozen=True)
class _RaisingParams(Params):
    pass


class _Raising(Controller):
    kind = "test_raising_compiled"
    Params = _RaisingParams
    kernel = _raising_kernel


def test_a_kernel_that_raises_in_the_compiled_loop_raises_its_own_error(plant, nominal):
    """Its own exception, chained under one error naming the law and the instant."""
    ctrl = _Raising(nominal)
    with pytest.raises(
        ftsmc.errors.KernelError, match=r"^the law 'test_raising_compiled' raised ZeroDivisionError: .* at t = 0 s$"
    ) as err:
        simulate(plant, ctrl, ftsmc.Constant([0.3, 0.0]), [0.5, 0.0], T=0.01, dt=1e-3)
    assert isinstance(err.value.__cause__, ZeroDivisionError)


def test_a_python_law_that_raises_or_returns_nan_is_named(plant):
    """Its exception comes through the loop as itself; a non-finite torque is named (law, instant)."""

    def boom(t, q, dq, ref):
        if t > 0.004:
            raise RuntimeError("my law broke")
        return -dq

    with pytest.raises(RuntimeError, match="my law broke"):
        simulate(plant, boom, PaperExponential(), [1, 1], T=0.01, dt=1e-3)
    with pytest.raises(
        ftsmc.controllers.ControllerOutputError,
        match=r"controller '.*nan_law' returned tau as "
        r"non-finite values \[nan, 0.0\] at t = 0 s",
    ):

        def nan_law(t, q, dq, ref):
            return np.array([np.nan, 0.0])

        simulate(plant, nan_law, PaperExponential(), [1, 1], T=0.01, dt=1e-3)


def test_a_missing_compiled_module_is_said_not_replaced(tmp_path):
    """With ftsmc._loop unloadable, a run (compiled law or Python law) fails naming the module and
    the remedy."""
    code = (
        "import sys, importlib.abc\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name == 'ftsmc._loop':\n"
        "            raise ImportError('blocked for the test')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import ftsmc\n"
        "try:\n"
        "    ftsmc.Scenario(T=0.01, dt=1e-3).run()\n"
        "except ftsmc.FtsmcError as e:\n"
        "    print('ERR', type(e).__name__, e)\n"
        "try:\n"
        "    ftsmc.simulate(ftsmc.paper_two_link(), lambda t, q, dq, r: -dq, ftsmc.PaperExponential(), [1, 1],\n"
        "                   T=0.01, dt=1e-3)\n"
        "except ftsmc.FtsmcError as e:\n"
        "    print('PY', type(e).__name__)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert re.search(
        r"ERR CompiledLoopMissingError ftsmc's compiled closed loop \(ftsmc._loop\) is not built or "
        r"cannot be loaded \(blocked for the test\); reinstall ftsmc with `pip install -e .`",
        p.stdout,
    )
    assert "PY CompiledLoopMissingError" in p.stdout


def test_the_compiled_module_matches_the_imported_pinocchio():
    import pinocchio as pin

    assert _compiled.available()
    assert _compiled.module().PINOCCHIO_VERSION == pin.__version__


def test_import_ftsmc_leaves_numba_for_first_use_and_plugins_still_see_dispatchers(tmp_path):
    """``import ftsmc`` does not import numba (the kernels compile on first use); a plugin written
    with numba's own njit that calls ftsmc's helpers (sign, psi_ratio) compiles and runs."""
    plugin = tmp_path / "my_law.py"
    plugin.write_text(
        "from dataclasses import dataclass\n"
        "from numba import njit\n"
        "from ftsmc.controllers import JIT, Controller, Params, gain, psi_ratio, sign\n\n"
        "@dataclass(frozen=True)\n"
        "class MyParams(Params):\n"
        "    k: float = gain(5.0)\n\n"
        "@njit(**JIT)\n"
        "def my_kernel(t, y, r, p, m, out):\n"
        "    n = r.shape[1]\n"
        "    for i in range(n):\n"
        "        e = y[i] - r[0, i]\n"
        "        out[i] = r[2, i] - p[0] * sign(e) * psi_ratio(abs(e), 0.5) * abs(e) - 2.0 * (y[n + i] - r[1, i])\n"
        "        out[n + i] = e\n\n"
        "class MyLaw(Controller):\n"
        "    kind = 'my_law_lazy_test'\n"
        "    Params = MyParams\n"
        "    kernel = my_kernel\n"
    )
    code = (
        "import sys, ftsmc\n"
        "print('numba imported:', 'numba' in sys.modules)\n"
        f"mod = ftsmc.controllers.load_plugin({str(plugin)!r})\n"
        "nom = ftsmc.paper_two_link(True)\n"
        "r = ftsmc.simulate(ftsmc.paper_two_link(), mod.MyLaw(nom), ftsmc.PaperExponential(), [1.0, 1.0], T=0.05,\n"
        "                   dt=1e-3)\n"
        "print('ran', r.q.shape, bool((abs(r.e[-1]) < abs(r.e[0])).all()))\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=300,
        env={**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path / "nb")},
    )
    assert p.returncode == 0, p.stderr
    assert "numba imported: False" in p.stdout
    assert "ran (51, 2)" in p.stdout


def test_a_model_edited_in_place_is_not_run_stale(nominal):
    """The compiled loop copies the models; an edit of the plant's model after a run is seen by the
    next run, as the reference loop sees it."""
    plant = ftsmc.paper_two_link(nominal=False)
    ctrl = ftsmc.ANFNFSMC(nominal)
    kw = dict(T=0.05, dt=1e-3, disturbance="paper")
    before = simulate(plant, ctrl, PaperExponential(), [1.0, 1.0], **kw)
    plant.model.gravity.linear = plant.model.gravity.linear * 1.5
    a, b = _both(plant, ctrl, PaperExponential(), [1.0, 1.0], **kw)
    _same(a, b)
    assert not np.array_equal(before.q, b.q)
