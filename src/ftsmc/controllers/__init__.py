"""Controllers: the proposed ANFNFSMC, its fixed-bound variant, the paper's Controllers 1–3,
computed torque, and any law a user defines (a :class:`Controller` subclass registers itself
under its ``kind``; a plain callable runs as a :class:`PythonLaw`). :func:`make_controller`
builds one by kind."""

from __future__ import annotations

from typing import Any

from ..errors import UnknownNameError
from ._jit import JIT, inv_norm_spd, inv_norm_spd_flat, psi_ratio, sign, stack_empty
from .anfnfsmc import ANFNFSMC, ANFNFSMCParams
from .base import MODEL_TERMS, REGISTRY, Controller, Params, Range, Ref, choice, gain, param
from .computed_torque import ComputedTorque, ComputedTorqueParams
from .controller1 import Controller1, Controller1Params
from .controller2 import Controller2, Controller2Params
from .controller3 import Controller3, Controller3Params
from .nfnfsmc import NFNFSMC, NFNFSMCParams
from .plugins import PluginError, load_plugin
from .python_law import ControllerOutputError, PythonLaw

#: the registry (kind -> class): the built-in laws and every Controller subclass defined since
CONTROLLERS = REGISTRY


def make_controller(kind: str, nominal, **params: Any) -> Controller:
    """Build a registered controller by ``kind`` on the ``nominal`` robot; ``params`` override the defaults."""
    if kind not in REGISTRY:
        raise UnknownNameError("controller", kind, sorted(REGISTRY))
    return REGISTRY[kind](nominal, **params)


__all__ = [
    "ANFNFSMC",
    "ANFNFSMCParams",
    "CONTROLLERS",
    "ComputedTorque",
    "ComputedTorqueParams",
    "Controller",
    "Controller1",
    "Controller1Params",
    "Controller2",
    "Controller2Params",
    "Controller3",
    "Controller3Params",
    "ControllerOutputError",
    "JIT",
    "MODEL_TERMS",
    "NFNFSMC",
    "NFNFSMCParams",
    "Params",
    "PluginError",
    "PythonLaw",
    "REGISTRY",
    "Range",
    "Ref",
    "choice",
    "gain",
    "inv_norm_spd",
    "inv_norm_spd_flat",
    "load_plugin",
    "make_controller",
    "param",
    "psi_ratio",
    "sign",
    "stack_empty",
]
