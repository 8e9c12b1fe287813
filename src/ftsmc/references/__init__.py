r"""Reference trajectories ``(qd, q̇d, q̈d)(t)``: closed forms with analytic derivatives (here), joint waypoints
planned within the arm's limits (:mod:`ftsmc.references.waypoints`) and end-effector paths through inverse
kinematics (:mod:`ftsmc.references.cartesian`).

A reference is any object with ``nv`` and ``__call__(t) -> (qd, dqd, ddqd)``; the ones here
are frozen dataclasses that also serialise with :meth:`to_dict`. A *plan* (``Waypoints``, ``Cartesian``) has
``plan(robot, q0, dq0)`` instead, which :func:`ftsmc.simulate` calls with the run's start.
"""

from __future__ import annotations

from .cartesian import Cartesian, PlannedCartesian, frame_errors
from .closed_form import (
    KINDS,
    MAX_ANGLE,
    Constant,
    Fourier,
    PaperExponential,
    Quintic,
    Reference,
    Sinusoid,
    reference_from_dict,
    sample_reference,
)
from .waypoints import PlannedReaching, PlannedWaypoints, Reaching, Waypoints, is_plan, plan_reference, reaching

__all__ = [
    "KINDS",
    "MAX_ANGLE",
    "Cartesian",
    "Constant",
    "Fourier",
    "PaperExponential",
    "PlannedCartesian",
    "PlannedReaching",
    "PlannedWaypoints",
    "Quintic",
    "Reaching",
    "Reference",
    "Sinusoid",
    "Waypoints",
    "frame_errors",
    "is_plan",
    "plan_reference",
    "reaching",
    "reference_from_dict",
    "sample_reference",
]
