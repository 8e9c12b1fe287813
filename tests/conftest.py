import os

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import settings as _hsettings

import ftsmc

# CI runs the same examples every time (a red CI then means a real regression); locally
# FTSMC_HYPOTHESIS=thorough multiplies the examples to hunt for new failures.
_hsettings.register_profile("ci", derandomize=True, print_blob=True)
_hsettings.register_profile("thorough", max_examples=2000, deadline=None)
_hsettings.load_profile(os.environ.get("FTSMC_HYPOTHESIS", "ci" if os.environ.get("CI") else "default"))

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


# ----------------------------------------------------------------------------- leak check
def _descendants(root: int) -> list[int]:
    from run_isolated import proc_table

    kids: dict[int, list[int]] = {}
    for pid, (state, ppid, _sid) in proc_table().items():
        if state != "Z":
            kids.setdefault(ppid, []).append(pid)
    out, todo = [], [root]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def pytest_sessionfinish(session, exitstatus):
    """After the suite: no process started by it is left and none of them listens on a port."""
    import subprocess
    import time

    me = os.getpid()
    deadline = time.monotonic() + 10

    def ours_now():
        # multiprocessing's resource tracker lives as long as this interpreter and exits with it;
        # tests/run_isolated.py checks after the interpreter is gone that nothing at all is left
        out = []
        for p in _descendants(me):
            try:
                cmd = open(f"/proc/{p}/cmdline").read()
            except OSError:
                continue
            if "multiprocessing.resource_tracker" not in cmd:
                out.append(p)
        return out

    left = ours_now()
    while left and time.monotonic() < deadline:
        time.sleep(0.2)
        left = ours_now()
    # the ss child of this check itself is not counted
    listening = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True).stdout
    ours = [line for line in listening.splitlines() if any(f"pid={p}," in line for p in left + [me])]
    if left or ours:
        session.config.pluginmanager.get_plugin("terminalreporter").write_line(
            f"LEAK: processes left by the test suite: {left}; listening sockets: {ours}", red=True
        )
        session.exitstatus = 1
