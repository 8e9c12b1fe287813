"""ftsmc identify against MuJoCo's own identification (``mujoco.sysid``) on one log, side by side.

The log: a Panda-like arm (panda_bare's links) in MuJoCo (RK4, dt = 1 ms) whose rotor inertia, damping and
frictionloss only a generated MJCF holds, driven 30 s through ``ftsmc excite``'s excitation under computed
torque, logged as its sensors would (20-bit encoders, 0.05 N·m torque noise, no velocity column). Both
contenders get that log: ftsmc identify all of it; ``mujoco.sysid`` (rollout-based nonlinear least squares)
20 windows of 0.5 s spread over it, each started from the logged angles and a velocity differentiated from
them, the logged torques as its controls and the logged angles as its sensors, its 21 parameters started
from one guess (armature 0.1 kg·m², damping 0.5 N·m·s/rad, frictionloss 0.3 N·m). Timed interleaved:
identify, sysid, identify (the figure for identify is the faster of its two runs).

Needs the benchmark extra: ``pip install -e ".[bench]"`` (mujoco[sysid]).

    python benchmarks/identify_vs_sysid.py
"""

from __future__ import annotations

import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import ftsmc
from ftsmc.identification import excite, identify, measured
from ftsmc.plants.mujoco import spec_from_robot

TRUE = {
    "armature": np.array([0.30, 0.25, 0.20, 0.18, 0.12, 0.10, 0.08]),
    "damping": np.array([1.5, 1.2, 1.0, 0.8, 0.5, 0.4, 0.3]),
    "friction": np.array([0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2]),
}
WINDOWS, WINDOW_S = 20, 0.5


def make_log(folder: Path):
    nominal = ftsmc.load_robot("panda_bare")
    spec = spec_from_robot(nominal.perturbed(armature=TRUE["armature"]), TRUE["damping"], TRUE["friction"])
    spec.compile()
    secret = folder / "secret.xml"
    secret.write_text(spec.to_xml())
    ex = excite(nominal, 30.0, seed=0)
    res = ftsmc.simulate(
        nominal,
        ftsmc.ComputedTorque(nominal, kp=2500.0, kd=100.0),
        ex.reference,
        ex.q0,
        T=30.0,
        dt=1e-3,
        engine="mujoco",
        mujoco={"mjcf": str(secret), "integrator": "rk4"},
    )
    return nominal, secret, measured(res, encoder_counts=2**20, torque_noise=0.05, seed=1)


def run_identify(nominal, log):
    t0 = time.perf_counter()
    ident = identify(nominal, [log])
    return ident, time.perf_counter() - t0


def run_sysid(secret: Path, log, names):
    import mujoco
    import mujoco.rollout as rollout  # noqa: F401  (sysid's rollouts)
    from mujoco import sysid
    from scipy.signal import butter, sosfiltfilt

    logging.getLogger("absl").setLevel(logging.ERROR)
    spec = mujoco.MjSpec.from_file(str(secret))
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.timestep = 1e-3
    for j in spec.joints:  # the guess, not the truth (MuJoCo 4's damping: [linear, …] coefficients)
        j.armature, j.frictionloss = 0.1, 0.3
        j.damping = [0.5, 0.0, 0.0]
    for n in names:
        spec.add_actuator(name=f"m_{n}", target=n, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        spec.add_sensor(name=f"{n}_pos", type=mujoco.mjtSensor.mjSENS_JOINTPOS, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                        objname=n)  # fmt: skip
    model = spec.compile()
    dt = float(np.median(np.diff(log.t)))
    sos = butter(4, 20.0, fs=1.0 / dt, output="sos")
    v = np.gradient(sosfiltfilt(sos, log.q, axis=0), dt, axis=0)  # the windows' initial velocities
    n_win = int(round(WINDOW_S / dt))
    starts = np.linspace(int(1.0 / dt), log.t.shape[0] - n_win - int(1.0 / dt), WINDOWS).astype(int)
    inits, ctrls, sensors, seqs = [], [], [], []
    for k, s in enumerate(starts):
        sl = slice(s, s + n_win + 1)
        t = log.t[sl] - log.t[s]
        inits.append(sysid.create_initial_state(model, log.q[s], v[s]))
        ctrls.append(sysid.TimeSeries(t, log.tau[sl]))
        sensors.append(sysid.TimeSeries.from_names(t, log.q[sl], model))
        seqs.append(f"w{k}")
    ms = sysid.ModelSequences("panda", spec, seqs, inits, ctrls, sensors)
    params = sysid.ParameterDict()
    for n in names:
        for field, guess, hi in (("armature", 0.1, 2.0), ("damping", 0.5, 10.0), ("frictionloss", 0.3, 5.0)):
            params.add(
                sysid.Parameter(
                    f"{n}_{field}", nominal=guess, min_value=1e-4, max_value=hi,
                    modifier=lambda s_, p, n=n, f=field: setattr(
                        s_.joint(n), f, [p.value[0], 0.0, 0.0] if f == "damping" else p.value[0]
                    ),
                )
            )  # fmt: skip
    residual_fn = sysid.build_residual_fn(models_sequences=[ms])
    t0 = time.perf_counter()
    opt, _ = sysid.optimize(initial_params=params, residual_fn=residual_fn, optimizer="mujoco", verbose=False)
    el = time.perf_counter() - t0
    est = {
        "armature": np.array([opt[f"{n}_armature"].value[0] for n in names]),
        "damping": np.array([opt[f"{n}_damping"].value[0] for n in names]),
        "friction": np.array([opt[f"{n}_frictionloss"].value[0] for n in names]),
    }
    return est, el


def worst(est):
    return {k: float(np.max(np.abs(est[k] - TRUE[k]) / TRUE[k])) for k in TRUE}


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        nominal, secret, log = make_log(Path(tmp))
        ident, t_a = run_identify(nominal, log)
        try:
            sys_est, t_s = run_sysid(secret, log, nominal.joint_names)
        except ImportError as exc:
            sys_est, t_s = None, float("nan")
            print(f"mujoco.sysid not available ({exc}): pip install -e '.[bench]'")
        _, t_b = run_identify(nominal, log)
    t_id = min(t_a, t_b)
    w = worst(ident.estimate)
    inside = all(np.all(np.abs(ident.estimate[k] - TRUE[k]) <= ident.interval[k]) for k in TRUE)
    print("worst relative error over the 7 joints (armature / damping / friction), time:")
    print(
        f"  ftsmc identify: {100 * w['armature']:.2f} % / {100 * w['damping']:.2f} % / {100 * w['friction']:.2f} %, "
        f"{t_id:.2f} s (runs {t_a:.2f} s, {t_b:.2f} s); every true value inside its 95 % interval: {inside}"
    )
    if sys_est is not None:
        ws = worst(sys_est)
        print(
            f"  mujoco.sysid:   {100 * ws['armature']:.2f} % / {100 * ws['damping']:.2f} % / "
            f"{100 * ws['friction']:.2f} %, {t_s:.2f} s ({WINDOWS} windows of {WINDOW_S} s)"
        )
        print(f"  identify is {t_s / t_id:.1f}x faster")


if __name__ == "__main__":
    main()
