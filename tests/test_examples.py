"""The examples and notebooks run headless (shortened with FTSMC_QUICK=1)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import ftsmc

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(
    "script",
    [
        "paper_two_link.py",
        "ur5_payload.py",
        "panda_tracking.py",
        "fixed_time_property.py",
        "custom_controller.py",
        "velocity_free.py",
    ],
)
def test_example_runs_and_writes_its_figures(script, tmp_path):
    env = {**os.environ, "FTSMC_QUICK": "1", "FTSMC_EXAMPLES_OUT": str(tmp_path), "MPLBACKEND": "Agg"}
    p = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script)],
        cwd=ROOT / "examples",
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    pngs = list(tmp_path.rglob("*.png"))
    assert pngs and all(f.stat().st_size > 10_000 for f in pngs)
    if script == "ur5_payload.py":
        for name in ("ANFNFSMC", "Controller 1", "Controller 2", "Controller 3", "Computed torque"):
            assert name in p.stdout
        assert "peak |τ|" in p.stdout
    if script == "fixed_time_property.py":
        d = tmp_path / "fixed_time_property"
        assert (d / "fixed_time_property.json").is_file() and (d / "sweep_gains" / "table.csv").is_file()
    if script == "velocity_free.py":
        for name in ("measured q̇ (full state)", "filtered difference", "Levant", "fixed time (URED)"):
            assert name in p.stdout
    if script == "custom_controller.py":
        for name in ("ANFNFSMC", "Slotine–Li", "PD + gravity (Python)", "gain sweep (one batched integration)"):
            assert name in p.stdout
        assert "batched run 1 equals the single run bit for bit: True" in p.stdout
    if script == "panda_tracking.py":
        assert (tmp_path / "panda_tracking" / "replay.html").stat().st_size > 1_000_000


def _kinova() -> str:
    """example-robot-data's Kinova arm: two of its six joints continuous (no position limits)."""
    import importlib.metadata

    share = importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")
    return f"{share}/example-robot-data/robots/kinova_description/robots/kinova.urdf"


@pytest.mark.parametrize(
    "name, arm", [("01_paper_two_link.ipynb", None), ("02_your_urdf.ipynb", None), ("02_your_urdf.ipynb", "kinova")]
)
def test_notebook_executes(name, arm, monkeypatch):
    """The notebooks run headless; the URDF notebook takes its arm from FTSMC_ARM, and runs on an arm with
    continuous joints (issue 36, 1: their None limits became nan and failed its check of the goal)."""
    import nbformat
    from nbclient import NotebookClient

    monkeypatch.setenv("FTSMC_QUICK", "1")
    if arm == "kinova":
        monkeypatch.setenv("FTSMC_ARM", _kinova())
        assert ftsmc.load_robot(_kinova()).continuous_joints
    nb = nbformat.read(ROOT / "notebooks" / name, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit notebooks without outputs"
    NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT / "notebooks")}}
    ).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    kinds = {k for o in outputs for k in o.get("data", {})}
    assert "image/png" in kinds
    if name == "02_your_urdf.ipynb":
        assert any("<iframe srcdoc=" in o.get("data", {}).get("text/html", "") for o in outputs)
    else:
        assert any("Proposed controller" in o.get("data", {}).get("text/markdown", "") for o in outputs)


def test_adaptive_start_study_runs():
    env = {**os.environ, "FTSMC_QUICK": "1", "MPLBACKEND": "Agg"}
    p = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "adaptive_start.py")],
        cwd=ROOT / "examples",
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Theorem 2: reaching within 1.769 s, settled within 4.035 s" in p.stdout
    assert p.stdout.count("settled ") == 4
