"""Controllers: the proposed ANFNFSMC, its fixed-bound variant, the paper's Controllers 1–3,
and computed torque. :func:`make_controller` builds one by kind."""

from __future__ import annotations

from typing import Any, Literal

from ..errors import UnknownNameError
from .anfnfsmc import ANFNFSMC, NFNFSMC, ANFNFSMCParams
from .base import Controller
from .baselines import (ComputedTorque, ComputedTorqueParams, Controller1, Controller1Params, Controller2,
                        Controller2Params, Controller3, Controller3Params)

ControllerKind = Literal["anfnfsmc", "nfnfsmc", "controller1", "controller2", "controller3", "computed_torque"]

CONTROLLERS: dict[str, type[Controller]] = {
    c.kind: c for c in (ANFNFSMC, NFNFSMC, Controller1, Controller2, Controller3, ComputedTorque)
}


def make_controller(kind: ControllerKind, nominal, **params: Any) -> Controller:
    """Build a controller by ``kind`` on the ``nominal`` robot; ``params`` override the defaults."""
    if kind not in CONTROLLERS:
        raise UnknownNameError("controller", kind, sorted(CONTROLLERS))
    cls = CONTROLLERS[kind]
    if cls is NFNFSMC and "bound" in params:
        bound = params.pop("bound")
        return cls(nominal, None, bound=bound, **params)
    fields = set(cls.Params.__dataclass_fields__)
    unknown = sorted(set(params) - fields)
    if unknown:
        raise UnknownNameError(f"parameter of {kind}", unknown[0], sorted(fields))
    return cls(nominal, **params)


__all__ = ["ANFNFSMC", "ANFNFSMCParams", "CONTROLLERS", "ComputedTorque", "ComputedTorqueParams", "Controller",
           "Controller1", "Controller1Params", "Controller2", "Controller2Params", "Controller3",
           "Controller3Params", "ControllerKind", "NFNFSMC", "make_controller"]
