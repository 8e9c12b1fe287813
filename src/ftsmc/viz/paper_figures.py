"""The figures of Section 5 (Figures 1–13), drawn from runs, never from stored numbers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from .plots import joint_panels, save_figure

_SECTIONS = {
    "5.1": (2, "different initial states"),
    "5.2": (5, "different desired signals"),
    "5.3": (8, "different parameters"),
    "5.4": (11, "four controllers"),
}


def figure1(motions: dict[str, tuple[np.ndarray, np.ndarray]], path: Path) -> Path:
    """Figure 1: x1(t) of the sliding motions of the three surfaces."""
    fig, ax = plt.subplots(figsize=(7.0, 3.6))
    for (label, (t, x)), style in zip(motions.items(), ["-", "--", "-."]):
        ax.plot(t, x, style, lw=1.6, label=label)
    ax.set_xlabel("Time [s]")
    ax.set_ylabel("x1 [rad]")
    ax.set_title("Figure 1: comparison of the three sliding surfaces (x1(0) = 5)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, path)


def section_figures(outcomes: dict[str, dict[str, Any]], out: Path, labels: dict[str, str] | None = None) -> list[Path]:
    """Figures 2–13 from the runs of each section; ``labels`` maps a case to its legend label
    (default: the case's name)."""
    labels = labels or {}
    files = []
    for sec, (first, what) in _SECTIONS.items():
        cases = outcomes.get(sec)
        if not cases:
            continue
        runs = {labels.get(k, k) if sec == "5.4" else k: oc.result for k, oc in cases.items() if oc.result is not None}
        if not runs:
            continue
        n = first
        files.append(
            save_figure(
                joint_panels(
                    runs,
                    "q",
                    "q{j} [rad]",
                    f"Figure {n}: position tracking performance with {what}"
                    if sec != "5.4"
                    else f"Figure {n}: position tracking performance under {what}",
                    desired=True,
                ),
                out / f"fig{n:02d}.png",
            )
        )
        files.append(
            save_figure(
                joint_panels(
                    runs,
                    "e",
                    "e{j} [rad]",
                    f"Figure {n + 1}: position tracking errors "
                    + (f"with {what}" if sec != "5.4" else f"under {what}"),
                ),
                out / f"fig{n + 1:02d}.png",
            )
        )
        if sec != "5.4":
            files.append(
                save_figure(
                    joint_panels(runs, "s", "s{j}", f"Figure {n + 2}: sliding surfaces versus time with {what}"),
                    out / f"fig{n + 2:02d}.png",
                )
            )
        else:
            t_end = max(float(r.t[-1]) for r in runs.values())
            window = (2.0, t_end) if t_end > 2.0 else (t_end / 3.0, t_end)
            files.append(
                save_figure(
                    joint_panels(
                        runs,
                        "e",
                        "e{j} [rad]",
                        "Figure 13: zoomed position tracking errors under four controllers "
                        f"(t ∈ [{window[0]:g}, {window[1]:g}] s)",
                        xlim=window,
                        zoom=True,
                    ),
                    out / "fig13.png",
                )
            )
    return files
