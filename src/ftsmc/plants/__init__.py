r"""The plants behind ftsmc's closed loop, as one seam: a :class:`Batch` (what every run of one job shares and
what each holds) goes to an :class:`Engine`, which advances the runs and returns what was logged
(:class:`Logged`). The engines register where they are defined, under the names ``RunOptions.engine`` takes
(:func:`ftsmc.options.register_engine`, :data:`ftsmc.options.ENGINES`): Pinocchio's ABA in the compiled loop
(:mod:`ftsmc.plants.pinocchio`), MuJoCo's step (:mod:`ftsmc.plants.mujoco`, the optional extra
``ftsmc[mujoco]``) and joints with elastic transmissions (:mod:`ftsmc.plants.flexible`). :func:`ftsmc.simulate`
builds the batch and runs the engine its options name; it never asks which engine it has.

Names: the batch's ``robot`` is the *plant-side* robot (the true dynamics, ``simulate``'s ``plant``); the
*engine* advances it; an engine's *per-job model* (MuJoCo's ``mjModel``, built from the robot or the user's MJCF,
``Batch.mjcf``) is the engine's own.
"""

# ruff: noqa: I001  (the engines' imports in registration order: the default engine first)
from __future__ import annotations

from .engine import Batch, Engine, Friction, Logged

# the built-in engines, each registered where it is defined
from . import pinocchio as pinocchio
from . import mujoco as mujoco
from . import flexible as flexible

__all__ = ["Batch", "Engine", "Friction", "Logged", "flexible", "mujoco", "pinocchio"]
