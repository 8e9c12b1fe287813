"""Matplotlib figures of runs (headless-safe: the Agg backend is used unless one is set)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

import matplotlib

if os.environ.get("MPLBACKEND") is None and not os.environ.get("DISPLAY"):
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .._io import atomic_path  # noqa: E402
from ..verdict import joint_limits  # noqa: E402

_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#17becf", "#7f7f7f"]


def save_figure(fig, path: str | os.PathLike, dpi: int = 130) -> Path:
    """Save atomically (the old file or the complete new one) and close the figure."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png", bbox_inches="tight")
    plt.close(fig)
    return path


def joint_panels(
    runs: dict[str, Any],
    signal: str,
    ylabel: str,
    title: str,
    *,
    desired: bool = False,
    xlim: tuple[float, float] | None = None,
    zoom: bool = False,
    joints: Sequence[int] | None = None,
):
    """One panel per joint of ``signal`` (an attribute of a Result: q, e, s, tau, ...) for several runs.

    Args:
        runs: label → Result.
        signal: attribute name.
        ylabel: axis label with units, ``{j}`` replaced by the joint number.
        desired: also draw each run's desired signal ``qd`` (dashed, once if all agree).
        xlim: time window [s]; with ``zoom`` the y-range is fitted to that window.
    """
    first = next(iter(runs.values()))
    joints = list(range(first.nv)) if joints is None else list(joints)
    fig, axes = plt.subplots(len(joints), 1, figsize=(7.5, 2.6 * len(joints)), sharex=True, squeeze=False)
    for a, j in zip(axes[:, 0], joints):
        lo, hi = np.inf, -np.inf
        for i, (label, r) in enumerate(runs.items()):
            y = getattr(r, signal)[:, j]
            a.plot(r.t, y, color=_COLORS[i % len(_COLORS)], lw=1.3, label=label)
            if xlim is not None:
                m = (r.t >= xlim[0]) & (r.t <= xlim[1])
                if m.any():
                    lo, hi = min(lo, y[m].min()), max(hi, y[m].max())
        if desired:
            qds = [r.qd[:, j] for r in runs.values()]
            same = all(np.allclose(q, qds[0]) for q in qds)
            for i, r in enumerate(runs.values() if not same else [first]):
                a.plot(r.t, r.qd[:, j], "k--", lw=1.1, label="Desired signal" if i == 0 else None)
        a.set_ylabel(ylabel.format(j=j + 1))
        a.grid(alpha=0.3)
        if xlim is not None:
            a.set_xlim(*xlim)
            if zoom and np.isfinite(lo):
                pad = 0.1 * max(hi - lo, 1e-12)
                a.set_ylim(lo - pad, hi + pad)
        a.legend(loc="best", fontsize=8, ncol=2)
    axes[-1, 0].set_xlabel("Time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _robust_range(t: np.ndarray, y: np.ndarray) -> tuple[float, float] | None:
    """A y-range for ``y`` that a short spike at the start does not flatten: the extent after
    the first 5 % of the run, if the whole extent is more than 5 times larger (else None)."""
    if y.size == 0 or not np.all(np.isfinite(y)):
        return None
    later = y[t >= t[0] + 0.05 * (t[-1] - t[0])]
    if later.size == 0:
        return None
    full, rest = float(np.abs(y).max()), float(np.abs(later).max())
    if rest <= 0 or full <= 5.0 * rest:
        return None
    return -1.15 * rest, 1.15 * rest


def run_title(result) -> str:
    meta = result.meta
    ctrl = meta.get("controller") if isinstance(meta.get("controller"), dict) else {}
    plant = meta.get("plant") if isinstance(meta.get("plant"), dict) else {}
    name = str(plant.get("name", "the plant"))
    pert = (plant.get("source") or {}).get("perturbation") if isinstance(plant.get("source"), dict) else None
    if pert and "mass" not in name:
        name += f" (mass x{pert.get('mass_scale')}, payload {pert.get('payload')} kg)"
    extra = []
    if meta.get("disturbance") and (meta["disturbance"] or {}).get("kind") not in (None, "none"):
        extra.append(f"d: {meta['disturbance'].get('kind')}")
    if meta.get("control_period"):
        extra.append(f"ZOH {meta['control_period'] * 1e3:g} ms")
    if meta.get("delay"):
        extra.append(f"delay {meta['delay']} periods")
    if meta.get("friction"):
        extra.append("friction")
    return f"{ctrl.get('kind', 'controller')} on {name}" + (f" — {', '.join(extra)}" if extra else "")


def plot_result(result, path: str | os.PathLike | None = None, title: str | None = None):
    """The standard figure of one run: positions (solid) against the desired ones (dashed),
    errors, sliding variables, torques (with the torque limits applied, dotted, and a range that a
    first spike does not flatten: its peak is written on the panel) and the controller's states
    with their units. Legends sit beside the panels, not on the curves. The title (default) names
    the controller, the plant with its mass scale and payload, and the disturbance, ZOH, delay or
    friction of the run."""
    from matplotlib.lines import Line2D

    has_xc = result.xc.shape[1] > 0
    rows = 5 if has_xc else 4
    fig, axes = plt.subplots(rows, 1, figsize=(9, 2.2 * rows), sharex=True)
    t = result.t
    for j in range(result.nv):
        c = _COLORS[j % len(_COLORS)]
        axes[0].plot(t, result.q[:, j], color=c, lw=1.2, label=f"q{j + 1}")
        axes[0].plot(t, result.qd[:, j], color=c, ls="--", lw=1.0)
        axes[1].plot(t, result.e[:, j], color=c, lw=1.2, label=f"e{j + 1}")
        axes[2].plot(t, result.s[:, j], color=c, lw=1.2, label=f"s{j + 1}")
        axes[3].plot(t, result.tau[:, j], color=c, lw=1.0, label=f"τ{j + 1}")
    axes[0].plot([], [], color="k", ls="--", lw=1.0, label="desired q_d")
    axes[0].set_ylabel("q (solid), q_d (dashed) [rad]")
    axes[1].set_ylabel("e = q − q_d [rad]")
    axes[2].set_ylabel("s (sliding variable)")
    axes[3].set_ylabel("τ [N·m]")
    limit = result.meta.get("torque_limit")
    if limit is not None:
        for j, lim in enumerate(np.broadcast_to(np.asarray(limit, float), (result.nv,))):
            for sign in (1, -1):
                axes[3].axhline(sign * lim, color=_COLORS[j % len(_COLORS)], ls=":", lw=0.9)
        axes[3].add_line(Line2D([], [], color="k", ls=":", lw=0.9, label="torque limit"))
    rng = _robust_range(t, result.tau)
    if rng is not None:
        k = np.unravel_index(np.argmax(np.abs(result.tau)), result.tau.shape)
        axes[3].set_ylim(*rng)
        axes[3].text(
            0.01,
            0.95,
            f"peak |τ| = {abs(result.tau[k]):.3g} N·m at t = {t[k[0]]:.3g} s (off scale)",
            transform=axes[3].transAxes,
            fontsize=7,
            va="top",
        )
    if has_xc:
        names = result.meta.get("state_names") or [f"x{i}" for i in range(result.xc.shape[1])]
        units = result.meta.get("state_units") or [""] * result.xc.shape[1]
        for i in range(result.xc.shape[1]):
            name = names[i] if i < len(names) else f"x{i}"
            unit = units[i] if i < len(units) else ""
            axes[4].plot(t, result.xc[:, i], lw=1.2, label=f"{name} [{unit}]" if unit else name)
        axes[4].set_ylabel("controller states")
    for a in axes:
        a.grid(alpha=0.3)
        if len(a.get_lines()) <= 24:
            a.legend(
                loc="upper left",
                bbox_to_anchor=(1.01, 1.0),
                fontsize=7,
                ncol=1 if result.nv <= 8 else 2,
                borderaxespad=0.0,
            )
    axes[-1].set_xlabel("Time [s]")
    fig.suptitle(run_title(result) if title is None else title, fontsize=10)
    fig.tight_layout()
    if path is not None:
        return save_figure(fig, path)
    return fig


def _plain_text(label: str) -> str:
    """A label shown as written: matplotlib reads ``$…$`` as mathematics (a user's label is untrusted
    input, escaped for the page it lands on)."""
    return str(label).replace("$", r"\$")


#: samples beyond this magnitude (or not finite) are left out of a curve: matplotlib cannot place them
DRAWABLE = 1e100


def _drawable(y: np.ndarray) -> np.ndarray:
    """``y`` with its non-finite and huge samples (a run that blew up) as NaN, which matplotlib leaves out."""
    y = np.asarray(y, dtype=float)
    return np.where(np.abs(y) < DRAWABLE, y, np.nan)


def plot_runs(
    runs: dict[str, Any],
    path: str | os.PathLike | None = None,
    title: str | None = None,
    frame_errors: dict[str, dict[str, Any]] | None = None,
):
    """Runs of one arm side by side, a column per joint: positions against the reference (dashed, once
    where the runs share it), errors, torques against the joint's limit (the run's ``torque_limit``, else
    its URDF effort limit; dotted) and velocities against the URDF velocity limit (dotted), each run one
    colour, named by its label. A limit a run broke is marked on the panel (its peak, in red).

    Args:
        runs: label → :class:`~ftsmc.Result`, all with the same joints (``nv``).
        path: where to save the figure (``.png``, ``.svg``, ``.pdf``), or None to return it.
        frame_errors: label → a run's frame path error (:func:`ftsmc.references.frame_errors`) for a bottom row
            across the columns: the frame's position [m] and orientation [rad] error from where the reference
            puts it, each run one colour (log scale).
    """
    items = [(_plain_text(k), r) for k, r in runs.items()]
    first = items[0][1]
    n = first.nv
    names = first.meta.get("joint_names") or [f"joint {j + 1}" for j in range(n)]
    rows = 5 if frame_errors else 4
    fig, grid = plt.subplots(rows, n, figsize=(max(6.0, 2.7 * n), 8.6 + 2.0 * (rows - 4)), sharex=True, squeeze=False)
    axes = grid[:4]
    same_ref = all(r.qd.shape == first.qd.shape and np.allclose(r.qd, first.qd) for _, r in items)

    def limit_of(r, key: str) -> np.ndarray:  # the torque's: the run's torque_limit where it clips, else the URDF's
        if key == "effort" and r.meta.get("torque_limit") is not None:
            return np.broadcast_to(np.asarray(r.meta["torque_limit"], dtype=float), (n,))
        return joint_limits(r.meta, key, n)

    for j in range(n):
        col = axes[:, j]
        for i, (label, r) in enumerate(items):
            c = _COLORS[i % len(_COLORS)]
            col[0].plot(r.t, _drawable(r.q[:, j]), color=c, lw=1.2, label=label)
            if not same_ref:
                col[0].plot(r.t, _drawable(r.qd[:, j]), color=c, ls="--", lw=0.9)
            col[1].plot(r.t, _drawable(r.e[:, j]), color=c, lw=1.1)
            col[2].plot(r.t, _drawable(r.tau[:, j]), color=c, lw=0.9)
            col[3].plot(r.t, _drawable(r.dq[:, j]), color=c, lw=1.0)
        for row, signal in enumerate(("q", "e", "tau", "dq")):
            bad = sum(int(np.sum(~(np.abs(getattr(r, signal)[:, j]) < DRAWABLE))) for _, r in items)
            if bad:  # a run that blew up: its non-finite or huge samples are left out of the curve, and said
                col[row].text(0.02, 0.05, f"{bad} non-finite or huge sample(s) not drawn", color="tab:red",
                              fontsize=7, transform=col[row].transAxes)  # fmt: skip
        if same_ref:
            col[0].plot(first.t, first.qd[:, j], "k--", lw=1.0, label="reference q_d")
        for row, key, signal in ((2, "effort", "tau"), (3, "velocity", "dq")):
            lims = {float(v) for v in (limit_of(r, key)[j] for _, r in items) if np.isfinite(v) and v < 1e5}
            # (nan: no limit; 1e5 or more: a placeholder such as the two-link arm's 1e6, no motor)
            for v in lims:
                for sign in (1, -1):
                    col[row].axhline(sign * v, color="k", ls=":", lw=0.9)
            peaks = [float(np.nanmax(np.abs(_drawable(getattr(r, signal)[:, j])), initial=0.0)) for _, r in items]
            peak = max(peaks)
            if lims and peak > min(lims) * (1 + 1e-9):
                who = items[int(np.argmax(peaks))][0]  # which run broke it, where several are drawn
                text = (f"{who}: " if len(items) > 1 else "") + f"peak {peak:.3g} > limit {min(lims):.3g}"
                col[row].text(0.02, 0.95, text, color="tab:red", fontsize=7, transform=col[row].transAxes,
                              va="top")  # fmt: skip
            if lims:  # keep the limits in view, a spike beyond them written on the panel instead
                span = 1.1 * min(max(max(lims), peak), 3 * max(lims))
                col[row].set_ylim(-span, span)
        col[0].set_title(_plain_text(names[j]), fontsize=9)
        for a in col:
            a.grid(alpha=0.3)
        col[-1].set_xlabel("Time [s]")
    for row, text in enumerate(("q [rad]", "e = q − q_d [rad]", "τ [N·m] (limit dotted)", "q̇ [rad/s] (limit dotted)")):
        axes[row, 0].set_ylabel(text)
    handles, names_ = axes[0, 0].get_legend_handles_labels()  # the runs' legend above the panels, not over them
    fig.legend(handles, names_, loc="upper center", ncol=min(len(names_), 6), fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 0.965))  # fmt: skip
    if frame_errors:  # one panel across the columns: the frame's path error of each run that has one
        gs = grid[4, 0].get_gridspec()
        for a in grid[4, :]:
            a.remove()
        ax = fig.add_subplot(gs[4, :])
        for i, (label, r) in enumerate(runs.items()):
            fe = frame_errors.get(label)
            if fe is None:
                continue
            c = _COLORS[i % len(_COLORS)]
            ax.semilogy(fe["t"], np.maximum(fe["position"], 1e-15), color=c, lw=1.0,
                        label=f"{_plain_text(label)}: position [m], max {fe['position_max']:.2e}")  # fmt: skip
            ax.semilogy(fe["t"], np.maximum(fe["orientation"], 1e-15), color=c, lw=0.8, ls="--",
                        label=f"orientation [rad], max {fe['orientation_max']:.2e}")  # fmt: skip
        ax.set_ylabel(f"{_plain_text(next(iter(frame_errors.values()))['frame'])} error")
        ax.set_xlabel("Time [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(_plain_text(title) if title is not None else f"{len(items)} run(s): " + run_title(first), fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.94), w_pad=0.4)
    if path is not None:
        return save_figure(fig, path)
    return fig


__all__ = ["joint_panels", "plot_result", "plot_runs", "run_title", "save_figure"]
