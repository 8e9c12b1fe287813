r"""Logs of an arm for identification: what its sensors recorded, read from the formats arms and
simulators write, checked where they are read (a log is untrusted input).

A :class:`Log` holds time stamps ``t`` [s], joint positions ``q`` [rad], joint torques ``tau`` [N·m],
optionally velocities ``v`` [rad/s], and the joints' names (one column each). :func:`read_log` reads:

- ``.npz``: arrays ``t`` (N,), ``q`` and ``tau`` (N, n), optional ``v`` (N, n), and ``joint_names``
  (n strings); or ftsmc's own ``run.npz`` (:class:`ftsmc.Result`: its ``q``, ``dq`` and the applied
  ``tau``, the plant's exact values, joints named by the run's meta). Never pickle.
- ``.csv`` and ``.parquet``: columns ``t``, ``q.<joint>``, ``tau.<joint>`` and optionally ``v.<joint>``.
- ROS 2 bags (a folder with ``metadata.yaml``, or its ``.db3`` / ``.mcap`` file) and ROS 1 ``.bag``
  files of ``sensor_msgs/msg/JointState`` on one topic (default ``/joint_states``), read with
  ``rosbags`` (pure Python, no ROS install): joints matched by name in every message (a message may
  list them in any order, hold a gripper's too, or carry only some of them: messages of one stamp are
  merged), stamped by their headers (the bag's receive time where a header's stamp is zero).
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_path
from ..errors import FtsmcError, ResultFileError
from ..results import Result

#: the topic a bag's joint states are read from unless ``topic`` says otherwise
DEFAULT_TOPIC = "/joint_states"
#: file suffixes :func:`read_log` reads, with what each is
LOG_FORMATS = {
    ".npz": "arrays t, q, tau (optional v, joint_names), or an ftsmc run.npz",
    ".csv": "columns t, q.<joint>, tau.<joint> (optional v.<joint>)",
    ".parquet": "columns t, q.<joint>, tau.<joint> (optional v.<joint>)",
    ".db3": "a ROS 2 bag (sqlite3 storage) of sensor_msgs/msg/JointState",
    ".mcap": "a ROS 2 bag (mcap storage) of sensor_msgs/msg/JointState",
    ".bag": "a ROS 1 bag of sensor_msgs/msg/JointState",
    "<folder>": "a ROS 2 bag folder (metadata.yaml)",
}


class LogError(FtsmcError, ValueError):
    """A log that cannot be identified from: unreadable, malformed, or not of this arm (names the file
    and the column or joint)."""


@dataclass
class Log:
    """What an arm's sensors recorded, one row per sample.

    Attributes:
        t: time stamps [s], (N,), strictly increasing.
        q: joint positions [rad], (N, n).
        tau: joint torques [N·m], (N, n).
        v: joint velocities [rad/s], (N, n), or ``None`` (identify differentiates ``q``).
        joint_names: the n joints' names, one per column.
        name: where it came from (a file name).
        sha256: the file's SHA-256 (empty for a log made in memory).
        notes: what reading it did besides (joints not used, stamps merged, …).
    """

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    joint_names: list[str]
    v: np.ndarray | None = None
    name: str = "log"
    sha256: str = ""
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.q = np.asarray(self.q, dtype=float)
        self.tau = np.asarray(self.tau, dtype=float)
        self.v = None if self.v is None else np.asarray(self.v, dtype=float)
        self.joint_names = [str(n) for n in self.joint_names]
        check_log(self)

    @property
    def duration(self) -> float:
        """The log's length [s]."""
        return float(self.t[-1] - self.t[0])

    def save(self, path: str | os.PathLike) -> Path:
        """Write it as an ``.npz`` :func:`read_log` reads (atomically: the old file or the whole new one)."""
        path = Path(path)
        arrays: dict[str, Any] = {"t": self.t, "q": self.q, "tau": self.tau, "joint_names": np.array(self.joint_names)}
        if self.v is not None:
            arrays["v"] = self.v
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **arrays)
        return path


def check_log(log: Log) -> None:
    """A log's arrays are one: a 1-D finite, strictly increasing time axis, columns of one length, one name
    per column, every value finite; else a :class:`LogError` naming the array (or column) and the row."""
    who = log.name
    t = log.t
    if t.ndim != 1 or t.shape[0] < 2:
        raise LogError(f"{who}: t must be a 1-D array of at least 2 time stamps [s]; got shape {t.shape}")
    n = len(log.joint_names)
    if n == 0:
        raise LogError(f"{who}: it names no joint")
    dup = sorted({j for j in log.joint_names if log.joint_names.count(j) > 1})
    if dup:
        raise LogError(f"{who}: joint {dup[0]!r} has more than one column")
    for key in ("q", "tau", "v"):
        arr = getattr(log, key)
        if arr is None:
            continue
        if arr.ndim != 2 or arr.shape != (t.shape[0], n):
            raise LogError(
                f"{who}: {key} has shape {arr.shape}; expected ({t.shape[0]}, {n}): one row per time stamp, "
                f"one column per joint ({', '.join(log.joint_names)})"
            )
    for key, arr in (("t", t), ("q", log.q), ("tau", log.tau), ("v", log.v)):
        if arr is None:
            continue
        bad = ~np.isfinite(arr)
        if bad.any():
            row = int(np.flatnonzero(bad.reshape(arr.shape[0], -1).any(axis=1))[0])
            col = "" if arr.ndim == 1 else f".{log.joint_names[int(np.flatnonzero(bad[row])[0])]}"
            value = arr[row] if arr.ndim == 1 else arr[row][np.flatnonzero(bad[row])[0]]
            raise LogError(f"{who}: column {key}{col} holds a non-finite value ({value}) at row {row}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        row = int(np.flatnonzero(dt <= 0)[0]) + 1
        what = "duplicated" if dt[row - 1] == 0 else "goes back in time"
        raise LogError(
            f"{who}: the time stamp at row {row} (t = {t[row]:.9g} s) is {what} (row {row - 1}: "
            f"t = {t[row - 1]:.9g} s); time stamps must be strictly increasing"
        )


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file, or of every file of a folder (names and contents, sorted)."""
    h = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        if path.is_dir():
            h.update(str(f.relative_to(path)).encode())
        with open(f, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()


def read_log(path: str | os.PathLike, topic: str = DEFAULT_TOPIC) -> Log:
    """The :class:`Log` in ``path`` (a format of :data:`LOG_FORMATS`, told by its suffix).

    Raises:
        LogError: an unknown format, an unreadable or malformed file, a missing column or array, a
            non-finite value, time stamps that are not strictly increasing (each named).
    """
    p = Path(path)
    if not p.exists():
        raise LogError(f"log not found: {p}")
    suffix = p.suffix.lower()
    is_bag = p.is_dir() or suffix in (".db3", ".mcap", ".bag")
    if not is_bag and suffix not in LOG_FORMATS:
        formats = "; ".join(f"{k}: {v}" for k, v in LOG_FORMATS.items())
        raise LogError(f"{p}: unknown log format {suffix or '(no suffix)'!r}; ftsmc reads {formats}")
    try:
        if is_bag:
            log = _read_bag(p, topic)
        elif suffix == ".npz":
            log = _read_npz(p)
        elif suffix == ".csv":
            log = _from_columns(p, _csv_columns(p))
        else:
            log = _from_columns(p, _parquet_columns(p))
    except OSError as exc:
        raise LogError(f"{p} cannot be read: {exc.strerror or exc}") from None
    log.sha256 = file_sha256(p)
    return log


def _read_npz(p: Path) -> Log:
    try:
        with np.load(p, allow_pickle=False) as z:
            files = set(z.files)
            is_run = {"meta_json", "dq", "qd"} <= files
            if not is_run:
                missing = [k for k in ("t", "q", "tau") if k not in files]
                if missing:
                    raise LogError(
                        f"{p}: missing array{'s' if len(missing) > 1 else ''} {', '.join(missing)}; a log .npz holds "
                        "t (N,), q and tau (N, n), optional v (N, n) and joint_names (n), or is an ftsmc run.npz"
                    )
                arrays = {k: np.asarray(z[k]) for k in ("t", "q", "tau", "v", "joint_names") if k in files}
    except LogError:
        raise
    except ValueError as exc:
        if "pickle" in str(exc).lower():
            raise LogError(f"{p} holds pickled objects; ftsmc never loads pickle") from None
        raise LogError(f"{p} is malformed: {exc}") from None
    except (EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise LogError(f"{p} is not a readable .npz archive: {exc}") from None
    if is_run:
        try:
            res = Result.load(p)
        except ResultFileError as exc:
            raise LogError(str(exc)) from None
        names = res.meta.get("joint_names") or [f"joint{i + 1}" for i in range(res.nv)]
        return Log(res.t, res.q, res.tau, list(names), v=res.dq, name=p.name,
                   notes=["an ftsmc run.npz: its q, dq and tau are the plant's exact values"])  # fmt: skip
    for k in ("t", "q", "tau", "v"):
        if k in arrays and arrays[k].dtype.kind not in "fiu":
            raise LogError(f"{p}: array {k} holds {arrays[k].dtype} values, not real numbers")
    q = arrays["q"]
    q2 = q.reshape(-1, 1) if q.ndim == 1 else q
    if "joint_names" in arrays:
        raw = arrays["joint_names"]
        if raw.dtype.kind not in "US" or raw.ndim != 1:
            raise LogError(f"{p}: joint_names must be a 1-D array of strings; got {raw.dtype} of shape {raw.shape}")
        names = [str(x) for x in raw.tolist()]
    else:
        raise LogError(f"{p}: it has no joint_names array; name the columns of q and tau (joints are matched by name)")
    reshape = (lambda a: a.reshape(-1, 1)) if q.ndim == 1 else (lambda a: a)  # noqa: E731
    v = arrays.get("v")
    return Log(arrays["t"], q2, reshape(arrays["tau"]), names, v=None if v is None else reshape(v), name=p.name)


def _csv_columns(p: Path) -> dict[str, np.ndarray]:
    with open(p, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise LogError(f"{p}: the CSV is empty; expected a header t, q.<joint>, tau.<joint>, … and one row per sample")
    header = [h.strip() for h in rows[0]]
    data = np.full((len(rows) - 1, len(header)), np.nan)
    for i, r in enumerate(rows[1:], start=1):
        if len(r) != len(header):
            raise LogError(f"{p}: row {i} has {len(r)} fields; the header has {len(header)}")
        for k, x in enumerate(r):
            try:
                data[i - 1, k] = float(x)
            except ValueError:
                raise LogError(f"{p}: row {i}, column {header[k]}: {x!r} is not a number") from None
    return {h: data[:, k] for k, h in enumerate(header)}


def _parquet_columns(p: Path) -> dict[str, np.ndarray]:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(p)
    except (pa.ArrowException, OSError) as exc:
        raise LogError(f"{p} is not a readable Parquet file: {exc}") from None
    out = {}
    for name in table.column_names:
        col = table.column(name)
        if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type)):
            raise LogError(f"{p}: column {name} holds {col.type} values, not numbers")
        out[name] = col.to_numpy(zero_copy_only=False).astype(float)
    return out


def _from_columns(p: Path, cols: dict[str, np.ndarray]) -> Log:
    """A log from named columns ``t``, ``q.<joint>``, ``tau.<joint>``, optional ``v.<joint>``."""
    if "t" not in cols:
        raise LogError(f"{p}: no column t (time [s]); columns: {', '.join(cols) or 'none'}")
    joints = [c[2:] for c in cols if c.startswith("q.")]
    if not joints:
        raise LogError(f"{p}: no column q.<joint> (positions [rad]); columns: {', '.join(cols)}")
    unknown = [c for c in cols if c != "t" and not (c.split(".", 1)[0] in ("q", "tau", "v") and "." in c)]
    if unknown:
        raise LogError(f"{p}: column {unknown[0]!r} is not t, q.<joint>, tau.<joint> or v.<joint>")
    for c in cols:
        kind, _, joint = c.partition(".")
        if kind in ("tau", "v") and joint not in joints:
            raise LogError(f"{p}: column {c} has no q.{joint} beside it")
    missing = [f"tau.{j}" for j in joints if f"tau.{j}" not in cols]
    if missing:
        raise LogError(f"{p}: no column {missing[0]} (torque [N·m]) for joint {missing[0][4:]!r}")
    has_v = [j for j in joints if f"v.{j}" in cols]
    if has_v and len(has_v) != len(joints):
        raise LogError(
            f"{p}: column v.{next(j for j in joints if j not in has_v)} is missing (v is given for some joints)"
        )
    stack = lambda kind: np.column_stack([cols[f"{kind}.{j}"] for j in joints])  # noqa: E731
    return Log(cols["t"], stack("q"), stack("tau"), joints, v=stack("v") if has_v else None, name=p.name)


def _read_bag(p: Path, topic: str) -> Log:
    try:
        from rosbags.highlevel import AnyReader
    except ImportError as exc:  # a dependency of ftsmc: only a broken install lacks it
        raise FtsmcError(f"reading a bag needs rosbags ({exc}): pip install rosbags") from None
    bag = (
        p.parent
        if p.is_file() and p.suffix.lower() in (".db3", ".mcap") and (p.parent / "metadata.yaml").is_file()
        else p
    )
    try:
        reader_cm = AnyReader([bag])
        reader = reader_cm.__enter__()
    except Exception as exc:  # rosbags' own errors name what is wrong with the bag
        raise LogError(f"{p} is not a readable bag: {exc}") from None
    try:
        conns = [c for c in reader.connections if c.topic == topic]
        if not conns:
            topics = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
            raise LogError(f"{p}: no topic {topic!r}; topics: {', '.join(topics) or 'none'} (choose one with --topic)")
        kinds = {c.msgtype for c in conns}
        if kinds != {"sensor_msgs/msg/JointState"}:
            raise LogError(f"{p}: topic {topic!r} carries {', '.join(sorted(kinds))}, not sensor_msgs/msg/JointState")
        stamps: dict[int, dict[str, tuple[float, float, float]]] = {}
        for conn, ns, raw in reader.messages(connections=conns):
            msg: Any = reader.deserialize(raw, conn.msgtype)
            stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            stamp = stamp or int(ns)
            pos, vel, eff = list(msg.position), list(msg.velocity), list(msg.effort)
            if len(pos) != len(msg.name) or len(eff) != len(msg.name):
                raise LogError(
                    f"{p}: a JointState at t = {stamp * 1e-9:.9g} s names {len(msg.name)} joints but holds "
                    f"{len(pos)} positions and {len(eff)} efforts; identify needs both for every joint"
                )
            row = stamps.setdefault(stamp, {})
            for k, name in enumerate(msg.name):
                row[str(name)] = (
                    float(pos[k]),
                    float(vel[k]) if len(vel) == len(msg.name) else math.nan,
                    float(eff[k]),
                )
    finally:
        reader_cm.__exit__(None, None, None)
    if not stamps:
        raise LogError(f"{p}: topic {topic!r} holds no message")
    order = sorted(stamps)
    names = list(dict.fromkeys(n for s in order for n in stamps[s]))
    full = [s for s in order if len(stamps[s]) == len(names)]
    notes = []
    if len(full) < len(order):
        notes.append(f"{len(order) - len(full)} of {len(order)} stamps left out: they carry only some of the joints")
    if len(full) < 2:
        raise LogError(f"{p}: no two stamps carry every joint ({', '.join(names)})")
    arr = np.array([[stamps[s][n] for n in names] for s in full])  # (N, n, 3)
    t = (np.array(full, dtype=np.int64) - full[0]) * 1e-9
    v = arr[:, :, 1]
    return Log(t, arr[:, :, 0], arr[:, :, 2], names, v=None if np.isnan(v).any() else v, name=p.name, notes=notes)


def log_to_json(log: Log) -> dict[str, Any]:
    """What identify's outputs say of a log: its name, hash, size and notes."""
    return json.loads(
        json.dumps(
            {
                "name": log.name,
                "sha256": log.sha256,
                "samples": int(log.t.shape[0]),
                "duration_s": log.duration,
                "joints": log.joint_names,
                "velocity": log.v is not None,
                "notes": log.notes,
            }
        )
    )


__all__ = ["DEFAULT_TOPIC", "LOG_FORMATS", "Log", "LogError", "check_log", "read_log"]
