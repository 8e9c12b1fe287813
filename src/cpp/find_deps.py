"""Print, for CMakeLists.txt, Pinocchio's cmeel prefix, the folder holding Eigen's headers and the one
holding MuJoCo's, as a CMake list ``PREFIX;EIGEN;MUJOCO``: Pinocchio where the build's Python imports it
from, Eigen from cmeel-eigen wherever it is installed on the path (the build environment's, or beside
Pinocchio), MuJoCo's C headers from the mujoco-core wheel (``mujoco/include``; empty when it is absent:
the loop is then built without the MuJoCo plant)."""

import importlib.metadata
import importlib.util
import pathlib
import sys

spec = importlib.util.find_spec("pinocchio")
if spec is None or spec.origin is None:
    sys.exit("Pinocchio (the pin wheel) is not importable by the build's Python")
prefix = pathlib.Path(spec.origin).resolve().parents[4]  # cmeel.prefix/lib/python3.X/site-packages/pinocchio
candidates = [prefix / "include" / "eigen3"]
try:
    candidates.insert(
        0, pathlib.Path(str(importlib.metadata.distribution("cmeel-eigen").locate_file("cmeel.prefix/include/eigen3")))
    )
except importlib.metadata.PackageNotFoundError:
    pass
candidates += [pathlib.Path(p) / "cmeel.prefix" / "include" / "eigen3" for p in sys.path if p]
eigen = next((c for c in candidates if (c / "Eigen" / "Core").is_file()), None)
if eigen is None:
    sys.exit("Eigen's headers (the cmeel-eigen wheel) not found on " + ", ".join(map(str, candidates[:4])))
mujoco = next(
    (
        pathlib.Path(p) / "mujoco" / "include"
        for p in sys.path
        if p and (pathlib.Path(p) / "mujoco" / "include" / "mujoco" / "mujoco.h").is_file()
    ),
    None,
)
print(f"{prefix};{eigen.resolve()};{'' if mujoco is None else mujoco.resolve()}")
