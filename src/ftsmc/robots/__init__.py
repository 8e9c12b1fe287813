r"""Robot models: a Pinocchio model with the nominal terms a controller needs.

A :class:`Robot` wraps one ``pinocchio.Model``. A closed loop uses two of them: the
*plant* (the true robot, integrated with ``aba``) and the *nominal* model the
controller believes (``crba`` for ``M0``, ``nonLinearEffects`` for ``C0 q̇ + G0``,
``computeGeneralizedGravity`` for ``G0``). :meth:`Robot.perturbed` makes a plant from a
nominal model: per-link mass/inertia scale and an end-effector payload [kg].

Robots come from example-robot-data (6.x, which ships URDFs and meshes only; the files
are located through the installed distribution, no loader package needed), from any
URDF path, or from the paper's two-link arm in ``robots/two_link/``.
"""

from __future__ import annotations

from .checks import MAX_LINK_INERTIA, MAX_LINK_MASS, check_inertia, check_urdf, missing_meshes
from .loading import MAX_STIFFNESS, SIDECAR_KEYS, load_robot, read_arm_file, read_sidecar, robot_from_source
from .model import Robot, default_end_effector, frame_id
from .packages import _ERD_ROBOTS as _ERD_ROBOTS  # what other modules and tests reach for
from .packages import MAX_CRAWL, TWO_LINK, find_package, resolve_mesh, robot_names
from .packages import _erd_share as _erd_share
from .packages import _two_link_dir as _two_link_dir
from .two_link import TwoLinkParameters, paper_two_link, two_link_parameters

__all__ = [
    "MAX_STIFFNESS",
    "MAX_CRAWL",
    "MAX_LINK_INERTIA",
    "MAX_LINK_MASS",
    "Robot",
    "SIDECAR_KEYS",
    "TWO_LINK",
    "TwoLinkParameters",
    "check_inertia",
    "check_urdf",
    "default_end_effector",
    "find_package",
    "frame_id",
    "load_robot",
    "missing_meshes",
    "paper_two_link",
    "read_arm_file",
    "read_sidecar",
    "resolve_mesh",
    "robot_from_source",
    "robot_names",
    "two_link_parameters",
]
