"""Regenerate the round trip of docs/identify.md: excite → simulate on MuJoCo with a secret MJCF (a stand-in
for the real arm) → identify → tune on the identified arm file → export. Every figure on the page is what
these commands printed; the page's marked section is replaced with them.

    python docs/identify/make.py            # about three minutes on 2 cores

It writes ``docs/identify/secret_panda.xml`` (the stand-in: panda_bare's links with rotor inertia, damping
and frictionloss that no ftsmc file holds), ``docs/identify/result/`` (what ``ftsmc identify`` wrote) and
the marked section of ``docs/identify.md``; the runs, the tune and the export go to a temporary folder.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT / "src"))

import ftsmc  # noqa: E402
from ftsmc._io import replace_marked_section  # noqa: E402
from ftsmc.plants.mujoco import spec_from_robot  # noqa: E402

#: the stand-in's secret values, per joint of the Panda
TRUE = {
    "armature": [0.30, 0.25, 0.20, 0.18, 0.12, 0.10, 0.08],
    "damping": [1.5, 1.2, 1.0, 0.8, 0.5, 0.4, 0.3],
    "friction": [0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2],
}


def run(cmd: list[str], shown: list[str], blocks: list[str], tail: int | None = None, keep=None, strip=()) -> str:
    """Run an ftsmc command, keep its output (its last ``tail`` lines, or the lines ``keep`` accepts) for the
    page, each folder of ``strip`` written relative."""
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "ftsmc.cli", *cmd], capture_output=True, text=True, env={
        **os.environ, "MPLBACKEND": "Agg"})  # fmt: skip
    el = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{shlex.join(['ftsmc', *cmd])} failed:\n{p.stderr}")
    text = p.stdout + p.stderr
    for folder in strip:
        text = text.replace(f"{folder}/", "")
    out = text.strip().splitlines()
    out = [ln for ln in out if keep(ln)] if keep else out
    out = out[-tail:] if tail else out
    blocks.append(f"```console\n$ {shlex.join(['ftsmc', *shown])}\n" + "\n".join(out) + f"\n```\n({el:.0f} s)\n")
    return p.stdout


def main() -> None:
    nominal = ftsmc.load_robot("panda_bare")
    spec = spec_from_robot(
        nominal.perturbed(armature=TRUE["armature"]), np.array(TRUE["damping"]), np.array(TRUE["friction"])
    )
    spec.compile()
    secret = HERE / "secret_panda.xml"
    secret.write_text(spec.to_xml())
    result = HERE / "result"
    blocks: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        w = Path(tmp)
        for seed, name in ((0, "excite"), (7, "excite_heldout")):
            cmd = ["excite", "--arm", "panda_bare", "--T", "30", "--seed", str(seed), "--out", str(w / name)]
            run(cmd, [*cmd[:-1], name], blocks if seed == 0 else [], strip=(w,))
        for name, ex in (("run", "excite"), ("run_heldout", "excite_heldout")):
            cmd = ["simulate", str(w / ex / "excitation.toml"), "--engine", "mujoco", "--mjcf", str(secret),
                   "--log-encoder-counts", "1048576", "--log-torque-noise", "0.05", "--no-progress",
                   "--out", str(w / name)]  # fmt: skip
            shown = ["simulate", f"{ex}/excitation.toml", "--engine", "mujoco", "--mjcf", "secret_panda.xml",
                     "--log-encoder-counts", "1048576", "--log-torque-noise", "0.05", "--out", name]  # fmt: skip
            run(cmd, shown, blocks if name == "run" else [], strip=(w, HERE),
                keep=lambda ln: ln.startswith(("wrote", "plant", "warning", "engine")))  # fmt: skip
        cmd = ["identify", "--arm", "panda_bare", "--log", str(w / "run" / "log.npz"), "--validate",
               str(w / "run_heldout" / "log.npz"), "--out", str(result)]  # fmt: skip
        run(cmd, ["identify", "--arm", "panda_bare", "--log", "run/log.npz", "--validate", "run_heldout/log.npz",
                  "--out", "result"], blocks, strip=(w, HERE))  # fmt: skip
        cmd = ["tune", "--arm", str(result / "arm.toml"), "--controller", "anfnfsmc", "--budget", "40", "--T", "1",
               "--seed", "1", "--workers", "2", "--no-progress", "--out", str(w / "tune")]  # fmt: skip
        run(cmd, [*cmd[:2], "result/arm.toml", *cmd[3:-1], "tune"], blocks, tail=12, strip=(w, HERE))
        cmd = ["export", "--controller", "anfnfsmc", "--arm", str(result / "arm.toml"), "--params-file",
               str(w / "tune" / "best.toml"), "--out", str(w / "export")]  # fmt: skip
        run(cmd, ["export", "--controller", "anfnfsmc", "--arm", "result/arm.toml", "--params-file", "tune/best.toml",
                  "--out", "export"], blocks, strip=(w, HERE))  # fmt: skip
    ident = ftsmc.load_robot(result / "arm.toml")
    rows = [
        "| joint | armature true / identified [kg·m²] | damping [N·m·s/rad] | friction [N·m] |",
        "|---|---|---|---|",
    ]
    errs = {k: [] for k in TRUE}
    for j, name in enumerate(ident.joint_names):
        cells = []
        for key, got in (
            ("armature", ident.armature),
            ("damping", ident.damping),
            ("friction", ident.coulomb_friction),
        ):
            errs[key].append(abs(got[j] - TRUE[key][j]) / TRUE[key][j])
            cells.append(f"{TRUE[key][j]:g} / {got[j]:.4g}")
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    worst = ", ".join(f"{k} {100 * max(v):.2f} %" for k, v in errs.items())
    body = (
        "\n".join(blocks)
        + "\nThe secret values against the identified arm file (`result/arm.toml`), worst joint: "
        + worst
        + ":\n\n"
        + "\n".join(rows)
        + "\n\n![measured and predicted torque](identify/result/fit.png)\n"
    )
    replace_marked_section(ROOT / "docs" / "identify.md", "roundtrip", body)
    print(f"wrote {ROOT / 'docs' / 'identify.md'} ({worst})")


if __name__ == "__main__":
    main()
