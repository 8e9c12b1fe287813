"""Atomic file writes: a reader sees the old file or the complete new one, never a part."""

from __future__ import annotations

import errno
import glob
import math
import os
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator


def _umask() -> int:
    """The process's umask, read without changing it where the system tells it (Linux)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)  # pragma: no cover - elsewhere: set and restore
    os.umask(old)
    return old


def file_in_the_way(folder: str | os.PathLike) -> Path | None:
    """The file (not a folder) at ``folder`` or one of its parents, which would stop it being made."""
    folder = Path(folder)
    return next((p for p in [folder, *folder.parents] if p.exists() and not p.is_dir()), None)


def _make_folder(folder: Path) -> None:
    """``folder`` and its parents created; a file in the way is named as such."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocker = file_in_the_way(folder) or folder
        raise NotADirectoryError(errno.ENOTDIR, f"cannot make the folder {folder}: {blocker} is a file") from None


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically.

    The file gets the mode a plain ``open(path, "w")`` would give it: an existing file keeps its
    mode, a new one gets ``0o666`` less the umask. An error names ``path``, never the temporary file.
    """
    path = Path(path)
    tmp_path: Path | None = None
    try:
        _make_folder(path.parent)
        remove_stale(path.parent, f".{path.name}.")
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{process_token()}-", suffix=".tmp", dir=path.parent)
        tmp_path = Path(tmp)
        os.close(fd)
        yield tmp_path
        with open(tmp_path, "rb+") as fh:
            os.fsync(fh.fileno())
        try:
            mode = path.stat().st_mode & 0o7777
        except FileNotFoundError:
            mode = 0o666 & ~_umask()
        os.chmod(tmp_path, mode)
        os.replace(tmp_path, path)
    except OSError as exc:
        if tmp_path is not None:
            tmp_path.unlink(missing_ok=True)
        if exc.filename is not None and _is_temporary_of(Path(exc.filename), path):
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise
    except BaseException:
        if tmp_path is not None:
            tmp_path.unlink(missing_ok=True)
        raise


def _is_temporary_of(name: Path, path: Path) -> bool:
    """Whether ``name`` is a temporary file :func:`atomic_path` makes (or tried to make) for ``path``: an error
    on it (mkstemp in a read-only folder, a full disk while writing) is reported on ``path``."""
    return name.parent == path.parent and name.name.startswith(f".{path.name}.") and name.name.endswith(".tmp")


@contextmanager
def staged_folder(out: str | os.PathLike) -> Iterator[Path]:
    """Yield a hidden staging folder inside ``out``; on success every file written there replaces
    its namesake in ``out`` (one rename each, at the end), on failure or interruption the staging
    folder is removed: ``out`` holds the old outputs or the new ones, never the new run's files
    beside the old run's for longer than those renames."""
    import shutil

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    remove_stale(out, ".ftsmc-staging-")  # what a killed run left (a commit it began is finished)
    stage = Path(tempfile.mkdtemp(prefix=f".ftsmc-staging-{process_token()}-", dir=out))
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    with _signals_held():  # the renames are not interrupted by Ctrl-C or SIGTERM (delivered after them)
        (stage / COMMITTING).touch()  # a kill from here on: the next staged_folder of out finishes the commit
        _commit(stage, out)
        (stage / COMMITTING).unlink()
        stage.rmdir()


#: the marker of a staging folder whose renames began (:func:`staged_folder`): finished, never removed
COMMITTING = ".committing"


@contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back until the block ends (then delivered, to the handlers they had), in the
    main thread; elsewhere nothing is held (Python runs signal handlers in the main thread only)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    old = {
        sig: signal.signal(sig, lambda signum, frame: got.append(int(signum)))
        for sig in (signal.SIGINT, signal.SIGTERM)
    }
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        for signum in dict.fromkeys(got):  # each signal once, as the process would have had it
            os.kill(os.getpid(), signum)


def _commit(stage: Path, out: Path) -> None:
    """Move every file of ``stage`` onto its namesake in ``out`` (one rename each), into sub-folders
    too; a file replaced keeps its mode (a chmod 600 run.npz stays 600)."""
    for f in sorted(stage.iterdir()):
        if f.name == COMMITTING:
            continue
        old = out / f.name
        if f.is_dir() and not f.is_symlink():
            old.mkdir(exist_ok=True)
            _commit(f, old)
            f.rmdir()
            continue
        try:
            os.chmod(f, stat.S_IMODE(old.stat().st_mode))
        except FileNotFoundError:
            pass
        os.replace(f, old)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _start_time(pid: int) -> str | None:
    """When process ``pid`` started (its clock ticks since boot, ``/proc/PID/stat``), or None where unknown."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            text = fh.read().decode("ascii", "replace")
    except OSError:
        return None
    fields = text.rsplit(")", 1)[-1].split()
    return fields[19] if len(fields) > 19 and fields[19].isdigit() else None


def process_token() -> str:
    """This process as debris names it: ``PID-tSTART`` (its start time where known), so that what it leaves
    is told from a live process's even once its PID is another process's (:func:`remove_stale`)."""
    start = _start_time(os.getpid())
    return f"{os.getpid()}" + (f"-t{start}" if start else "")


def _started_at(pid: int) -> float | None:
    """When process ``pid`` started [s since the epoch] (its start ticks after the boot time), or None."""
    ticks = _start_time(pid)
    try:
        with open("/proc/stat", "rb") as fh:
            boot = next(int(ln.split()[1]) for ln in fh if ln.startswith(b"btime"))
        return boot + int(ticks) / os.sysconf("SC_CLK_TCK") if ticks else None
    except (OSError, StopIteration, ValueError):
        return None


def _owner_alive(rest: str, made: float | None = None) -> bool:
    """Whether the process named by ``rest`` (``PID[-tSTART]-…``) is alive: its PID is, and started then; a name
    without its start time (an older ftsmc's) is a live process's only if that process started before ``made``
    (the debris' modification time [s]): a PID now held by a process started later never made it."""
    parts = rest.split("-")
    if not parts[0].isdigit():
        return True  # not debris of ours: left alone
    pid = int(parts[0])
    if not _alive(pid):
        return False
    if len(parts) > 1 and parts[1].startswith("t") and parts[1][1:].isdigit():
        now = _start_time(pid)
        return now is None or now == parts[1][1:]
    started = _started_at(pid)
    return made is None or started is None or started <= made + 1.0


def remove_stale(folder: Path, prefix: str, remove: Callable[[Path], None] | None = None) -> None:
    """Remove what a killed process left in ``folder`` under ``prefix`` (``<prefix><pid>[-tSTART]-…``: a
    staging folder, a temporary file) whose process is gone (or whose PID another process now holds); a
    live process's are its own. A staging folder whose renames had begun (:data:`COMMITTING`) is finished
    instead: its files replace their namesakes, so the folder never mixes two runs. ``remove`` removes a
    stale folder when it holds more than its tree (default: :func:`shutil.rmtree`)."""
    import shutil

    for d in folder.glob(glob.escape(prefix) + "*"):
        try:
            made = d.lstat().st_mtime
        except OSError:
            continue
        if _owner_alive(d.name[len(prefix) :], made):
            continue
        if d.is_dir() and not d.is_symlink():
            if (d / COMMITTING).is_file():
                _commit(d, folder)
            if remove is not None:
                remove(d)
            else:
                shutil.rmtree(d, ignore_errors=True)
        else:
            d.unlink(missing_ok=True)


def cache_dir(name: str) -> Path | None:
    """ftsmc's cache folder ``name`` (``$FTSMC_CACHE_DIR/name``, else ``~/.cache/ftsmc/name``), made if need
    be; None where it cannot be made or written (the caller then works without a cache)."""
    root = os.environ.get("FTSMC_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "ftsmc")
    d = Path(root) / name
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return d if os.access(d, os.W_OK) else None


def json_ready(x: Any) -> Any:
    """``x`` with every float nan replaced by None (JSON has no nan), through dicts, lists and tuples."""
    if isinstance(x, float) and math.isnan(x):
        return None
    if isinstance(x, dict):
        return {k: json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    return x


def csv_text(rows: list[dict[str, Any]], columns: list[str] | None = None) -> str:
    """Rows as CSV text: a header of ``columns`` (default: every key, in first-seen order), nan and
    None as empty cells, lists as JSON."""
    import csv
    import io
    import json

    if columns is None:
        columns = list(dict.fromkeys(k for r in rows for k in r))
    buf = io.StringIO()
    w = csv.DictWriter(buf, columns, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(
            {
                k: (
                    ""
                    if v is None or (isinstance(v, float) and math.isnan(v))
                    else json.dumps(v)
                    if isinstance(v, (list, tuple))
                    else v
                )
                for k, v in r.items()
            }
        )
    return buf.getvalue()


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def check_markers(path: str | os.PathLike, marker: str) -> str:
    """The text of ``path`` if it holds ``<!-- marker:begin -->`` then ``<!-- marker:end -->``, each
    once and in that order; else an :class:`~ftsmc.errors.FtsmcError` saying what is wrong (checked
    before a long run, so that its end does not fail on the README)."""
    from .errors import FtsmcError

    p = Path(path)
    if not p.is_file():
        raise FtsmcError(f"README not found: {p}")
    text = p.read_text(encoding="utf-8")
    b, e = f"<!-- {marker}:begin -->", f"<!-- {marker}:end -->"
    nb, ne = text.count(b), text.count(e)
    if nb == 0 or ne == 0:
        raise FtsmcError(f"{p} has no '{b}' … '{e}' markers to replace")
    if nb > 1 or ne > 1:
        raise FtsmcError(f"{p} has '{b}' {nb} times and '{e}' {ne} times; each must appear once")
    if text.index(b) > text.index(e):
        raise FtsmcError(f"{p} has '{e}' before '{b}'; put the begin marker first")
    return text


def replace_marked_section(path: str | os.PathLike, marker: str, body: str) -> Path:
    """Replace the text between ``<!-- marker:begin -->`` and ``<!-- marker:end -->`` in ``path``."""
    text = check_markers(path, marker)
    b, e = f"<!-- {marker}:begin -->", f"<!-- {marker}:end -->"
    head, rest = text.split(b, 1)
    _, tail = rest.split(e, 1)
    return atomic_write_text(path, head + b + "\n" + body.rstrip("\n") + "\n" + e + tail)
