"""Your own law: a Controller subclass outside the package (compiled, registered where defined),
a plain Python callable, and the ways both are refused when they are wrong."""

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import oracle
import pytest
from numba import njit

import ftsmc
from ftsmc import PaperExponential, simulate, simulate_batch
from ftsmc.controllers import (
    CONTROLLERS,
    JIT,
    Controller,
    ControllerOutputError,
    Params,
    PluginError,
    PythonLaw,
    gain,
    load_plugin,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "slotine_li.py"


@pytest.fixture(scope="module")
def slotine():
    return load_plugin(str(EXAMPLE))


def _ref(n):
    return ftsmc.Sinusoid(offset=[0.3] * n, amplitude=[0.4] * n, frequency=0.6)


@pytest.mark.parametrize("robot_name", ["two_link", "ur5"])
def test_torque_form_plugin_matches_its_oracle(slotine, robot_name):
    robot = ftsmc.paper_two_link(nominal=True) if robot_name == "two_link" else ftsmc.load_robot("ur5")
    n = robot.nv
    ctrl = slotine.SlotineLi(robot, lam=7.0, k=30.0)
    rng = np.random.default_rng(4)
    ref = _ref(n)
    for _ in range(30):
        q, dq, t = rng.normal(0, 1, n), rng.normal(0, 1.5, n), float(rng.uniform(0, 5))
        tau, dxc, s = ctrl.outputs(t, q, dq, ref(t), np.zeros(0))
        tau_o, _, s_o = oracle.torque(ctrl, t, q, dq, ref(t), np.zeros(0))
        np.testing.assert_allclose(tau, tau_o, rtol=1e-6, atol=1e-6 * max(1, np.abs(tau_o).max()))
        np.testing.assert_allclose(s, s_o, rtol=1e-14, atol=1e-14)


def test_plugin_registers_where_defined_and_runs_single_and_batched(slotine):
    assert CONTROLLERS["slotine_li"] is slotine.SlotineLi
    nominal = ftsmc.load_robot("ur5")
    plant = nominal.perturbed(1.2, 2.0)
    ref = _ref(6)
    q0 = np.full(6, 0.4)
    kw = dict(T=0.05, dt=1e-3, control_period=2e-3, torque_limit=100.0, noise_std=(1e-4, 1e-3))
    ctrls = [slotine.SlotineLi(nominal, lam=lam, k=2.0) for lam in (3.0, 6.0, 9.0)]
    batch = simulate_batch(plant, ctrls, ref, [q0] * 3, seeds=[1, 2, 3], **kw)
    for c, sd, res in zip(ctrls, (1, 2, 3), batch):
        one = simulate(plant, c, ref, q0, seed=sd, **kw)
        np.testing.assert_array_equal(res.q, one.q)
        np.testing.assert_array_equal(res.tau, one.tau)
    assert not np.array_equal(batch[0].q, batch[2].q)
    # the scenario path: by kind, with the plugin named, parameters checked by the declared ranges
    scn = ftsmc.Scenario(
        robot="ur5",
        controller="slotine_li",
        plugins=[str(EXAMPLE)],
        q0=list(q0),
        reference={"kind": "sinusoid", "offset": [0.3] * 6, "amplitude": [0.4] * 6, "frequency": 0.6},
        disturbance={"kind": "none"},
        params={"lam": 4.0, "k": 5.0},
        T=0.05,
        dt=1e-3,
    )
    assert ftsmc.Scenario.from_toml(scn.to_toml()) == scn
    assert scn.run().meta["controller"] == {"kind": "slotine_li", "params": {"lam": 4.0, "k": 5.0}}
    with pytest.raises(ftsmc.ScenarioError, match=r"params.lam: lam must lie in \(0, 1e\+06\]; got -1"):
        scn.replace(params={"lam": -1})


def test_a_python_law_equals_the_compiled_law(plant, nominal):
    """The straightforward path (a Python callable per stage) and the compiled path agree: the
    numpy oracle of ANFNFSMC (3 states) and of Controller 2 (its Ω(0) captured by initial_state),
    under ZOH, torque limits and noise."""
    for kind in ("anfnfsmc", "controller2", "computed_torque"):
        ctrl = ftsmc.make_controller(kind, nominal)

        class Law:
            n_states = ctrl.n_states

            def initial_state(self, t0, q0, dq0, ref0):
                return ctrl.initial_state(t0, q0, dq0, ref0)

            def __call__(self, t, q, dq, ref, *x):
                tau, dxc, _ = oracle.torque(ctrl, t, q, dq, ref, x[0] if x else np.zeros(0))
                return (tau, dxc) if self.n_states else tau

        for kw in (dict(), dict(control_period=2e-3, torque_limit=[150.0, 80.0], noise_std=(1e-4, 1e-3))):
            fast = simulate(plant, ctrl, PaperExponential(), [2.0, 0.5], T=0.05, dt=1e-3, disturbance="paper", **kw)
            slow = simulate(plant, Law(), PaperExponential(), [2.0, 0.5], T=0.05, dt=1e-3, disturbance="paper", **kw)
            for k in ("q", "dq", "tau", "xc"):
                a, b = getattr(fast, k), getattr(slow, k)
                np.testing.assert_allclose(
                    b, a, rtol=1e-11, atol=1e-11 * np.max(np.abs(a), initial=1.0), err_msg=(kind, k)
                )
            assert np.isnan(slow.s).all() and np.isnan(slow.metrics().reaching_time).all()
            assert slow.meta["controller"]["kind"] == "python"


def test_plain_callable_without_states(plant, nominal):
    def pd(t, q, dq, ref):
        return nominal.inverse_dynamics(q, dq, ref[2] - 25 * (q - ref[0]) - 10 * (dq - ref[1]))

    a = simulate(plant, pd, PaperExponential(), [2.0, 0.5], T=0.1, dt=1e-3)
    b = simulate(plant, ftsmc.ComputedTorque(nominal), PaperExponential(), [2.0, 0.5], T=0.1, dt=1e-3)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    assert a.meta["controller"]["name"].endswith("pd")
    wrapped = PythonLaw(lambda t, q, dq, ref, x: (pd(t, q, dq, ref), -x), n_states=2, x0=[1.0, 2.0], name="decay")
    r = simulate(plant, wrapped, PaperExponential(), [2.0, 0.5], T=0.1, dt=1e-3)
    np.testing.assert_allclose(r.xc[-1], np.array([1.0, 2.0]) * np.exp(-0.1), rtol=1e-10)


@pytest.mark.parametrize(
    "ret,match",
    [
        (
            lambda n: np.zeros(n + 1),
            r"controller 'bad' returned tau as an array of shape \(3,\) at t = 0 s; expected shape \(2,\)",
        ),
        (lambda n: np.full(n, np.nan), r"controller 'bad' returned tau as non-finite values \[nan, nan\] at t = 0 s"),
        (lambda n: "x", r"controller 'bad' returned tau as str 'x' at t = 0 s; expected an array of 2 real numbers"),
        (lambda n: None, r"controller 'bad' returned None for tau at t = 0 s; expected an array of 2 real numbers"),
    ],
)
def test_python_law_bad_output_names_the_law(plant, ret, match):
    law = PythonLaw(lambda t, q, dq, r: ret(q.size), name="bad")
    with pytest.raises(ControllerOutputError, match=match):
        simulate(plant, law, PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-3)


def test_python_law_with_states_must_return_a_pair(plant):
    law = PythonLaw(lambda t, q, dq, r, x: np.zeros(2), n_states=1, name="half")
    with pytest.raises(
        ControllerOutputError,
        match=r"controller 'half' returned ndarray at t = 0 s; a law with "
        r"n_states = 1 returns \(tau, dx\)",
    ):
        simulate(plant, law, PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-3)
    with pytest.raises(ftsmc.ParameterTypeError, match="controller must be an ftsmc controller or a callable"):
        simulate(plant, 3.0, PaperExponential(), [2.0, 0.5], T=0.01, dt=1e-3)


@dataclass(frozen=True)
class _P(Params):
    kp: float = gain(10.0)


@njit(**JIT)
def _k(t, y, r, p, m, out):
    n = r.shape[1]
    for i in range(n):
        out[i] = -p[0] * (y[i] - r[0, i])
        out[n + i] = y[i] - r[0, i]


def test_overriding_what_the_simulator_bypasses_is_refused():
    with pytest.raises(TypeError, match=r"overrides __call__, which the simulator never calls \(it runs the kernel\)"):

        class _Bad(Controller):
            kind = "test_bad_call"
            Params = _P
            kernel = _k

            def __call__(self, *a):
                return None

    assert "test_bad_call" not in CONTROLLERS
    with pytest.raises(TypeError, match=r"kernel must be a numba @njit function kernel\(t, y, r, p, m, out\)"):

        class _NoJit(Controller):
            kind = "test_nojit"
            Params = _P
            kernel = _k.py_func

    with pytest.raises(
        ValueError,
        match=r"controller kind 'anfnfsmc' is already registered by "
        r"ftsmc.controllers.anfnfsmc.ANFNFSMC",
    ):

        class _Dup(Controller):
            kind = "anfnfsmc"
            Params = _P
            kernel = _k

    with pytest.raises(TypeError, match=r"model_terms must be distinct names from \['C', 'M', 'g', 'h'\]"):

        class _Terms(Controller):
            kind = "test_terms"
            Params = _P
            kernel = _k
            model_terms = ("Minv",)


def test_a_minimal_plugin_in_a_test_runs(plant, nominal):
    class POnly(Controller):
        kind = "test_p_only"
        Params = _P
        kernel = _k

    try:
        r = simulate(plant, POnly(nominal, kp=20.0), PaperExponential(), [2.0, 0.5], T=0.05, dt=1e-3)
        assert r.meta["controller"] == {"kind": "test_p_only", "params": {"kp": 20.0}}
        with pytest.raises(ftsmc.UnknownNameError, match=r"unknown parameter of test_p_only 'kd'; choose one of: kp"):
            POnly(nominal, kd=1.0)
        with pytest.raises(ftsmc.ParameterError, match=r"kp must lie in \(0, 1e\+06\]; got 0"):
            POnly(nominal, kp=0)
    finally:
        CONTROLLERS.pop("test_p_only")


def test_builtin_parameter_errors_are_one_line(nominal):
    with pytest.raises(ftsmc.UnknownNameError, match=r"unknown parameter of anfnfsmc 'alpha9'; choose one of: alpha1"):
        ftsmc.ANFNFSMC(nominal, alpha9=1)
    with pytest.raises(ftsmc.ScenarioError, match=r"params.b0: b0 must lie in \[0, 1e\+06\]; got -1"):
        ftsmc.Scenario(controller="nfnfsmc", params={"b0": -1})
    with pytest.raises(ftsmc.ScenarioError, match=r"params.bound: unknown parameter of nfnfsmc; valid: .*b0, b1, b2"):
        ftsmc.Scenario(controller="nfnfsmc", params={"bound": [-1, 0, 0]})
    p = ftsmc.controllers.NFNFSMCParams(b0=2.0)
    assert list(p.vector()[-11:-8]) == [2.0, 1.0, 1.0] and p.names()[-3:] == ["b0", "b1", "b2"]
    beta = p.c1 ** (-1.0 / p.r1)
    assert list(p.vector()[-8:-4]) == [1.0 / p.r1, beta, p.r1 / beta, beta / p.r1]  # computed once, per η1


def test_plugin_errors(tmp_path):
    with pytest.raises(PluginError, match="plugin file not found"):
        load_plugin(str(tmp_path / "nope.py"))
    bad = tmp_path / "broken_law.py"
    bad.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(PluginError, match=r"broken_law.py failed to import: RuntimeError: boom"):
        load_plugin(str(bad))
    with pytest.raises(ftsmc.ScenarioError, match=r"plugins\[0\]: plugin module 'no_such_mod' cannot be imported"):
        ftsmc.Scenario(plugins=["no_such_mod"])


def test_cli_runs_a_plugin_law(tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "ftsmc.cli",
            "simulate",
            "--plugin",
            str(EXAMPLE),
            "--controller",
            "slotine_li",
            "--param",
            "lam=8",
            "--param",
            "k=4",
            "--T",
            "0.2",
            "--out",
            str(tmp_path),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    res = ftsmc.Result.load(tmp_path / "run.npz")
    assert res.meta["controller"] == {"kind": "slotine_li", "params": {"lam": 8.0, "k": 4.0}}
    assert "slotine_li" in (tmp_path / "scenario.toml").read_text()
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "ftsmc.cli",
            "simulate",
            "--param",
            "alpha1=-2",
            "--T",
            "0.2",
            "--out",
            str(tmp_path / "x"),
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert p.returncode == 2 and "params.alpha1: alpha1 must lie in (0, 1e+06]; got -2.0" in p.stderr
