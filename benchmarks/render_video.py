"""How long a 10 s recording at 30 fps (300 frames, 800x600) takes to render to MP4 headless on
this machine, for the paper's two-link arm and for the Panda (example-robot-data meshes).

    python benchmarks/render_video.py
"""

import tempfile
import time
from pathlib import Path

from ftsmc import Scenario
from ftsmc.viz.meshcat import Replay

cases = {
    "two-link": Scenario(T=10.0, dt=1e-3),
    "panda": Scenario(
        robot="panda",
        q0=[0.2, -0.5, 0.1, -2.0, 0.1, 1.6, 0.7],
        T=10.0,
        dt=1e-3,
        reference={
            "kind": "sinusoid",
            "amplitude": [0.3] * 7,
            "frequency": [0.4] * 7,
            "offset": [0.0, -0.3, 0.0, -1.8, 0.0, 1.6, 0.8],
        },
        disturbance={"kind": "none"},
    ),
}
with tempfile.TemporaryDirectory() as d:
    for name, scn in cases.items():
        res = scn.run()
        t0 = time.perf_counter()
        rp = Replay(res)
        t1 = time.perf_counter()
        path = rp.to_video(Path(d) / f"{name}.mp4", size=(800, 600), fps=30)
        t2 = time.perf_counter()
        print(
            f"{name}: 300 frames 800x600 -> {path.stat().st_size / 1e6:.2f} MB MP4 in {t2 - t1:.1f} s "
            f"(+ {t1 - t0:.1f} s building the recording)"
        )
