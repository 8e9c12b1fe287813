r"""The controller protocol.

A controller is a *pure* function of ``(t, q, q̇, ref, x_c)`` returning ``(τ, ẋ_c)``:
internal continuous states (adaptive gains, integrators) live in the explicit vector
``x_c`` whose derivative it returns, so the simulator integrates them with the same
RK4 as the robot, and a sampled-data loop can advance them at the control rate.
One-time data captured at ``t0`` comes from :meth:`Controller.initial_state`.
"""

from __future__ import annotations

import dataclasses
from abc import ABC
from typing import Any, Callable, ClassVar, Literal

import numpy as np
import pinocchio as pin

from ..robots import Robot
from .. import _validate as _v

Ref = tuple[np.ndarray, np.ndarray, np.ndarray]


class Controller(ABC):
    """Base class: holds the nominal model and validated, immutable parameters.

    Every law has the form ``τ = C0(q, q̇) q̇ + G0(q) + M0(q) a_cmd`` (the feed-forward (42)
    plus ``M0`` times a commanded acceleration), so a subclass only gives a compiled kernel
    (:mod:`ftsmc._kernels`) for ``a_cmd``, ``ẋ_c`` and ``s``; the torque is then one
    inverse-dynamics call of the nominal model, ``τ = rnea(q, q̇, a_cmd)``, which equals
    ``C0 q̇ + G0 + M0 a_cmd`` from CRBA and nonLinearEffects (``torque_path="crba"``) to
    rounding (checked by the tests).

    Args:
        nominal: the model the controller believes (``M0``, ``C0 q̇ + G0``, ``G0``).
        params: a parameter object of type :attr:`Params` (default: the paper's values).
    """

    kind: ClassVar[str]
    label: ClassVar[str]
    Params: ClassVar[type]
    kernel: ClassVar[Callable[..., None]]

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
        self._p = np.ascontiguousarray(self.param_vector(), dtype=float)
        self._kernel = type(self).kernel

    def param_vector(self) -> np.ndarray:
        """The parameters as the kernel's float vector (see :mod:`ftsmc._kernels`)."""
        return np.array([float(v) for v in dataclasses.astuple(self.params)], dtype=float)

    def aux(self, q: np.ndarray) -> float:
        """Per-call scalar the kernel needs besides the state (0 for most laws)."""
        return 0.0

    def evaluate(self, t: float, y: np.ndarray, r: np.ndarray, out: np.ndarray) -> None:
        """Fast path: write ``[a_cmd, s, ẋ_c]`` for ``y = [q, q̇, x_c]``, ``r = [qd; q̇d; q̈d]`` into ``out``."""
        self._kernel(t, y, r, self._p, self.aux(y[: self.nv]), out)

    # -- protocol ------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Length of the controller state ``x_c``."""
        return 0

    def initial_state(self, t0: float, q0: np.ndarray, dq0: np.ndarray, ref0: Ref) -> np.ndarray:
        """``x_c(t0)``; the default is zeros (adaptive gains start at 0, SPEC decision)."""
        return np.zeros(self.n_states)

    def command(self, t: float, q: np.ndarray, dq: np.ndarray, ref: Ref,
                xc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(a_cmd [rad/s²], ẋ_c, s)`` at one instant."""
        n = self.nv
        q = _v.vector("q", q, n, "joint positions")
        dq = _v.vector("dq", dq, n, "joint velocities")
        xc = _v.vector("xc", xc, self.n_states, "controller states") if self.n_states else np.zeros(0)
        if np.ndim(xc) != 1 or xc.shape[0] != self.n_states:
            raise _v.ShapeError("xc", self.n_states, np.shape(xc), "controller states")
        if not isinstance(ref, (tuple, list)) or len(ref) != 3:
            raise _v.ParameterTypeError("ref", "a tuple (qd, dqd, ddqd)", ref)
        r = np.stack([_v.vector(nm, x, n, "values") for nm, x in zip(("qd", "dqd", "ddqd"), ref)])
        t = _v.real("t", t)
        y = np.concatenate([q, dq, xc])
        out = np.empty(2 * n + self.n_states)
        self.evaluate(float(t), y, r, out)
        return out[:n].copy(), out[2 * n:].copy(), out[n:2 * n].copy()

    def torque(self, q: np.ndarray, dq: np.ndarray, a_cmd: np.ndarray,
               torque_path: Literal["rnea", "crba"] = "rnea") -> np.ndarray:
        """``τ = C0 q̇ + G0 + M0 a_cmd`` [N·m]: one RNEA, or CRBA + nonLinearEffects (the long way)."""
        n = self.nv
        q, dq = _v.vector("q", q, n, "joint positions"), _v.vector("dq", dq, n, "joint velocities")
        a_cmd = _v.vector("a_cmd", a_cmd, n, "accelerations")
        if torque_path not in ("rnea", "crba"):
            raise _v.UnknownNameError("torque_path", torque_path, ["rnea", "crba"])
        if torque_path == "rnea":
            return pin.rnea(self._model, self._data, q, dq, a_cmd).copy()
        M0, h0 = self.nominal_terms(q, dq)
        return h0 + M0 @ a_cmd

    def __call__(self, t: float, q: np.ndarray, dq: np.ndarray, ref: Ref,
                 xc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Torque ``τ`` [N·m] and controller-state derivative ``ẋ_c``."""
        a_cmd, dxc, _ = self.command(t, q, dq, ref, xc)
        tau = self.torque(q, dq, a_cmd) if np.all(np.isfinite(a_cmd)) else a_cmd
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(dxc))):
            raise _v.ParameterError("q, dq", "be states at which the law stays within double precision "
                                    "(it overflowed: a huge error raised to a high power)",
                                    np.concatenate([np.ravel(q), np.ravel(dq)]).tolist())
        return tau, dxc

    def sliding_variable(self, t: float, q: np.ndarray, dq: np.ndarray, ref: Ref,
                         xc: np.ndarray) -> np.ndarray:
        """The controller's sliding variable ``s`` per joint."""
        return self.command(t, q, dq, ref, xc)[2]

    def state_names(self) -> list[str]:
        return [f"x{i}" for i in range(self.n_states)]

    # -- nominal terms ---------------------------------------------------------
    def nominal_terms(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(M0(q), C0(q, q̇) q̇ + G0(q))`` from Pinocchio's CRBA and nonLinearEffects."""
        return self.nominal.mass_matrix(q), self.nominal.nonlinear_effects(q, dq)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "params": dataclasses.asdict(self.params)}

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.nominal.name!r}, {self.params})"
