r"""What ``ftsmc identify`` writes to its ``--out`` folder, all at once (a staged folder: the old outputs or
the complete new ones, never a mix):

- ``arm.toml``: an arm file (:func:`ftsmc.robots.read_arm_file`) naming the arm's description and the
  identified values keyed by joint name in its ``[identified]`` table, which replace every other source's;
  the logs' names, hashes and the date as comments. Every command takes it as ``--arm`` / ``--robot``.
- ``report.md``: the estimates ± their 95 % intervals, the fit's quality, the warnings.
- ``fit.png``: measured and predicted torque per joint.
- ``identified.json``: all of it as data (:meth:`Identification.to_json`), with the validation on held-out logs.
"""

from __future__ import annotations

import datetime
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .._io import staged_folder
from ..robots import read_arm_file
from .fit import PARAMETERS, Identification

#: an arm file's keys that hold joint dynamics: the identified table replaces them, so they are not carried
_JOINT_KEYS = ("armature", "damping", "friction", "identified", "mjcf", "srdf")


def arm_file_text(ident: Identification) -> str:
    """The identified arm file's text (see the module docstring)."""
    src = ident.robot.source
    data: dict[str, Any] = {}
    if isinstance(src.get("arm_file"), str) and Path(src["arm_file"]).is_file():
        urdf, extras = read_arm_file(src["arm_file"])
        data["urdf"] = urdf
        data.update({k: v for k, v in extras.items() if k not in _JOINT_KEYS})
    elif isinstance(src.get("named"), str):
        data["urdf"] = src["named"]
    else:
        data["urdf"] = str(src.get("urdf", ""))
    locked = src.get("locked_joints") or {}
    if locked and "lock_joints" not in data and not isinstance(src.get("named"), str):
        data["lock_joints"] = dict(locked)
    data["identified"] = ident.table()
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    head = [
        f"# {ident.robot.name}'s joint dynamics, identified by ftsmc identify on {date} from:",
        *(
            f"#   {g['name']}  sha256 {g['sha256'] or '(made in memory)'}  "
            f"({g['samples']} samples, {g['duration_s']:.6g} s)"
            for g in ident.logs
        ),  # fmt: skip
        f"# low-pass cutoff {ident.cutoff:.4g} Hz; the [identified] values replace every other source's "
        "(armature [kg·m²], damping [N·m·s/rad], friction [N·m]); their 95 % intervals are in report.md",
        "",
    ]
    return "\n".join(head) + tomli_w.dumps(data)


def report_text(ident: Identification, validation: list[dict[str, Any]] | None = None) -> str:
    """``report.md``: the estimate ± 95 % interval per joint and parameter, the fit's quality, the warnings."""
    lines = [
        f"# Identified joint dynamics: {ident.robot.name}",
        "",
        "Logs: "
        + "; ".join(f"`{g['name']}` ({g['samples']} samples, {g['duration_s']:.6g} s)" for g in ident.logs)
        + f". Low-pass cutoff {ident.cutoff:.4g} Hz; samples slower than {ident.velocity_threshold:g} rad/s (or five "
        "times a joint's friction smoothing) left out. Intervals: 95 %, the larger of the Newey–West and the block "
        "jackknife's, combined with the estimate's spread over other cutoffs and thresholds.",
        "",
        "| joint | armature [kg·m²] | damping [N·m·s/rad] | friction [N·m] | offset [N·m] | cond | residual RMS "
        "[N·m] | torque RMS [N·m] | samples |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for j, name in enumerate(ident.joint_names):
        cells = [f"{ident.estimate[k][j]:.5g} ± {ident.interval[k][j]:.2g}" for k in (*PARAMETERS, "offset")]
        lines.append(
            f"| {name} | " + " | ".join(cells) + f" | {ident.condition[j]:.3g} | {ident.residual_rms[j]:.3g} | "
            f"{ident.torque_rms[j]:.3g} | {int(ident.samples[j])} |"
        )
    if ident.payload is not None:
        pl = ident.payload
        com = ", ".join(f"{c:.4g} ± {h:.2g}" for c, h in zip(pl.com, pl.com_interval))
        text = f"Payload at `{pl.frame}` (a point mass): {pl.mass:.5g} ± {pl.mass_interval:.2g} kg, centre ({com}) m"
        lines += ["", text + " in the frame."]
    lines += ["", "![measured and predicted torque](fit.png)", ""]
    if validation:
        lines += [
            "## Held-out logs",
            "",
            "| log | joint | RMS error [N·m] | torque RMS [N·m] | relative |",
            "|---|---|---|---|---|",
        ]
        for val in validation:
            for j, name in enumerate(ident.joint_names):
                lines.append(
                    f"| {val['log']['name']} | {name} | {val['rms_error'][j]:.3g} | {val['torque_rms'][j]:.3g} | "
                    f"{100 * val['relative'][j]:.2f} % |"
                )
        lines.append("")
    lines += ["## Warnings", ""] + ([f"- {w}" for w in ident.warnings] or ["None: every parameter is excited."]) + [""]
    if ident.notes:
        lines += ["## Notes", ""] + [f"- {w}" for w in ident.notes] + [""]
    return "\n".join(lines)


def plot_fit(ident: Identification, path: Path) -> None:
    """``fit.png``: measured and predicted torque per joint (the first log)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    t, tau, hat = ident.fits[0]
    n = len(ident.joint_names)
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.6 * n + 0.8), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(t, tau[:, j], lw=0.8, label="measured (filtered)")
        ax.plot(t, hat[:, j], lw=0.8, ls="--", label="predicted")
        ax.set_ylabel(f"{ident.joint_names[j]}\n[N·m]", fontsize=8)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{ident.robot.name}: joint torque, measured and predicted by the identified model", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_outputs(
    ident: Identification, out: str | os.PathLike, validation: list[dict[str, Any]] | None = None
) -> Path:
    """Write ``arm.toml``, ``report.md``, ``fit.png`` and ``identified.json`` to ``out`` (all or none)."""
    out = Path(out)
    data = {**ident.to_json(), "validation": validation or []}
    with staged_folder(out) as stage:
        (stage / "arm.toml").write_text(arm_file_text(ident), encoding="utf-8")
        (stage / "report.md").write_text(report_text(ident, validation), encoding="utf-8")
        (stage / "identified.json").write_text(json.dumps(data, indent=1, default=_plain) + "\n", encoding="utf-8")
        plot_fit(ident, stage / "fit.png")
    return out


def _plain(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    raise TypeError(type(o).__name__)


__all__ = ["arm_file_text", "plot_fit", "report_text", "write_outputs"]
