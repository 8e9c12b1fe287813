"""Performance figures, measured in one run: ``ftsmc bench [--json FILE] [--quick]``.

Everything is a median over repeats of wall-clock timings on this machine; targets are
*ratios within one run* (closed-loop step vs the Pinocchio floor), never asserted in tests.
"""

from __future__ import annotations

import gc
import json
import os
import platform
import statistics
import time
import tracemalloc
from typing import Any, Callable

import numpy as np
import pinocchio as pin

from . import _compiled
from .controllers import ANFNFSMC, make_controller
from .errors import FtsmcError
from .options import DEFAULT_ENGINE
from .references import PaperExponential, Sinusoid
from .robots import Robot, load_robot, paper_two_link
from .simulate import simulate, simulate_batch

ROBOTS = ("two_link", "ur5", "panda")


def _per_call_us(f: Callable[[], Any], number: int, repeat: int) -> float:
    f()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            f()
        times.append((time.perf_counter() - t) / number * 1e6)
    return statistics.median(times)


def serial_chain(n: int, seed: int = 0) -> Robot:
    """A file-free serial arm of ``n`` revolute joints (alternating axes, random box-shaped links)."""
    rng = np.random.default_rng(seed)
    model = pin.Model()
    parent = 0
    axes = [pin.JointModelRZ(), pin.JointModelRY(), pin.JointModelRX()]
    for i in range(n):
        place = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.15 if i else 0.0]))
        jid = model.addJoint(parent, axes[i % 3], place, f"j{i + 1}")
        m = float(rng.uniform(0.5, 2.0))
        com = np.array([0.0, 0.0, 0.075])
        a, b, c = rng.uniform(0.05, 0.3, 3)  # box sides [m]: a physical inertia
        I = m / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        model.appendBodyToJoint(jid, pin.Inertia(m, com, I), pin.SE3.Identity())
        model.addBodyFrame(f"link{i + 1}", jid, pin.SE3.Identity(), 0)
        parent = jid
    model.armature[:] = 0.01
    return Robot(model, f"chain{n}", {"kind": "serial_chain", "n": n}, end_effector=f"link{n}")


def _robot(name: str) -> Robot:
    if name == "two_link":
        return paper_two_link(nominal=True)
    if name == "panda8":  # one finger free (its mimic twin locked: mimic joints are not supported)
        return load_robot("panda", lock_joints=["panda_finger_joint2"])
    if name.startswith("chain"):
        return serial_chain(int(name[5:]))
    return load_robot(name)


_PLANTS: dict[int, tuple[Robot, Robot]] = {}


def _plant(robot: Robot) -> Robot:
    """The bench's plant for ``robot`` (nominal + 10 % mass), made once: its compiled loop is built in
    the warm-up, not in a timed run."""
    hit = _PLANTS.get(id(robot))
    if hit is None or hit[0] is not robot:
        hit = _PLANTS[id(robot)] = (robot, robot.perturbed(mass_scale=1.1))
    return hit[1]


_TWO_LINK: list[Robot] = []


def _two_link_pair() -> tuple[Robot, Robot]:
    """The paper's plant and nominal model, made once per process."""
    if not _TWO_LINK:
        _TWO_LINK.extend([paper_two_link(False), paper_two_link(True)])
    return _TWO_LINK[0], _TWO_LINK[1]


def _state(robot: Robot, rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = robot.nv
    return robot.neutral() + rng.normal(0, 0.3, n), rng.normal(0, 0.5, n), rng.normal(0, 1.0, n)


def floor(robot: Robot, number: int, repeat: int) -> dict[str, float]:
    """µs per aba, rnea, crba, nonLinearEffects call from Python. ``floor_step_us = 4 (aba + rnea)``:
    what one RK4 step of the loop calls (per stage one nominal RNEA for the torque and one plant ABA);
    ``floor_long_us = 4 (aba + crba + nle)`` is the long way round, for reference."""
    m, d = robot.model, robot.data
    q, v, tau = _state(robot, np.random.default_rng(1))
    q = robot.configuration(q)
    aba = _per_call_us(lambda: pin.aba(m, d, q, v, tau), number, repeat)
    rnea = _per_call_us(lambda: pin.rnea(m, d, q, v, tau), number, repeat)
    crba = _per_call_us(lambda: pin.crba(m, d, q), number, repeat)
    nle = _per_call_us(lambda: pin.nonLinearEffects(m, d, q, v), number, repeat)
    return {
        "aba_us": aba,
        "rnea_us": rnea,
        "crba_us": crba,
        "nle_us": nle,
        "floor_step_us": 4.0 * (aba + rnea),
        "floor_long_us": 4.0 * (aba + crba + nle),
    }


def compiled_floor(robot: Robot, number: int) -> float:
    """µs per ``4 (rnea + aba)`` called from C++ (:mod:`ftsmc._loop`): the compiled loop's floor."""
    q, v, tau = _state(robot, np.random.default_rng(1))
    return _compiled.loop_for(robot, robot, 1).floor_us(robot.configuration(q), v, tau, number)


def floor_and_step(robot: Robot, number: int, steps: int, rounds: int) -> dict[str, float]:
    """The floors (from Python and from C++) and the closed-loop step (every sample logged, every
    100th, and with a Python law called back from the loop) measured in alternation, round after round, so
    that all see the
    same machine load; medians over the rounds, with their min and max."""
    rows: dict[str, list[float]] = {}
    rk4_step(robot, 10, 1)  # compile and warm the caches before the first round
    rk4_step(robot, 10, 1, kind="python")
    rk4_step(robot, 10, 1, kind="computed_torque")
    for _ in range(rounds):
        for k, v in floor(robot, number, 1).items():
            rows.setdefault(k, []).append(v)
        rows.setdefault("compiled_floor_us", []).append(compiled_floor(robot, number))
        step_us, loop_us = step_and_loop(robot, steps)
        rows.setdefault("rk4_step_us", []).append(step_us)
        rows.setdefault("rk4_step_loop_us", []).append(loop_us)
        rows.setdefault("rk4_step_decimated_us", []).append(rk4_step(robot, steps, 1, log_every=100))
        rows.setdefault("rk4_step_python_law_us", []).append(rk4_step(robot, max(steps // 5, 10), 1, kind="python"))
        # the loop's own cost: the same step with the cheapest law (computed torque: no powers)
        rows.setdefault("rk4_step_computed_torque_us", []).append(rk4_step(robot, steps, 1, kind="computed_torque"))
    out = {k: statistics.median(v) for k, v in rows.items()}
    for k in ("compiled_floor_us", "rk4_step_us"):
        out[k + "_min"], out[k + "_max"] = min(rows[k]), max(rows[k])
    # each ratio round by round (the step over the floor measured just before it, under the same load),
    # then the median over the rounds: this machine's speed drifts by ±20 % between rounds, which a
    # ratio of the two medians (of different rounds) carries into the figure
    for name, num, den in (
        ("ratio_step_to_floor", "rk4_step_us", "compiled_floor_us"),
        ("ratio_loop_step_to_floor", "rk4_step_loop_us", "compiled_floor_us"),
        ("ratio_computed_torque_step_to_floor", "rk4_step_computed_torque_us", "compiled_floor_us"),
        ("ratio_step_to_python_floor", "rk4_step_us", "floor_step_us"),
    ):
        per_round = [a / b for a, b in zip(rows[num], rows[den])]
        out[name] = statistics.median(per_round)
        out[name + "_min"], out[name + "_max"] = min(per_round), max(per_round)
    return out


def controller_cost(robot: Robot, number: int, repeat: int) -> dict[str, float]:
    """µs per ANFNFSMC evaluation with its nominal terms: the loop's path (kernel + one RNEA) and
    the public call ``ctrl(t, q, q̇, ref, x_c)``."""
    ctrl = ANFNFSMC(robot)
    n = robot.nv
    q, v, _ = _state(robot, np.random.default_rng(2))
    ref = Sinusoid(offset=[0.1] * n, amplitude=[0.2] * n, frequency=0.5)  # type: ignore[arg-type]
    r = np.ascontiguousarray(np.array(ref(0.3)))
    xc = np.array([0.5, 0.2, 0.1])
    y = np.concatenate([q, v, xc])
    out = np.empty(2 * n + 3)
    m, d = robot.model, robot.data
    ev = ctrl.evaluate

    def fast():
        ev(0.3, y, r, out)
        return pin.rnea(m, d, q, v, out[:n])

    rr = ref(0.3)
    qc = robot.configuration(q)
    a = np.zeros(n)
    step_us, rnea_us = [], []
    for _ in range(repeat):  # ctrl.step and one pin.rnea in alternation: the target is their ratio
        step_us.append(_per_call_us(lambda: ctrl.step(0.3, y, r), number, 1))
        rnea_us.append(_per_call_us(lambda: pin.rnea(m, d, qc, v, a), number, 1))
    return {
        "controller_us": _per_call_us(fast, number, repeat),
        "controller_step_us": statistics.median(step_us),
        "controller_rnea_us": statistics.median(rnea_us),
        "ratio_step_call_to_rnea": statistics.median(step_us) / statistics.median(rnea_us),
        "controller_call_us": _per_call_us(lambda: ctrl(0.3, q, v, rr, xc), number, repeat),
    }


class _TimedLoop:
    """A compiled loop whose ``run`` calls (each a chunk of steps in C++) are timed into ``spent``."""

    def __init__(self, loop: Any, spent: list[float]) -> None:
        self._loop, self._spent = loop, spent

    def run(self, *args: Any) -> Any:
        t = time.perf_counter()
        try:
            return self._loop.run(*args)
        finally:
            self._spent[0] += time.perf_counter() - t

    def __getattr__(self, name: str) -> Any:
        return getattr(self._loop, name)


def step_and_loop(robot: Robot, steps: int, **kw: Any) -> tuple[float, float]:
    """µs per step of :func:`rk4_step` (the whole ``simulate``) and of the time spent in the compiled
    loop itself (``ftsmc._loop``'s ``run``: the C++ closed loop, without Python's sampling of the
    reference and the disturbance per chunk and its building of the result), in the same runs."""
    spent = [0.0]
    loop_for = _compiled.loop_for
    _compiled.loop_for = lambda *a: _TimedLoop(loop_for(*a), spent)
    try:
        simulate_us = rk4_step(robot, steps, 1, loop_spent=spent, **kw)
    finally:
        _compiled.loop_for = loop_for
    return simulate_us, spent[0] / steps * 1e6


def rk4_step(
    robot: Robot,
    steps: int,
    repeat: int,
    log_every: int = 1,
    kind: str = "anfnfsmc",
    loop_spent: list[float] | None = None,
    engine: str = DEFAULT_ENGINE,
) -> float:
    """µs per closed-loop RK4 step (ANFNFSMC, or the law ``kind``, on the robot, plant = nominal + 10 %
    mass, the paper's disturbance, every ``log_every``-th step logged); ``kind = "python"`` is a Python
    law (PD + the nominal gravity from Pinocchio's Python call), called back from the loop."""
    n = robot.nv
    plant = _plant(robot)
    ctrl: Any
    if kind == "python":
        model, data = robot.model, robot.model.createData()

        def ctrl(t: float, q: np.ndarray, dq: np.ndarray, ref: Any) -> np.ndarray:
            qc = robot.configuration(q) if robot.nq != robot.nv else q
            return 100.0 * (ref[0] - q) + 20.0 * (ref[1] - dq) + pin.computeGeneralizedGravity(model, data, qc)
    else:
        ctrl = make_controller(kind, robot)
    if robot.name.startswith("two_link"):
        ref, q0 = PaperExponential(1.25), [2.0, 0.5]
    else:
        q_mid = robot.neutral() + 0.2
        ref = Sinusoid(offset=q_mid, amplitude=[0.2] * n, frequency=0.5)  # type: ignore[arg-type, assignment]
        q0 = q_mid + 0.1  # type: ignore[assignment]
    dt = 1e-4
    T = steps * dt
    simulate(plant, ctrl, ref, q0, T=10 * dt, dt=dt, engine=engine)  # warm up (compilation)
    if loop_spent is not None:
        loop_spent[0] = 0.0  # the compiled loop's time in the timed runs only
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        simulate(plant, ctrl, ref, q0, T=T, dt=dt, disturbance="paper", log_every=log_every, engine=engine)
        times.append((time.perf_counter() - t) / steps * 1e6)
    return statistics.median(times)


def engine_steps(robot: Robot, steps: int, rounds: int) -> dict[str, float]:
    """µs per closed-loop step (:func:`rk4_step`: ANFNFSMC in every RK4 stage) with ftsmc's plant and with
    MuJoCo's (``engine = "mujoco"``, RK4), measured in alternation round by round; the ratio per round, its
    median; ``{}`` without MuJoCo."""
    try:
        import mujoco  # noqa: F401  (the optional extra)
    except ImportError:
        return {}
    rows: dict[str, list[float]] = {"pinocchio": [], "mujoco": []}
    for engine in rows:
        rk4_step(robot, 10, 1, engine=engine)
    for _ in range(rounds):
        for engine in rows:
            rows[engine].append(rk4_step(robot, steps, 1, engine=engine))
    ratios = [b / a for a, b in zip(rows["pinocchio"], rows["mujoco"])]
    return {
        "step_us": statistics.median(rows["pinocchio"]),
        "mujoco_step_us": statistics.median(rows["mujoco"]),
        "ratio_mujoco_to_ftsmc": statistics.median(ratios),
        "ratio_min": min(ratios),
        "ratio_max": max(ratios),
    }


def paper_5_4_wall(repeat: int) -> float:
    plant, nominal = _two_link_pair()
    ctrl = ANFNFSMC(nominal)
    simulate(plant, ctrl, PaperExponential(1.25), [2.0, 0.5], T=1e-3, dt=1e-4)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        simulate(plant, ctrl, PaperExponential(1.25), [2.0, 0.5], T=6.0, dt=1e-4, disturbance="paper")
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def batch(B: int, steps: int, repeat: int, threads: int = 1) -> float:
    """µs per run-step with B two-link runs advanced together."""
    plant, nominal = _two_link_pair()
    ctrl = ANFNFSMC(nominal)
    rng = np.random.default_rng(3)
    q0s = np.array([2.0, 0.5]) + rng.uniform(-1, 1, (B, 2))
    dt = 1e-4
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        simulate_batch(
            plant,
            ctrl,
            PaperExponential(1.25),
            q0s,
            T=steps * dt,
            dt=dt,
            disturbance="paper",
            log_every=1,
            threads=threads,
        )
        times.append((time.perf_counter() - t) / (steps * B) * 1e6)
    return statistics.median(times)


def cold_start() -> dict[str, float]:
    """Seconds, each in a fresh interpreter: ``import ftsmc``; ``ftsmc paper --only 5.4`` with empty
    compilation caches (every kernel and entry point compiled, as in a fresh environment, where the
    installed packages' bytecode exists but nothing of ftsmc's is cached: ``PYTHONDONTWRITEBYTECODE``
    set, so no run writes any) and then warm: with the numba caches the cold run left and every
    module's bytecode cached (under a temporary ``PYTHONPYCACHEPREFIX``, filled by one untimed run)."""
    import subprocess
    import sys
    import tempfile

    imp = "import time; t = time.perf_counter(); import ftsmc; print(time.perf_counter() - t)"
    paper = (
        "import sys, time; t = time.perf_counter(); from ftsmc.cli import main; "
        "rc = main(['paper', '--only', '5.4', '--out', sys.argv[1], '--no-progress']); "
        "print(time.perf_counter() - t); sys.exit(rc)"
    )
    with tempfile.TemporaryDirectory() as d:
        cold = {
            **os.environ,
            "NUMBA_CACHE_DIR": os.path.join(d, "numba"),
            "FTSMC_CACHE_DIR": os.path.join(d, "ftsmc"),
            "MPLBACKEND": "Agg",
            "PYTHONDONTWRITEBYTECODE": "1",
        }
        warm = {**cold, "PYTHONPYCACHEPREFIX": os.path.join(d, "pycache")}
        warm.pop("PYTHONDONTWRITEBYTECODE")

        def seconds(code: str, env: dict[str, str], *args: str) -> float:
            p = subprocess.run(
                [sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, timeout=1200
            )
            if p.returncode != 0:
                raise FtsmcError(f"cold-start measurement failed: {p.stderr.strip()[-500:]}")
            return float(p.stdout.split()[-1])

        out = {
            "import_s_cold": seconds(imp, cold),
            "paper_5_4_s_cold": seconds(paper, cold, os.path.join(d, "paper_cold")),
        }
        seconds(paper, warm, os.path.join(d, "paper_prime"))  # fills the bytecode cache (untimed)
        out["import_s_warm"] = seconds(imp, warm)
        out["paper_5_4_s_warm"] = seconds(paper, warm, os.path.join(d, "paper_warm"))
    out["ratio_cold_to_warm"] = out["paper_5_4_s_cold"] / out["paper_5_4_s_warm"]
    return out


def peak_memory_mb(T: float, log_every: int) -> float:
    """Peak traced memory [MB] of a two-link 5.4-style run of horizon T at dt = 1e-4."""
    plant, nominal = paper_two_link(False), paper_two_link(True)
    ctrl = ANFNFSMC(nominal)
    simulate(plant, ctrl, PaperExponential(1.25), [2.0, 0.5], T=1e-3, dt=1e-4)
    gc.collect()
    tracemalloc.start()
    try:
        res = simulate(
            plant, ctrl, PaperExponential(1.25), [2.0, 0.5], T=T, dt=1e-4, disturbance="paper", log_every=log_every
        )
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    del res
    return peak / 1e6


def run(quick: bool = False, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Measure everything; ``quick`` uses fewer repeats and shorter runs (figures are noisier)."""
    say = progress or (lambda msg: None)
    number, repeat = (2000, 3) if quick else (20000, 7)
    steps = 1000 if quick else 5000
    srep = 3 if quick else 5
    threads = os.cpu_count() or 1
    out: dict[str, Any] = {
        "machine": {
            "python": platform.python_version(),
            "pinocchio": pin.__version__,
            "numpy": np.__version__,
            "cpu_count": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "platform": platform.platform(),
        },
        "quick": quick,
        "steps": steps,
    }
    for name in ROBOTS:
        say(f"robot {name}")
        robot = _robot(name)
        fs = floor_and_step(robot, number, steps, max(repeat, srep))
        c = controller_cost(robot, number, repeat)
        out[name] = {**fs, **c, "nv": robot.nv}
    say("MuJoCo's plant against ftsmc's")
    out["engines"] = {n: engine_steps(_robot(n), steps, max(repeat, srep)) for n in ("ur5", "panda")}
    say("cold start (fresh interpreters, empty compilation caches)")
    out["cold_start"] = cold_start()
    say("experiment 5.4 at dt = 1e-4")
    out["paper_5_4_wall_s"] = paper_5_4_wall(1 if quick else 3)
    say("batch")
    bsteps = 200 if quick else 1000
    out["batch_threads"] = threads
    sizes = (1, 16, 256, 1024)
    for B in sizes:  # compile and warm up
        batch(B, 10, 1, threads=1 if B == 1 else threads)
    rounds_b: dict[int, list[float]] = {B: [] for B in sizes}
    for _ in range(srep):  # in alternation: every size sees the same load
        for B in sizes:
            rounds_b[B].append(batch(B, bsteps, 1, threads=1 if B == 1 else threads))  # runs of one length
    out["batch"] = {str(B): statistics.median(v) for B, v in rounds_b.items()}
    out["batch_min_max"] = {str(B): [min(v), max(v)] for B, v in rounds_b.items()}
    out["batch_ratio_1024_to_single"] = out["batch"]["1024"] / out["batch"]["1"]
    say("cost per step against joints")
    scale = {}
    for name in ("two_link", "ur5", "panda", "panda8", "chain12", "chain24"):
        robot = _robot(name)
        fs = floor_and_step(robot, number // 4, steps // 2, srep)
        scale[name] = {
            "nv": robot.nv,
            "rk4_step_us": fs["rk4_step_us"],
            "compiled_floor_us": fs["compiled_floor_us"],
            "ratio": fs["ratio_step_to_floor"],
        }
    out["joints"] = scale
    say("memory")
    horizons = (6.0, 12.0) if quick else (6.0, 60.0)
    out["memory_mb"] = {
        "full_log_6s": peak_memory_mb(6.0, 1),
        **{f"log_every_1000_{int(T)}s": peak_memory_mb(T, 1000) for T in horizons},
    }
    cs = out["cold_start"]
    out["targets"] = {
        "rk4_step_le_1_5x_compiled_floor": {n: out[n]["ratio_step_to_floor"] <= 1.5 for n in ROBOTS},
        "ctrl_step_le_3x_rnea": {n: out[n]["ratio_step_call_to_rnea"] <= 3.0 for n in ROBOTS},
        "cold_paper_5_4_le_2x_warm": cs["ratio_cold_to_warm"] <= 2.0,
        "import_le_0_3_s": cs["import_s_warm"] <= 0.3,
        "batch_1024_le_0_5x_single": out["batch_ratio_1024_to_single"] <= 0.5,
        "mujoco_step_le_1_5x_ftsmc_step": {
            n: e["ratio_mujoco_to_ftsmc"] <= 1.5 for n, e in out["engines"].items() if e
        },
        "decimated_memory_flat": out["memory_mb"][f"log_every_1000_{int(horizons[1])}s"]
        <= 1.1 * out["memory_mb"][f"log_every_1000_{int(horizons[0])}s"] + 0.5,
    }
    return out


def report(res: dict[str, Any]) -> str:
    lines = [
        "robot       nv  aba   rnea  py-floor  C++floor  rk4/step  in-loop  /100-log  py-law   step/C++floor  "
        "loop/C++floor  law+rnea  step()  rnea  call()"
    ]
    for n in ROBOTS:
        r = res[n]
        lines.append(
            f"{n:<10} {r['nv']:>3} {r['aba_us']:5.2f} {r['rnea_us']:5.2f} {r['floor_step_us']:8.2f} "
            f"{r['compiled_floor_us']:9.2f} {r['rk4_step_us']:9.2f} {r['rk4_step_loop_us']:8.2f} "
            f"{r['rk4_step_decimated_us']:9.2f} {r['rk4_step_python_law_us']:8.2f} {r['ratio_step_to_floor']:13.2f} "
            f"{r['ratio_loop_step_to_floor']:14.2f}  {r['controller_us']:8.2f} "
            f"{r['controller_step_us']:7.2f} {r['controller_rnea_us']:5.2f} {r['controller_call_us']:7.2f}"
        )
    cs = res["cold_start"]
    lines.append(
        f"cold start: import {cs['import_s_cold']:.2f} s (warm {cs['import_s_warm']:.2f} s); "
        f"`ftsmc paper --only 5.4` {cs['paper_5_4_s_cold']:.2f} s with empty caches, "
        f"{cs['paper_5_4_s_warm']:.2f} s with them ({cs['ratio_cold_to_warm']:.2f}x)"
    )
    lines.append(f"experiment 5.4 (6 s, dt = 1e-4, 60 000 steps): {res['paper_5_4_wall_s']:.2f} s wall")
    lines.append(
        f"batch (two-link, {res['batch_threads']} threads), µs per run-step: "
        + ", ".join(f"B={k}: {v:.2f}" for k, v in res["batch"].items())
        + f"  (B=1024 / single run = {res['batch_ratio_1024_to_single']:.2f})"
    )
    lines.append(
        "cost per step vs joints: "
        + ", ".join(
            f"{k} (nv={v['nv']}): {v['rk4_step_us']:.1f} µs = {v['ratio']:.2f} x C++ floor"
            for k, v in res["joints"].items()
        )
    )
    lines.append("peak memory [MB]: " + ", ".join(f"{k} {v:.2f}" for k, v in res["memory_mb"].items()))
    lines.append(
        "MuJoCo's plant (RK4, ANFNFSMC in every stage) against ftsmc's, µs per step: "
        + ", ".join(
            f"{n}: {e['mujoco_step_us']:.1f} against {e['step_us']:.1f} ({e['ratio_mujoco_to_ftsmc']:.2f}x)"
            for n, e in res.get("engines", {}).items()
            if e
        )
    )
    lines.append("targets: " + json.dumps(res["targets"]))
    return "\n".join(lines)


def readme_section(res: dict[str, Any], command: str) -> str:
    m = res["machine"]
    t = res["targets"]
    ok = lambda b: "met" if b else "**not met**"  # noqa: E731
    lines = [
        f"Measured by `{command}` on {m['cpu_count']} cores ({m['processor']}), Python {m['python']}, "
        f"Pinocchio {m['pinocchio']}, NumPy {m['numpy']}. µs are medians over rounds (min–max in brackets).",
        "",
        "In each round the floors and the steps are measured one after the other (same load); each ratio is "
        "taken round by round, its median over the rounds shown (min–max in brackets). The floor is "
        "what a step calls: per RK4 stage one nominal RNEA and one plant ABA, `4 (aba + rnea)`, called from "
        "Python and from C++. The step is ANFNFSMC's closed loop on the compiled loop with every sample "
        "logged, with every 100th logged, and with a Python law (PD + gravity, called back from the loop), "
        "each a run of "
        f"{res.get('steps', 5000):,} steps timed whole (`simulate`: the per-chunk sampling of the reference and "
        "the disturbance, and the result, included); the time of those runs spent in the compiled loop itself "
        "is beside it.",
        "",
        "| robot | nv | 4(aba+rnea) from Python | from C++ | RK4 step | of which in the compiled loop | step, 1/100 "
        "logged | step, Python law | step / C++ floor | compiled loop / C++ floor | computed-torque step / C++ "
        "floor | `ctrl.step` | one `pin.rnea` | `ctrl(...)` |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n in ROBOTS:
        r = res[n]
        lines.append(
            f"| {n} | {r['nv']} | {r['floor_step_us']:.2f} | {r['compiled_floor_us']:.2f} "
            f"({r['compiled_floor_us_min']:.2f}–{r['compiled_floor_us_max']:.2f}) | {r['rk4_step_us']:.2f} "
            f"({r['rk4_step_us_min']:.2f}–{r['rk4_step_us_max']:.2f}) | {r['rk4_step_loop_us']:.2f} | "
            f"{r['rk4_step_decimated_us']:.2f} | {r['rk4_step_python_law_us']:.2f} | {r['ratio_step_to_floor']:.2f} "
            f"({r['ratio_step_to_floor_min']:.2f}–{r['ratio_step_to_floor_max']:.2f}) | "
            f"{r['ratio_loop_step_to_floor']:.2f} | "
            f"{r['ratio_computed_torque_step_to_floor']:.2f} | {r['controller_step_us']:.2f} | "
            f"{r['controller_rnea_us']:.2f} | {r['controller_call_us']:.2f} |"
        )
    cs = res["cold_start"]
    lines += [
        "",
        "- The computed-torque step (the cheapest law: no powers) is the loop's own cost over the floor; what "
        "ANFNFSMC's step adds to it is its law (per joint and stage 6–8 `pow` of non-integer exponents, which "
        "cannot be shared without changing its results in the last bit).",
        "- Closed-loop step ≤ 1.5 × the C++ floor: "
        + ", ".join(f"{n} {ok(v)}" for n, v in t["rk4_step_le_1_5x_compiled_floor"].items())
        + "; `ctrl.step` ≤ 3 × one `pin.rnea` from Python: "
        + ", ".join(
            f"{n} {ok(v)} ({res[n]['ratio_step_call_to_rnea']:.2f}×)" for n, v in t["ctrl_step_le_3x_rnea"].items()
        )
        + ".",
        f"- Cold start, each in a fresh interpreter: `import ftsmc` {cs['import_s_cold']:.2f} s the first time, "
        f"{cs['import_s_warm']:.2f} s after (target ≤ 0.3 s: {ok(t['import_le_0_3_s'])}); `ftsmc paper --only 5.4` "
        f"{cs['paper_5_4_s_cold']:.2f} s with empty compilation caches (a fresh environment: every kernel "
        f"compiled) against {cs['paper_5_4_s_warm']:.2f} s warm, {cs['ratio_cold_to_warm']:.2f}× "
        f"(target ≤ 2×: {ok(t['cold_paper_5_4_le_2x_warm'])}).",
        f"- Experiment 5.4 (6 s at dt = 1e-4, 60 000 RK4 steps, ANFNFSMC alone): **{res['paper_5_4_wall_s']:.2f} s** "
        "wall.",
        *(
            [
                '- MuJoCo as the plant (`engine = "mujoco"`: `mj_step` with RK4, the law in each of its stages) '
                "against ftsmc's plant, the same run, in alternation, µs per step: "
                + ", ".join(
                    f"{n} {e['mujoco_step_us']:.2f} against {e['step_us']:.2f}, {e['ratio_mujoco_to_ftsmc']:.2f}× "
                    f"({e['ratio_min']:.2f}–{e['ratio_max']:.2f})"
                    for n, e in res.get("engines", {}).items()
                    if e
                )
                + " (target ≤ 1.5×: "
                + ", ".join(f"{n} {ok(v)}" for n, v in t.get("mujoco_step_le_1_5x_ftsmc_step", {}).items())
                + ")."
            ]
            if any(res.get("engines", {}).values())
            else []
        ),
        f"- Batch of two-link runs (each 1,000 steps, every step logged; sizes in alternation), "
        f"{res['batch_threads']} threads across runs, µs per run-step: "
        + ", ".join(f"B = {k}: {v:.2f}" for k, v in res["batch"].items())
        + f"; B = 1024 is {res['batch_ratio_1024_to_single']:.2f} × the single run's compiled step (B = 1, one "
        f"thread; target ≤ 0.5: {ok(t['batch_1024_le_0_5x_single'])}).",
        "- Cost per step against the number of joints: "
        + ", ".join(
            f"{k} ({v['nv']}): {v['rk4_step_us']:.1f} µs ({v['ratio']:.2f} × C++ floor)"
            for k, v in res["joints"].items()
        )
        + ".",
        "- Peak traced memory of the 5.4 run: "
        + ", ".join(f"{k.replace('_', ' ')}: {v:.2f} MB" for k, v in res["memory_mb"].items())
        + f" (decimated logging flat in the horizon: {ok(t['decimated_memory_flat'])}).",
    ]
    return "\n".join(lines) + "\n"


def update_readme(readme: str, res: dict[str, Any], command: str) -> None:
    """Replace the text between ``<!-- bench:begin -->`` and ``<!-- bench:end -->``."""
    from ._io import replace_marked_section

    replace_marked_section(readme, "bench", readme_section(res, command))


__all__ = ["readme_section", "report", "run", "serial_chain", "update_readme"]
