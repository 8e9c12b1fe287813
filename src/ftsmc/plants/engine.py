r"""The plant seam: what an engine receives (:class:`Batch`, its :class:`Friction`), what it returns
(:class:`Logged`) and what it is (:class:`Engine`); :mod:`ftsmc.plants` says how they fit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, NamedTuple, Protocol, Sequence

import numpy as np

from ..errors import ParameterError
from ..options import RunOptions


@dataclass(frozen=True)
class Friction:
    """The friction the loop applies at each joint, beyond the robot's rigid body: ``viscous`` [N·m·s/rad] and
    ``coulomb`` [N·m] (the run's own, ``RunOptions.friction``, plus the description's damping), the Coulomb term
    smoothed as ``tanh(q̇ / smoothing)`` [rad/s]; and the description's own Coulomb friction ``coulomb2`` [N·m],
    each joint smoothed by its ``smoothing2`` [rad/s] (``None``: none)."""

    viscous: np.ndarray
    coulomb: np.ndarray
    smoothing: float
    coulomb2: np.ndarray | None = None
    smoothing2: np.ndarray | None = None


@dataclass(frozen=True)
class Batch:
    """One job of runs, as an engine receives it: the plant-side ``robot``; one controller per run; the
    ``reference`` (planned) and ``disturbance`` they share; each run's start ``Q0``, ``DQ0`` (B, nv) and law
    states ``XC0`` (B, nc); the shared ``options``; the ``torque_limit`` per joint (None: none); the ``friction``
    (None: none); each run's noise generator (``rngs``; None without noise); the logged steps (``log_idx``);
    and ``mjcf``, the user's MJCF as :func:`ftsmc.plants.mujoco.read_mjcf` read it (MuJoCo's per-job model;
    None: built from ``robot``)."""

    robot: Any
    controllers: Sequence[Any]
    reference: Any
    disturbance: Any
    Q0: np.ndarray
    DQ0: np.ndarray
    XC0: np.ndarray
    options: RunOptions
    torque_limit: np.ndarray | None
    friction: Friction | None
    rngs: Sequence[Any] | None
    log_idx: np.ndarray
    mjcf: Any = None


class Logged(NamedTuple):
    """What an engine returns: the logged instants ``t`` (samples,), the states ``y`` (samples, B, ny), the
    reference ``r`` (samples, 3, nv), the sliding variables ``s`` and torques ``tau`` (samples, B, nv), the velocity
    estimate the law read ``v`` (or None: measured), the runs that diverged, ``dead`` (run → its error), and the
    plant's own states, ``plant_states`` (a :class:`~ftsmc.Result`'s array name → (samples, B, ·); None: none)."""

    t: np.ndarray
    y: np.ndarray
    r: np.ndarray
    s: np.ndarray
    tau: np.ndarray
    v: np.ndarray | None
    dead: dict[int, Any]
    plant_states: dict[str, np.ndarray] | None = None


def engine_table(name: str, table: Any, keys: dict[str, str]) -> list[tuple[str, Any]]:
    """An engine's options ``table`` (``RunOptions.<name>``) as its items, each key one of ``keys``."""
    if not isinstance(table, dict):
        raise ParameterError(name, f"be a table of {', '.join(keys)}", table)
    for key, value in table.items():
        if key not in keys:
            raise ParameterError(f"{name}.{key}", f"not be given (keys: {', '.join(keys)})", value)
    return list(table.items())


class Engine(Protocol):
    """A plant's engine: ``run(batch, progress, threads, on_diverged)`` advances every run of ``batch`` over
    ``batch.options``' steps and returns what was logged; ``on_diverged(controller, t, y, r, big)`` makes a run's
    divergence error; ``progress`` is ``True`` (a bar), a callable ``(done, total)`` or falsy.

    ``name`` is the name it registers under (:func:`ftsmc.options.register_engine`), spelled there only: other
    code that means this engine reads it off the engine. Two members are optional: an engine with options of its
    own (a table ``RunOptions.<name>``, a scenario's ``[<name>]``) has ``check_options(table) -> dict`` (the
    table checked, its values normalised; run once, when the options are), and ``describe(meta) -> str`` says
    what follows the engine's name where a run's plant is named in one line (from ``Result.meta``: its options),
    e.g. ``(rk4, arm.xml)`` on ``ftsmc simulate``'s screen.
    """

    name: str

    def run(self, batch: Batch, progress: Any, threads: int, on_diverged: Callable[..., Any]) -> Logged: ...


__all__ = ["Batch", "Engine", "Friction", "Logged", "engine_table"]
