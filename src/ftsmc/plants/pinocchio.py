r"""Pinocchio's plant: the compiled loop's fixed-step RK4 over Pinocchio's ABA of the plant-side robot
(:func:`ftsmc._compiled.integrate`, ``src/cpp/loop.cpp``), registered as the engine ``"pinocchio"``.
"""

from __future__ import annotations

from typing import Any, Callable

from .. import _compiled
from ..options import DEFAULT_ENGINE, register_engine
from .engine import Batch, Logged


class PinocchioEngine:
    """The engine ``"pinocchio"``: RK4 over ``aba(robot, q, q̇, τ − friction + d)`` in the compiled loop."""

    name = DEFAULT_ENGINE

    def run(self, batch: Batch, progress: Any, threads: int, on_diverged: Callable[..., Any]) -> Logged:
        return Logged(*_compiled.integrate(batch, progress, threads, on_diverged))


ENGINE = register_engine(PinocchioEngine.name, PinocchioEngine())

__all__ = ["ENGINE", "PinocchioEngine"]
