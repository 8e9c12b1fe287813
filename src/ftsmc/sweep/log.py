r"""A sweep's resume log ``results.jsonl`` (headed by the ftsmc version, appended one chunk at a time,
a cut last line repaired) and the lock that keeps a second sweep out of the folder.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import time
import weakref
from pathlib import Path
from typing import Any

from .._version import __version__
from ..errors import SweepLockedError, SweepVersionError
from .table import LIST_METRICS, SCALAR_METRICS

_NUMBER = (int, float)


def _well_typed(rec: dict[str, Any]) -> bool:
    """A log line's run id, status and metrics have the table's types (numbers or null, lists of them)."""
    if not isinstance(rec["run_id"], str) or not isinstance(rec.get("status"), str):
        return False
    if rec["status"] == "ok" and not all(isinstance(rec.get(k), list) for k in ("iae", "itae", "peak_torque")):
        return False  # a finished run has its metrics: a line without them is not one (issue 38, 19)
    for k in LIST_METRICS:
        v = rec.get(k)
        if v is not None and not (
            isinstance(v, list) and all(x is None or (isinstance(x, _NUMBER) and not isinstance(x, bool)) for x in v)
        ):
            return False
    for k in SCALAR_METRICS:
        v = rec.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, _NUMBER)):
            return False
    return True


#: the logs this process read last (8 at most), by path: (device and inode, bytes read, the last of them, each run's
#: latest line, the versions): what a later read of the same log starts from (:meth:`_Log._read`)
_READ: dict[str, tuple[tuple[int, int], int, bytes, dict[str, int], list[str]]] = {}
#: how many of a log's last bytes read tell that it only grew since
_TAIL = 4096


class _Log:
    """``results.jsonl``: a header line naming the ftsmc version that wrote what follows, then one
    line per finished run, appended (and fsynced) once per chunk. Only each run's id, the byte
    offset of its latest line and its status are kept in memory; the rows themselves are read back
    (:meth:`row`) when the table is built."""

    def __init__(self, path: Path | None, *, allow_version_change: bool = False) -> None:
        self.path = path
        self.latest: dict[str, int] = {}  # run id -> 2 * (byte offset of its latest line) + (1 if ok)
        self.rows: dict[str, dict[str, Any]] = {}  # with no file: the rows themselves
        self.size = 0
        if path is None:
            return
        versions = self._read()
        if versions and versions[-1] != __version__ and not allow_version_change:
            raise SweepVersionError(
                f"{path} was written by ftsmc {versions[-1]} and this is ftsmc {__version__}: resuming would "
                "mix rows of two versions in one table; choose another --out, or resume anyway with "
                "--allow-version-change (allow_version_change=True)"
            )
        if not versions or versions[-1] != __version__:
            self._append([{"ftsmc_version": __version__, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}])

    def _read(self) -> list[str]:
        """Read the log; a last line cut by an interrupted write is removed from the file (that run
        is redone, and the next record starts on a line of its own), a damaged or ill-typed line is
        skipped (its run is redone). A log this process read before and that has only grown since (the same
        file, the bytes before where the last read ended unchanged) is read from there on (:data:`_READ`):
        a tune's many sweeps of one folder each read only the lines the last one added.
        Returns the versions its headers name."""
        versions: list[str] = []
        if not self.path.is_file():  # type: ignore[union-attr]
            return versions
        offset = 0
        key = str(Path(self.path).resolve())  # type: ignore[arg-type]
        with open(self.path, "rb") as fh:  # type: ignore[arg-type]
            st = os.fstat(fh.fileno())
            seen = _READ.get(key)
            if seen is not None and seen[0] == (st.st_dev, st.st_ino) and seen[1] <= st.st_size:
                fh.seek(max(0, seen[1] - len(seen[2])))
                if fh.read(len(seen[2])) == seen[2]:  # what the last read ended with is still there
                    offset, self.latest, versions = seen[1], dict(seen[3]), list(seen[4])
                else:
                    fh.seek(0)
            for line in fh:
                if not line.endswith(b"\n"):
                    break
                try:
                    rec = json.loads(line)
                except (json.JSONDecodeError, UnicodeDecodeError):
                    rec = None
                if isinstance(rec, dict) and "run_id" in rec:
                    if _well_typed(rec):  # a hand-edited line of the wrong types is skipped: its run is redone
                        self.latest[rec["run_id"]] = 2 * offset + (rec.get("status") == "ok")
                elif isinstance(rec, dict) and "ftsmc_version" in rec:
                    versions.append(str(rec["ftsmc_version"]))
                offset += len(line)
            fh.seek(max(0, offset - _TAIL))
            tail = fh.read(min(offset, _TAIL))
        if offset != self.path.stat().st_size:  # type: ignore[union-attr]
            with open(self.path, "r+b") as fh:  # type: ignore[arg-type]
                fh.truncate(offset)
        self.size = offset
        _READ.pop(key, None)
        while len(_READ) >= 8:
            _READ.pop(next(iter(_READ)))
        _READ[key] = ((st.st_dev, st.st_ino), offset, tail, dict(self.latest), list(versions))
        return versions

    def done(self, rid: str, retry_failed: bool) -> bool:
        got = self.latest.get(rid)
        return got is not None and (got & 1 == 1 or not retry_failed)

    def _append(self, records: list[dict[str, Any]]) -> list[int]:
        """Append records (one fsync); the byte offset of each."""
        data = [(json.dumps(r, default=float) + "\n").encode() for r in records]
        with open(self.path, "ab") as fh:  # type: ignore[arg-type]
            fh.write(b"".join(data))
            fh.flush()
            os.fsync(fh.fileno())
        offsets = list(itertools.accumulate((len(x) for x in data[:-1]), initial=self.size))
        self.size += sum(len(x) for x in data)
        return offsets

    def record(self, rows: list[dict[str, Any]]) -> None:
        """Log the rows of one finished chunk."""
        if self.path is None:
            for r in rows:
                self.latest[r["run_id"]] = int(r["status"] == "ok")
                self.rows[r["run_id"]] = r
            return
        for r, off in zip(rows, self._append(rows)):
            self.latest[r["run_id"]] = 2 * off + (r["status"] == "ok")

    @contextlib.contextmanager
    def lines(self):
        """Within it, ``self.line(run_id)`` is the run's latest line as bytes (None if none)."""
        if self.path is None:
            self.line = lambda rid: (
                (json.dumps(self.rows[rid], default=float) + "\n").encode() if rid in self.rows else None
            )
            yield
            return
        with open(self.path, "rb") as fh:

            def line(rid: str) -> bytes | None:
                got = self.latest.get(rid)
                if got is None:
                    return None
                fh.seek(got >> 1)
                return fh.readline()

            self.line = line
            yield


#: the lock files this process holds open (their locks are not a forked child's: see _lock)
_HELD_LOCKS: "weakref.WeakSet[Any]" = weakref.WeakSet()


def _drop_inherited_locks() -> None:
    """In a forked child (a pool's worker started during a sweep): close the lock files it inherited,
    so that the lock is released when the sweep that took it ends, not when the worker does."""
    for fh in list(_HELD_LOCKS):
        try:
            fh.close()
        except OSError:
            pass
    _HELD_LOCKS.clear()


os.register_at_fork(after_in_child=_drop_inherited_locks)


def _lock(out_dir: Path):
    """An exclusive lock on ``out_dir/.lock`` for the sweep's life (released by the OS if it dies;
    never held by the processes it forks)."""
    import fcntl

    fh = open(out_dir / ".lock", "a+")
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip() or "?"
        fh.close()
        raise SweepLockedError(
            f"another sweep (pid {holder}) is writing into {out_dir}; wait for it to finish or choose another --out"
        ) from None
    fh.seek(0)
    fh.truncate()
    fh.write(str(os.getpid()))
    fh.flush()
    _HELD_LOCKS.add(fh)
    return fh


__all__ = []
