import os

import numpy as np
import pinocchio as pin
import pytest

import ftsmc

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("FTSMC_HEADLESS", "1")


@pytest.fixture(scope="session")
def plant():
    return ftsmc.paper_two_link(nominal=False)


@pytest.fixture(scope="session")
def nominal():
    return ftsmc.paper_two_link(nominal=True)


def prismatic_mass(mass: float = 1.0) -> ftsmc.Robot:
    """A file-free one-joint robot: a point mass on a prismatic joint along x, gravity along z.

    Its dynamics are exactly ``m ẍ = τ`` (M constant, C q̇ + G = 0).
    """
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slider")
    model.appendBodyToJoint(jid, pin.Inertia(mass, np.zeros(3), np.zeros((3, 3))), pin.SE3.Identity())
    model.addBodyFrame("mass", jid, pin.SE3.Identity(), 0)
    return ftsmc.Robot(model, "slider", {"kind": "test"}, end_effector="mass")
