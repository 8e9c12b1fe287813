"""A closed-loop run as arrays, :class:`Result`, and its file format (``.npz``, no pickle).

The file holds the arrays of :data:`ARRAYS`, the inputs that produced the run as JSON
(``meta_json``) and the run's warnings (``warnings_json``); :meth:`Result.load` refuses
pickled objects, other files and malformed archives. A run made from a Scenario is re-run with
``Scenario.from_result(Result.load(path)).run()``.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ._io import atomic_path
from .errors import ParameterError, ResultFileError
from .metrics import Metrics, compute_metrics

ARRAYS = ("t", "q", "dq", "qd", "dqd", "e", "de", "s", "tau", "xc")
#: arrays a run holds only when it made them (a velocity estimate: ``sensing.velocity``; the motor side of a
#: flexible-joint plant: ``engine = "flexible"``)
OPTIONAL_ARRAYS = ("dq_est", "motor_q", "motor_dq")
FORMAT_VERSION = 1


@dataclass
class Result:
    """A closed-loop run as time-major arrays.

    Attributes:
        t: times [s], shape (N,).
        q, dq: joint positions [rad] and velocities [rad/s], (N, nv).
        qd, dqd: desired positions and velocities, (N, nv).
        e, de: tracking error ``q − qd`` and its rate, (N, nv).
        s: the controller's sliding variable, (N, nv).
        tau: the torque the integrator applied at each logged instant [N·m], (N, nv)
            (after saturation; at the last instant, the torque the controller asks for).
        xc: controller states (e.g. adaptive gains), (N, n_states).
        dq_est: the velocity estimate the law read [rad/s], (N, nv), with a velocity estimator
            (``sensing.velocity``; the estimate of the last control sample), else ``None``.
        motor_q, motor_dq: the motors' angles θ [rad] and velocities θ̇ [rad/s], (N, nv), of a
            flexible-joint plant (``engine = "flexible"``: :mod:`ftsmc.plants.flexible`), else ``None``.
        meta: the inputs that produced the run (JSON-serialisable), the plant's joint names and
            URDF limits.
        warnings: what the run says besides its arrays (:mod:`ftsmc.verdict`): joints not settled,
            torque saturated, effort / position / velocity limits broken; empty for a clean run.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    dqd: np.ndarray
    e: np.ndarray
    de: np.ndarray
    s: np.ndarray
    tau: np.ndarray
    xc: np.ndarray
    dq_est: np.ndarray | None = None
    motor_q: np.ndarray | None = None
    motor_dq: np.ndarray | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    warnings: list[dict[str, Any]] = field(default_factory=list)

    def __repr__(self) -> str:
        ctrl = self.meta.get("controller", {})
        kind = ctrl.get("kind", "?") if isinstance(ctrl, dict) else "?"
        plant = self.meta.get("plant", {})
        name = plant.get("name", "?") if isinstance(plant, dict) else "?"
        return (
            f"Result({kind} on {name!r}: {len(self.t)} samples over t = [{self.t[0]:.6g}, {self.t[-1]:.6g}] s, "
            f"nv = {self.nv}, {len(self.warnings)} warning(s))"
        )

    def to_pandas(self):
        """The run as a ``pandas.DataFrame`` indexed by time [s]: columns ``q_1 … q_n``, ``dq_*``,
        ``qd_*``, ``dqd_*``, ``e_*``, ``de_*``, ``s_*``, ``tau_*`` and the controller states by name
        (like python-control's ``TimeResponseData.to_pandas``). Needs pandas."""
        try:
            import pandas as pd
        except ImportError:
            from .errors import FtsmcError

            raise FtsmcError("Result.to_pandas needs pandas: pip install pandas") from None
        cols: dict[str, np.ndarray] = {}
        for k in ("q", "dq", "qd", "dqd", "e", "de", "s", "tau", "dq_est", "motor_q", "motor_dq"):
            arr = getattr(self, k)
            if arr is None:
                continue
            for j in range(arr.shape[1]):
                cols[f"{k}_{j + 1}"] = arr[:, j]
        names = self.meta.get("state_names") or [f"x{i}" for i in range(self.xc.shape[1])]
        for i in range(self.xc.shape[1]):
            cols[str(names[i]) if i < len(names) else f"x{i}"] = self.xc[:, i]
        return pd.DataFrame(cols, index=pd.Index(self.t, name="t"))

    def __iter__(self) -> Iterator[np.ndarray]:
        """Unpacks like a tuple: ``t, q, tau = result``."""
        return iter((self.t, self.q, self.tau))

    @property
    def nv(self) -> int:
        return self.q.shape[1]

    def metrics(self, error_tol: float = 1e-2, sliding_tol: float = 1e-2, t_end: float | None = None) -> Metrics:
        """Metrics over ``[t0, t_end]`` (default: the whole run); tolerances in [rad] and units of s."""
        sl = slice(None)
        if t_end is not None:
            t0 = float(self.t[0])
            if (
                isinstance(t_end, bool)
                or not isinstance(t_end, (int, float))
                or not (math.isfinite(t_end) and t_end > t0)
            ):
                raise ParameterError("t_end", f"be a time after the run's start t0 = {t0:g} s [s]", t_end)
            sl = slice(0, int(np.searchsorted(self.t, t_end, side="right")))
        dv = None if self.dq_est is None else self.dq_est[sl] - self.dq[sl]
        return compute_metrics(self.t[sl], self.e[sl], self.s[sl], self.tau[sl], error_tol, sliding_tol, dv)

    # -- files -------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write an ``.npz`` (no pickle) atomically: the old file or the complete new one."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
        arrays = {k: np.ascontiguousarray(getattr(self, k), dtype=float) for k in ARRAYS}
        for k in OPTIONAL_ARRAYS:
            if getattr(self, k) is not None:
                arrays[k] = np.ascontiguousarray(getattr(self, k), dtype=float)
        arrays["meta_json"] = np.array(json.dumps(self.meta, default=_json_default))
        arrays["warnings_json"] = np.array(json.dumps(self.warnings, default=_json_default))
        arrays["format_version"] = np.array(FORMAT_VERSION)
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)  # type: ignore[arg-type]
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Result":
        """Read a file written by :meth:`save`; refuses pickled objects and malformed files."""
        path = Path(path)
        if not path.is_file():
            raise ResultFileError(f"result file not found: {path}")
        try:
            with open(path, "rb") as fh:
                magic = fh.read(4)
        except OSError as exc:
            raise ResultFileError(f"{path} cannot be read: {exc.strerror}") from None
        if magic != b"PK\x03\x04":
            raise ResultFileError(
                f"{path} is not an ftsmc result: not an .npz archive (a run.npz written by "
                "ftsmc simulate, ftsmc paper or Result.save)"
            )
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in (*ARRAYS, "meta_json") if k not in z.files]
                if missing:
                    raise ResultFileError(f"{path} is not an ftsmc result: missing arrays {missing}")
                raw = {k: np.asarray(z[k]) for k in (*ARRAYS, *OPTIONAL_ARRAYS) if k in z.files}
                bad = [k for k, v in raw.items() if v.dtype.kind not in "fiu"]
                if bad:
                    raise ResultFileError(f"{path}: array {bad[0]} holds {raw[bad[0]].dtype} values, not real numbers")
                arrays = {k: v.astype(float) for k, v in raw.items()}
                meta = json.loads(str(z["meta_json"][()]))
                version = int(z["format_version"][()]) if "format_version" in z.files else FORMAT_VERSION
                warnings = json.loads(str(z["warnings_json"][()])) if "warnings_json" in z.files else []
        except ResultFileError:
            raise
        except ValueError as exc:
            if "pickle" in str(exc).lower():
                raise ResultFileError(f"{path} holds pickled objects; ftsmc never loads pickle") from None
            raise ResultFileError(f"{path} is malformed or truncated: {exc}") from None
        except (OSError, EOFError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
            raise ResultFileError(f"{path} is malformed or truncated: {exc}") from None
        except (NotImplementedError, RuntimeError) as exc:  # zipfile: an unknown compression, encryption
            raise ResultFileError(f"{path} is not an ftsmc result archive: {exc}") from None
        _check_loaded(path, arrays, meta, warnings, version)
        return cls(**arrays, meta=meta, warnings=warnings)


def _check_loaded(path: Path, arrays: dict[str, np.ndarray], meta: Any, warnings: Any, version: int) -> None:
    """What :meth:`Result.load` read is a run: a known format version, a finite, strictly increasing
    time axis of at least one sample, arrays of matching lengths and joint counts, finite
    positions and velocities, meta a table and warnings a list of tables (a file is untrusted input)."""
    if version != FORMAT_VERSION:
        raise ResultFileError(f"{path}: format_version {version}; this ftsmc reads version {FORMAT_VERSION}")
    t = arrays["t"]
    if t.ndim != 1 or t.shape[0] < 1:
        raise ResultFileError(f"{path}: the time axis t has shape {t.shape}, expected (N,) with N >= 1 samples")
    if not np.all(np.isfinite(t)) or (t.shape[0] > 1 and not np.all(np.diff(t) > 0)):
        raise ResultFileError(f"{path}: the time axis t is not finite and strictly increasing")
    n = t.shape[0]
    for k in ARRAYS[1:]:
        if arrays[k].ndim != 2 or arrays[k].shape[0] != n:
            raise ResultFileError(f"{path}: array {k} has shape {arrays[k].shape}, expected ({n}, ·)")
    nv = arrays["q"].shape[1]
    for k in OPTIONAL_ARRAYS:
        if k in arrays and (arrays[k].ndim != 2 or arrays[k].shape[0] != n):
            raise ResultFileError(f"{path}: array {k} has shape {arrays[k].shape}, expected ({n}, ·)")
    for k in ("dq", "qd", "dqd", "e", "de", "s", "tau", *(k for k in OPTIONAL_ARRAYS if k in arrays)):
        if arrays[k].shape[1] != nv:
            raise ResultFileError(f"{path}: array {k} has {arrays[k].shape[1]} columns, q has {nv} (one per joint)")
    for k in ("q", "dq"):
        if not np.all(np.isfinite(arrays[k])):
            raise ResultFileError(f"{path}: array {k} holds non-finite values")
    if not isinstance(meta, dict):
        raise ResultFileError(f"{path}: meta_json is a {type(meta).__name__}, not a table")
    check_meta(path, meta, nv)
    if not isinstance(warnings, list) or not all(isinstance(w, dict) for w in warnings):
        raise ResultFileError(f"{path}: warnings_json is not a list of tables")


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _numbers(x: Any, n: int, none_ok: bool) -> bool:
    """A list of n numbers (None allowed where ``none_ok``), or n = None for any length."""
    return isinstance(x, list) and len(x) == n and all(_number(v) or (none_ok and v is None) for v in x)


def check_meta(path: Path, meta: dict[str, Any], nv: int) -> None:
    """The entries of ``meta`` that a run's judgement reads as numbers or names (``ftsmc.verdict``), checked
    when present: a loaded run with a string where a number belongs is a malformed file, named as such, not
    a crash in the judgement."""

    def bad(key: str, expected: str) -> ResultFileError:
        return ResultFileError(f"{path}: meta {key} is {meta[key]!r}, expected {expected}")

    for key in ("dt", "t0"):
        if key in meta and not (_number(meta[key]) and math.isfinite(meta[key])):
            raise bad(key, "a finite number [s]")
    if "log_every" in meta and not (isinstance(meta["log_every"], int) and not isinstance(meta["log_every"], bool)
                                    and meta["log_every"] >= 1):  # fmt: skip
        raise bad("log_every", "an integer >= 1")
    if meta.get("torque_limit") is not None and not _numbers(meta["torque_limit"], nv, False):
        raise bad("torque_limit", f"none or {nv} limits [N·m]")
    if meta.get("friction_step") is not None and not _numbers(meta["friction_step"], nv, False):
        raise bad("friction_step", f"none or {nv} numbers")
    for key in ("joint_names", "state_names"):
        if key in meta and not (isinstance(meta[key], list) and all(isinstance(v, str) for v in meta[key])):
            raise bad(key, "a list of names")
    if "joint_names" in meta and len(meta["joint_names"]) != nv:
        raise bad("joint_names", f"{nv} names (one per joint)")
    limits = meta.get("limits")
    if limits is not None:
        if not isinstance(limits, dict):
            raise bad("limits", "a table of limits per joint")
        for k, v in limits.items():
            if v is not None and not _numbers(v, nv, True):
                raise ResultFileError(
                    f"{path}: meta limits.{k} is {v!r}, expected {nv} numbers or nulls (one per joint)"
                )
    for key in ("controller", "sensing", "actuator"):
        if meta.get(key) is not None and not isinstance(meta[key], dict):
            raise bad(key, "a table")


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return repr(o)


__all__ = ["ARRAYS", "FORMAT_VERSION", "OPTIONAL_ARRAYS", "Result", "check_meta"]
