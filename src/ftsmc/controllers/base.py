r"""The controller protocol.

A controller is a *pure* function of ``(t, q, q̇, ref, x_c)`` returning ``(τ, ẋ_c)``:
internal continuous states (adaptive gains, integrators) live in the explicit vector
``x_c`` whose derivative it returns, so the simulator integrates them with the same
RK4 as the robot, and a sampled-data loop can advance them at the control rate.
One-time data captured at ``t0`` comes from :meth:`Controller.initial_state`.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np

from ..robots import Robot
from .. import _validate as _v

Ref = tuple[np.ndarray, np.ndarray, np.ndarray]


class Controller(ABC):
    """Base class: holds the nominal model and validated, immutable parameters.

    Subclasses set :attr:`kind`, :attr:`Params` and implement :meth:`__call__` and
    :meth:`sliding_variable`.

    Args:
        nominal: the model the controller believes (``M0``, ``C0 q̇ + G0``, ``G0``).
        params: a parameter object of type :attr:`Params` (default: the paper's values).
    """

    kind: ClassVar[str]
    label: ClassVar[str]
    Params: ClassVar[type]

    def __init__(self, nominal: Robot, params: Any = None, **overrides: Any) -> None:
        if not isinstance(nominal, Robot):
            raise _v.ParameterTypeError("nominal", "an ftsmc.Robot", nominal)
        if params is None:
            params = self.Params(**overrides)
        elif overrides:
            params = dataclasses.replace(params, **overrides)
        if not isinstance(params, self.Params):
            raise _v.ParameterTypeError("params", f"{self.Params.__name__}", params)
        self.nominal = nominal
        self.params = params
        self.nv = nominal.nv
        self._model = nominal.model
        self._data = nominal.data

    # -- protocol ------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Length of the controller state ``x_c``."""
        return 0

    def initial_state(self, t0: float, q0: np.ndarray, dq0: np.ndarray, ref0: Ref) -> np.ndarray:
        """``x_c(t0)``; the default is zeros (adaptive gains start at 0, SPEC decision)."""
        return np.zeros(self.n_states)

    @abstractmethod
    def __call__(self, t: float, q: np.ndarray, dq: np.ndarray, ref: Ref,
                 xc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Torque ``τ`` [N·m] and controller-state derivative ``ẋ_c``."""

    @abstractmethod
    def sliding_variable(self, t: float, q: np.ndarray, dq: np.ndarray, ref: Ref,
                         xc: np.ndarray) -> np.ndarray:
        """The controller's sliding variable ``s`` per joint (the error itself if it has none)."""

    def state_names(self) -> list[str]:
        return [f"x{i}" for i in range(self.n_states)]

    # -- nominal terms ---------------------------------------------------------
    def nominal_terms(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(M0(q), C0(q, q̇) q̇ + G0(q))`` from Pinocchio's CRBA and nonLinearEffects."""
        import pinocchio as pin

        M = pin.crba(self._model, self._data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.nonLinearEffects(self._model, self._data, q, dq)
        return M, h

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "params": dataclasses.asdict(self.params)}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.nominal.name!r}, {self.params})"
