r"""A control law written as plain Python: any callable is a controller.

:func:`ftsmc.simulate` accepts, besides the compiled laws, any callable

- ``law(t, q, dq, ref) -> tau``: ``q`` joint angles [rad], ``dq`` velocities [rad/s], ``ref =
  (qd, dqd, ddqd)``, all arrays of shape ``(nv,)``; ``tau`` joint torques [N·m], shape ``(nv,)``;
- or, for a law with its own continuous states ``x`` (integrators, adaptive gains), a callable
  with an integer attribute ``n_states`` (or wrapped as ``PythonLaw(f, n_states=k, x0=...)``),
  called as ``law(t, q, dq, ref, x) -> (tau, dx)``; the simulator integrates ``x`` with the
  same RK4 as the robot (or, under zero-order hold, by forward Euler at the control rate).
  Its ``initial_state(t0, q0, dq0, ref0)`` method, if it has one, gives ``x(t0)``
  (default: ``x0``, or zeros).

Such a law runs on the same loop as the compiled laws (one Python call per run and RK4 stage, no
compilation) with the same RK4, zero-order hold, torque limits, noise, logging and
:class:`~ftsmc.Result` as the compiled laws. It has no sliding variable: ``Result.s`` is
``nan``. A return value of the wrong shape, or not finite, raises
:class:`ControllerOutputError` naming the law.
"""

from __future__ import annotations

import inspect
from typing import Any, Callable

import numpy as np

from .. import _validate as _v
from ..errors import ControllerOutputError, ParameterError, ParameterTypeError

Ref = tuple[np.ndarray, np.ndarray, np.ndarray]


class _Shown(str):
    """A text shown as it is in an error's ``got …`` (a signature, not a quoted string)."""

    def __repr__(self) -> str:
        return str(self)


class PythonLaw:
    """A Python callable as a controller (see the module's docstring for the two call forms).

    Args:
        law: the callable.
        n_states: length of the law's own state ``x`` (0: ``law(t, q, dq, ref) -> tau``).
        x0: ``x(t0)``, ``n_states`` values (default zeros, or ``law.initial_state(...)``).
        name: a label (default: the callable's name).
    """

    kind = "python"

    def __init__(self, law: Callable[..., Any], n_states: int = 0, x0: Any = None, name: str | None = None) -> None:
        if not callable(law):
            raise ParameterTypeError("law", "callable as law(t, q, dq, ref) -> tau", law)
        if isinstance(n_states, bool) or not isinstance(n_states, (int, np.integer)) or n_states < 0:
            raise ParameterError("n_states", "be an integer >= 0", n_states)
        self.law = law
        self.n_states = int(n_states)
        self.x0 = None if x0 is None else np.asarray(x0, dtype=float)
        if self.x0 is not None and self.x0.shape != (self.n_states,):
            raise ParameterError("x0", f"hold n_states = {self.n_states} values", x0)
        self.name = name or getattr(law, "__qualname__", None) or type(law).__name__
        self.label = self.name
        self._check_signature()

    def _check_signature(self) -> None:
        """A law that cannot be called with the simulator's arguments is refused here, naming it and
        the form it must have (a callable whose signature Python cannot tell is let through)."""
        try:
            sig = inspect.signature(self.law)
        except (TypeError, ValueError):
            return
        args = ["t", "q", "dq", "ref"] + (["x"] if self.n_states else [])
        try:
            sig.bind(*args)
        except TypeError:
            form = "law(t, q, dq, ref, x) -> (tau, dx)" if self.n_states else "law(t, q, dq, ref) -> tau"
            raise ParameterError(
                "law",
                f"be callable as {form}, ref = (qd, dqd, ddqd)"
                + (f", as its n_states = {self.n_states} says" if self.n_states else ""),
                _Shown(f"{self.name}{sig}"),
            ) from None

    @classmethod
    def wrap(cls, obj: Any) -> "PythonLaw":
        """``obj`` itself if a PythonLaw, else a PythonLaw around the callable ``obj``."""
        if isinstance(obj, cls):
            return obj
        if not callable(obj):
            raise ParameterTypeError("controller", "an ftsmc controller or a callable law(t, q, dq, ref) -> tau", obj)
        n = getattr(obj, "n_states", 0)
        if n is None:
            n = 0
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:  # 2.5 was truncated, "2" taken
            raise ParameterError(
                "n_states", f"be an integer >= 0 (the length of the law's own state; on {type(obj).__name__})", n
            )
        return cls(obj, int(n))

    def initial_state(self, t0: float, q0: np.ndarray, dq0: np.ndarray, ref0: Ref) -> np.ndarray:
        init = getattr(self.law, "initial_state", None)
        if callable(init):
            return self._array(init(t0, q0, dq0, ref0), self.n_states, "x0 from initial_state()", t0)
        return np.zeros(self.n_states) if self.x0 is None else self.x0.copy()

    def state_names(self) -> list[str]:
        names = getattr(self.law, "state_names", None)
        if isinstance(names, (list, tuple)) and len(names) == self.n_states:
            return [str(n) for n in names]
        return [f"x{i}" for i in range(self.n_states)]

    def _array(self, value: Any, n: int, what: str, t: float) -> np.ndarray:
        return _v.returned(f"controller {self.name!r}", what, value, n, t, ControllerOutputError)

    def __call__(
        self, t: float, q: np.ndarray, dq: np.ndarray, ref: Ref, xc: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(τ [N·m], ẋ)``, checked: shape ``(nv,)`` and ``(n_states,)``, finite."""
        if self.n_states:
            return self.checked(self.law(t, q, dq, ref, xc), q.shape[0], t)
        return self.checked(self.law(t, q, dq, ref), q.shape[0], t)

    def checked(self, out: Any, nv: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        """What the law returned at ``t`` (``tau``, or ``(tau, dx)`` with states) as ``(τ, ẋ)``, checked."""
        if self.n_states:
            if not (isinstance(out, (tuple, list)) and len(out) == 2):
                raise ControllerOutputError(
                    f"controller {self.name!r} returned {type(out).__name__} at "
                    f"t = {t:.6g} s; a law with n_states = {self.n_states} returns "
                    "(tau, dx)"
                )
            return (self._array(out[0], nv, "tau", t), self._array(out[1], self.n_states, "dx", t))
        return self._array(out, nv, "tau", t), np.zeros(0)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "name": self.name, "n_states": self.n_states}

    def __repr__(self) -> str:
        return f"PythonLaw({self.name!r}, n_states={self.n_states})"


__all__ = ["ControllerOutputError", "PythonLaw"]
