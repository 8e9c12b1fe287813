"""ftsmc: fixed-time sliding-mode control of n-DOF robot manipulators, built on Pinocchio.

Quick use::

    import ftsmc
    plant = ftsmc.paper_two_link(nominal=False)          # the true arm
    ctrl = ftsmc.ANFNFSMC(ftsmc.paper_two_link(nominal=True))  # believes the nominal masses
    res = ftsmc.simulate(plant, ctrl, ftsmc.PaperExponential(1.25), q0=[2.0, 0.5],
                         T=6.0, dt=1e-4, disturbance="paper")
    res.metrics().iae  # [rad·s] per joint
"""

from __future__ import annotations

from ._compiled import differentiate
from ._version import __version__ as __version__
from .bounds import (
    SettlingBound,
    lemma3_tmax,
    remark1_bound_35,
    remark1_bound_40,
    theorem1_bound,
    theorem1_epsilon_term,
    theorem2_bound,
)
from .controllers import (
    ANFNFSMC,
    CONTROLLERS,
    NFNFSMC,
    ANFNFSMCParams,
    ComputedTorque,
    ComputedTorqueParams,
    Controller,
    Controller1,
    Controller1Params,
    Controller2,
    Controller2Params,
    Controller3,
    Controller3Params,
    make_controller,
)
from .disturbances import CallableDisturbance, NoDisturbance, PaperDisturbance, as_disturbance
from .errors import (
    FtsmcError,
    MissingMeshWarning,
    ParameterError,
    ParameterTypeError,
    ResultFileError,
    RobotLoadError,
    ShapeError,
    SimulationDivergedError,
    UnknownNameError,
)
from .export import ExportedLaw
from .functions import eta_exponent, gamma_exponent, lemma3_rhs, psi_eps, psi_ratio, sig
from .identification import Identification, identify
from .metrics import Metrics, compute_metrics, iae, itae, settling_time
from .references import Constant, Fourier, PaperExponential, Quintic, Reference, Sinusoid, reference_from_dict
from .results import Result
from .robots import Robot, TwoLinkParameters, check_urdf, load_robot, paper_two_link, robot_names, two_link_parameters
from .scenarios import Scenario, ScenarioError
from .simulate import simulate, simulate_batch
from .surfaces import FNFSM, NFNFSM, NFSM, NFNFSMTerms, sliding_motion
from .tune import TuneResult, tune

__all__ = [
    "differentiate",
    "ANFNFSMC",
    "ANFNFSMCParams",
    "CONTROLLERS",
    "CallableDisturbance",
    "ComputedTorque",
    "ComputedTorqueParams",
    "Constant",
    "Controller",
    "Controller1",
    "Controller1Params",
    "Controller2",
    "Controller2Params",
    "Controller3",
    "Controller3Params",
    "ExportedLaw",
    "FNFSM",
    "Fourier",
    "FtsmcError",
    "Metrics",
    "Identification",
    "MissingMeshWarning",
    "NFNFSM",
    "NFNFSMC",
    "NFNFSMTerms",
    "NFSM",
    "NoDisturbance",
    "PaperDisturbance",
    "PaperExponential",
    "ParameterError",
    "ParameterTypeError",
    "Quintic",
    "Reference",
    "Result",
    "ResultFileError",
    "Robot",
    "RobotLoadError",
    "Scenario",
    "ScenarioError",
    "SettlingBound",
    "ShapeError",
    "SimulationDivergedError",
    "Sinusoid",
    "TuneResult",
    "TwoLinkParameters",
    "UnknownNameError",
    "as_disturbance",
    "check_urdf",
    "compute_metrics",
    "eta_exponent",
    "gamma_exponent",
    "iae",
    "identify",
    "itae",
    "lemma3_rhs",
    "lemma3_tmax",
    "load_robot",
    "make_controller",
    "paper_two_link",
    "psi_eps",
    "psi_ratio",
    "reference_from_dict",
    "remark1_bound_35",
    "remark1_bound_40",
    "robot_names",
    "settling_time",
    "sig",
    "simulate",
    "simulate_batch",
    "sliding_motion",
    "theorem1_bound",
    "theorem1_epsilon_term",
    "theorem2_bound",
    "tune",
    "two_link_parameters",
]
