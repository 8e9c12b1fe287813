"""The toolkit's exception family.

Every error ftsmc raises on purpose derives from :class:`FtsmcError`. Errors about
bad input also derive from :class:`ValueError` or :class:`TypeError`, so that
``except ValueError`` keeps working for callers that do not know about ftsmc.
Each keeps the offending values as attributes and says what would be valid.
"""

from __future__ import annotations

from typing import Any, Sequence


class FtsmcError(Exception):
    """Base class of every error raised by ftsmc."""


class ParameterError(FtsmcError, ValueError):
    """A parameter lies outside its allowed range.

    Attributes:
        name: the parameter's name.
        allowed: the allowed range or set, as text.
        value: the value that was given.
    """

    def __init__(self, name: str, allowed: str, value: Any, why: str = "") -> None:
        self.name = name
        self.allowed = allowed
        self.value = value
        reason = f" {why}" if why else ""
        super().__init__(f"{name} must {allowed}{reason}; got {value!r}")


class ShapeError(FtsmcError, ValueError):
    """An array has the wrong shape, e.g. ``expected 6 joint positions, got 3``."""

    def __init__(self, name: str, expected: Any, got: Any, what: str = "values") -> None:
        self.name = name
        self.expected = expected
        self.got = got
        super().__init__(
            f"{name}: expected {expected} {what}, got {got}" if what else f"{name}: expected {expected}, got {got}"
        )


class ParameterTypeError(FtsmcError, TypeError):
    """A parameter has the wrong type."""

    def __init__(self, name: str, expected: str, value: Any) -> None:
        self.name = name
        self.expected = expected
        self.value = value
        super().__init__(f"{name} must be {expected}; got {type(value).__name__} {value!r}")


class UnknownNameError(FtsmcError, ValueError):
    """A name (robot, frame, controller, case, ...) is not one of the known ones."""

    def __init__(self, kind: str, name: Any, choices: Sequence[str]) -> None:
        self.kind = kind
        self.name = name
        self.choices = list(choices)
        listed = ", ".join(self.choices)
        super().__init__(f"unknown {kind} {name!r}; choose one of: {listed}")


class RobotLoadError(FtsmcError, ValueError):
    """A robot description could not be loaded (malformed URDF, missing mesh, ...)."""


class SimulationDivergedError(FtsmcError, ArithmeticError):
    """A closed-loop run blew up.

    Attributes:
        t: the time at which the state stopped being finite or bounded [s].
        state: the last state ``[q, q̇, x_c]`` that was still finite.
    """

    def __init__(self, t: float, state: Any, reason: str, remedy: str) -> None:
        self.t = t
        self.state = state
        self.reason = reason
        self.remedy = remedy
        super().__init__(
            f"simulation diverged at t = {t:.6g} s: {reason}; last finite state {_short(state)}. Remedy: {remedy}"
        )


class KernelError(FtsmcError, RuntimeError):
    """A law's compiled kernel raised; the message names the law, the instant and its exception
    (chained as ``__cause__``)."""


class OutputError(FtsmcError, ValueError):
    """A user's callable (control law, disturbance, reference) returned something other than
    finite numbers of the expected shape; the message names it, the instant and what it returned."""


class ResourceError(FtsmcError, ValueError):
    """A job is larger than the memory budget; refused before it starts, with the estimate and the remedy."""


class ResultFileError(FtsmcError, ValueError):
    """A result file is malformed, truncated or carries objects that would need pickle."""


class PluginError(FtsmcError, ValueError):
    """A plugin file or module could not be imported."""


class ControllerOutputError(OutputError):
    """A Python control law returned something other than finite arrays of the expected shape."""


class BrowserError(FtsmcError, RuntimeError):
    """Chromium is missing, or failed while rendering."""


class SweepLockedError(FtsmcError, RuntimeError):
    """Another sweep is writing into the same folder."""


class SweepVersionError(FtsmcError, RuntimeError):
    """The folder's log was written by another version of ftsmc."""


class CompiledLoopMissingError(FtsmcError):
    """ftsmc's compiled loop is not built (or was built against another Pinocchio)."""


class ScenarioError(FtsmcError, ValueError):
    """A scenario (or scenario file) is invalid; the message names the key's path."""

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        super().__init__(f"{path}: {message}" if path else message)


class MissingMeshWarning(UserWarning):
    """Some of a robot's meshes were not found or not readable: a replay draws the others."""


def _short(x: Any) -> str:
    import numpy as np

    arr = np.asarray(x, dtype=float).ravel()
    with np.printoptions(precision=4, threshold=12, edgeitems=4):
        return np.array2string(arr, separator=", ", max_line_width=10**6)


__all__ = [
    "BrowserError",
    "CompiledLoopMissingError",
    "ControllerOutputError",
    "FtsmcError",
    "KernelError",
    "MissingMeshWarning",
    "OutputError",
    "ParameterError",
    "ParameterTypeError",
    "PluginError",
    "ResourceError",
    "ResultFileError",
    "RobotLoadError",
    "ScenarioError",
    "ShapeError",
    "SimulationDivergedError",
    "SweepLockedError",
    "SweepVersionError",
    "UnknownNameError",
]
