r"""Know the arm: its joints' rotor inertia (armature), viscous damping and Coulomb friction measured
from its own logs, with 95 % intervals, written as an arm file every command takes.

- :func:`read_log` reads a log (``.npz``, CSV, Parquet, an ftsmc ``run.npz``, a ROS 1/2 bag of
  ``sensor_msgs/msg/JointState``) into a :class:`Log`; :func:`measured` turns a simulated run into the
  log its sensors would have written (encoder quantisation, torque noise, no velocity).
- :func:`identify` fits them (inverse-dynamics least squares, :mod:`ftsmc.identification.fit`) into an
  :class:`Identification`; :func:`write_outputs` writes ``arm.toml``, ``report.md``, ``fit.png`` and
  ``identified.json``.
- :func:`excite` designs a Fourier excitation within the arm's limits (:mod:`ftsmc.identification.excite`).
"""

from __future__ import annotations

import math

import numpy as np

from .. import _validate as _v
from ..errors import ParameterError
from ..results import Result
from .excite import Excitation, excite, scenario_table
from .fit import PARAMETERS, Identification, choose_cutoff, identify, rigid_body
from .logs import DEFAULT_TOPIC, LOG_FORMATS, Log, LogError, read_log
from .output import write_outputs


def measured(result: Result, encoder_counts: int = 2**20, torque_noise: float = 0.05, seed: int = 0) -> Log:
    """The log a real arm's sensors would have written of ``result``: each angle rounded to its encoder's
    count (``encoder_counts`` per revolution, 2 … 2⁴⁰), Gaussian noise of ``torque_noise`` [N·m] (≥ 0) on
    each torque (seeded), no velocity column; joints named by the run."""
    counts = _v.positive("encoder_counts", encoder_counts, upper=2.0**40)
    if counts < 2 or counts != int(counts):
        raise ParameterError("encoder_counts", "be an integer in [2, 2^40]", encoder_counts)
    sigma = _v.nonnegative("torque_noise", torque_noise, upper=1e6)
    step = 2 * math.pi / counts
    rng = np.random.default_rng(seed)
    q = np.round(result.q / step) * step
    tau = result.tau + (rng.normal(0.0, sigma, result.tau.shape) if sigma > 0 else 0.0)
    names = result.meta.get("joint_names") or [f"joint{i + 1}" for i in range(result.nv)]
    return Log(result.t, q, tau, list(names), name="measured run")


__all__ = [
    "DEFAULT_TOPIC",
    "Excitation",
    "Identification",
    "LOG_FORMATS",
    "Log",
    "LogError",
    "PARAMETERS",
    "choose_cutoff",
    "excite",
    "identify",
    "measured",
    "read_log",
    "rigid_body",
    "scenario_table",
    "write_outputs",
]
