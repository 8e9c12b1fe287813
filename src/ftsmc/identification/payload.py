r"""A payload at a frame, fitted with the joints' parameters (``identify(..., payload_frame=F)``).

The payload is a point mass ``m`` [kg] at ``c`` [m] in frame ``F`` (its inertia about its own centre
neglected: the payload model of ftsmc's scenarios, right for a load small beside its distance from the
joints). Its ten dynamic parameters about the frame's parent joint, ``π(m, c) = m (1, c_j, |c_j|² 1 − c_j c_jᵀ)``
with ``c_j`` the centre in that joint's frame, enter every joint's torque through Pinocchio's joint-torque
regressor (``computeJointTorqueRegressor``, the parent joint's body's ten columns): linear in ``m`` for a
given ``c``. The fit is variable projection: for each ``c`` the weighted linear least squares of ``m`` and of
every joint's armature, damping, friction and offset (each joint's rows weighted by the inverse of its
residual RMS), and ``c`` by nonlinear least squares (``scipy.optimize.least_squares``) over it. Physically
consistent by construction once ``m > 0`` (a point mass), which is checked. 95 % intervals of the mass, the
centre and the joints' parameters come from the 10-block jackknife of the whole fit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..robots import Robot
from ..robots.model import frame_id


@dataclass
class Payload:
    """An identified payload at a frame: mass [kg] and centre of mass in the frame [m], each ± its 95 %
    half-width."""

    frame: str
    mass: float
    mass_interval: float
    com: np.ndarray
    com_interval: np.ndarray

    def to_json(self) -> dict[str, Any]:
        return {
            "frame": self.frame,
            "mass": self.mass,
            "mass_interval95": self.mass_interval,
            "com": self.com.tolist(),
            "com_interval95": self.com_interval.tolist(),
        }

    def table(self) -> dict[str, Any]:
        """The arm file's ``[identified.payload]``: ``frame``, ``mass`` [kg], ``com`` [m]."""
        return {"frame": self.frame, "mass": self.mass, "com": self.com.tolist()}


def regressor(rb: Robot, joint: int, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``(N, n, 10)``: each sample's torque per unit of the ten dynamic parameters of ``joint``'s body."""
    model, data = rb.model, rb.model.createData()
    cols = slice(10 * (joint - 1), 10 * joint)
    out = np.empty((q.shape[0], rb.nv, 10))
    simple = model.nq == model.nv
    for k in range(q.shape[0]):
        cfg = q[k] if simple else rb.configuration(q[k])
        out[k] = pin.computeJointTorqueRegressor(model, data, cfg, v[k], a[k])[:, cols]
    return out


def unit_parameters(placement: pin.SE3, com: np.ndarray) -> np.ndarray:
    """The dynamic parameters about the parent joint of a 1 kg point mass at ``com`` in the frame."""
    return placement.act(pin.Inertia(1.0, np.asarray(com, dtype=float), np.zeros((3, 3)))).toDynamicParameters()


def point_mass(robot: Robot, frame: str, mass: float, com: np.ndarray) -> pin.Inertia:
    """The payload as an inertia about (and in) its frame's parent joint."""
    f = robot.model.frames[frame_id(robot.model, frame)]
    return f.placement.act(pin.Inertia(float(mass), np.asarray(com, dtype=float), np.zeros((3, 3))))


def solve(
    placement: pin.SE3,
    Ypay: list[np.ndarray],
    Xj: list[np.ndarray],
    y: list[np.ndarray],
    w: np.ndarray,
    c0: np.ndarray,
) -> tuple[float, np.ndarray, list[np.ndarray]]:
    """``(mass, com, each joint's 4 parameters)`` of the variable-projection fit from the centre ``c0``."""
    from scipy.optimize import least_squares

    n = len(Xj)

    def linear(c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = unit_parameters(placement, c)
        blocks, rhs = [], []
        for j in range(n):
            row = np.zeros((Xj[j].shape[0], 1 + 4 * n))
            row[:, 0] = Ypay[j] @ u
            row[:, 1 + 4 * j : 5 + 4 * j] = Xj[j]
            blocks.append(w[j] * row)
            rhs.append(w[j] * y[j])
        A, b = np.vstack(blocks), np.concatenate(rhs)
        scale = np.maximum(np.linalg.norm(A, axis=0), 1e-300)
        x = np.linalg.lstsq(A / scale, b, rcond=None)[0] / scale
        return x, A, b

    def resid(c: np.ndarray) -> np.ndarray:
        x, A, b = linear(c)
        return A @ x - b

    sol = least_squares(resid, np.asarray(c0, dtype=float), method="lm", x_scale=0.05)
    x, _, _ = linear(sol.x)
    return float(x[0]), sol.x.copy(), [x[1 + 4 * j : 5 + 4 * j] for j in range(n)]


def jackknife_interval(values: np.ndarray, K: int, t95: float) -> np.ndarray:
    """The 95 % half-width of the block jackknife's estimates ``values`` (K, …)."""
    mean = values.mean(axis=0)
    return t95 * np.sqrt((K - 1) / K * np.sum((values - mean) ** 2, axis=0))


__all__ = ["Payload", "jackknife_interval", "point_mass", "regressor", "solve", "unit_parameters"]
