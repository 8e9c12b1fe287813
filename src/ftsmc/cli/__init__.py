"""The ``ftsmc`` command line: ``paper``, ``simulate``, ``replay``, ``plot``, ``sweep``, ``compare``, ``tune``,
``export``, ``identify``, ``excite``, ``bench`` — one module each (:data:`COMMANDS`), their shared flags in
:mod:`ftsmc.cli._common`.

Errors of the toolkit are printed as one line, ``ftsmc: error: …``, with exit status 2;
nothing is half-written (every file is replaced atomically).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import warnings
from pathlib import Path
from typing import Sequence

from .._io import file_in_the_way
from ..errors import FtsmcError, MissingMeshWarning
from . import bench, compare, excite, export, identify, paper, plot, replay, simulate, sweep, tune

#: the commands, each a module with ``add(sub)`` (its flags) and ``run(args)`` (its work), in the help's order
COMMANDS = {
    "paper": paper,
    "simulate": simulate,
    "replay": replay,
    "plot": plot,
    "sweep": sweep,
    "compare": compare,
    "tune": tune,
    "export": export,
    "identify": identify,
    "excite": excite,
    "bench": bench,
}


class _Parser(argparse.ArgumentParser):
    """argparse with ftsmc's one error format: ``ftsmc: error: …`` and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse's hook
        self.exit(2, f"ftsmc: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    """The command line: each command's flags from its own module's ``add`` (the flags several share from
    :mod:`ftsmc.cli._common`, defined once)."""
    from .._version import __version__

    p = _Parser(prog="ftsmc", description="Fixed-time sliding-mode control of robot manipulators.")
    p.add_argument("--version", action="version", version=f"ftsmc {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS.values():
        command.add(sub)
    return p


def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while handling a KeyboardInterrupt (its context or cause chain holds one)."""
    todo: list[BaseException] = [exc]
    seen: set[int] = set()
    while todo:
        e = todo.pop()
        if id(e) in seen:
            continue
        seen.add(id(e))
        if isinstance(e, KeyboardInterrupt):
            return True
        todo += [c for c in (e.__cause__, e.__context__) if c is not None]
    return False


def _on_sigterm(signum, frame):  # turn SIGTERM into a clean exit so finally-blocks and cleanups run
    raise SystemExit(128 + signum)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """ftsmc's own warnings as one line (``ftsmc: warning: …``); others as Python prints them."""
    if issubclass(category, MissingMeshWarning):
        print(f"ftsmc: warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def _check_outputs(args) -> None:
    """Every output folder the command will write can be made: a file in the way is an error before
    any work is done (not after the run, its results thrown away)."""
    places = []
    if getattr(args, "out", None):  # a folder, but ftsmc plot's is a figure: its folder then
        places.append(("--out", Path(args.out).parent if args.command == "plot" else Path(args.out)))
    for flag in ("html", "video", "still", "readme"):
        if getattr(args, flag, None):
            places.append((f"--{flag}", Path(getattr(args, flag)).parent))
    for flag, folder in places:
        blocker = file_in_the_way(folder)
        if blocker is not None:
            raise FtsmcError(f"{flag}: cannot make the folder {folder}: {blocker} is a file")


def main(argv: Sequence[str] | None = None) -> int:
    os.environ.setdefault("MPLBACKEND", "Agg")
    signal.signal(signal.SIGTERM, _on_sigterm)
    args = _parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command as given, for a page's block
    shown, warnings.showwarning = warnings.showwarning, _show_warning
    try:
        _check_outputs(args)
        return COMMANDS[args.command].run(args)
    except FtsmcError as exc:
        print(f"ftsmc: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ftsmc: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (``ftsmc … | head``): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:  # e.g. an output folder that cannot be written
        print(f"ftsmc: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except ImportError as exc:  # a Ctrl-C inside a module's import surfaces as the import failing
        if _interrupted(exc):
            print("ftsmc: interrupted", file=sys.stderr)
            return 130
        raise
    finally:
        warnings.showwarning = shown
    return 1  # pragma: no cover
