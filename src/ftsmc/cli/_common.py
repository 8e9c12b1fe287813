"""What the ``ftsmc`` commands share: argument types, the flags several commands take (robot, executor,
parameters, plug-ins), the Dask executor and a parameters file."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from ..errors import FtsmcError


def _positive_float(name: str):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number; got {text!r}") from None
        if not math.isfinite(v) or v <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be a finite number > 0; got {text!r}")
        return v

    return parse


def _positive_int(name: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer; got {text!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= 1; got {text!r}")
        return v

    return parse


def _floats(name: str):
    def parse(text: str) -> list[float]:
        try:
            vals = [float(x) for x in text.replace(",", " ").split()]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be numbers separated by commas; got {text!r}") from None
        if not vals or not all(math.isfinite(v) for v in vals):
            raise argparse.ArgumentTypeError(f"{name} must be finite numbers separated by commas; got {text!r}")
        return vals

    return parse


def _assignment(name: str, numbers_only: bool = True):
    def parse(text: str) -> tuple[str, Any]:
        key, sep, val = text.partition("=")
        try:
            v: Any = float(val)
        except ValueError:
            v = None if numbers_only or not val.strip() else val.strip()
        if not sep or not key.strip() or v is None:
            raise argparse.ArgumentTypeError(
                f"{name} must be NAME={'NUMBER' if numbers_only else 'VALUE'}; got {text!r}"
            )
        if isinstance(v, float) and not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} {key.strip()}: expected a finite number, got {val.strip()!r}")
        return key.strip(), v

    return parse


def _progress(args) -> bool:
    """Whether to draw progress bars: not with ``--no-progress``, and not where stderr is no terminal (a log
    file would keep a frozen ``0%|`` bar line before the command's own output)."""
    return not args.no_progress and sys.stderr.isatty()


def _robot_arg(text: str | None) -> str | None:
    """A robot given on the command line: a name as given, a file (a URDF, an arm file) as its
    absolute path, so that the scenarios a command writes (``scenario.toml``, a sweep's log) name it
    from any folder (a scenario file's relative paths are its own folder's)."""
    from ..robots import robot_names

    if text is None or text in robot_names() or not Path(text).is_file():
        return text
    return str(Path(text).resolve())


def _lock(text: str) -> tuple[str, float]:
    if "=" not in text:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"--lock-joint must be NAME or NAME=ANGLE; got {text!r}")
        return text.strip(), 0.0
    return _assignment("--lock-joint")(text)


def _robot_flags(p: argparse.ArgumentParser, ee: bool = True) -> None:
    p.add_argument(
        "--package-dir",
        action="append",
        metavar="DIR",
        help="a folder searched first for package:// meshes (repeatable; then ROS_PACKAGE_PATH, "
        "the URDF's ancestors and example-robot-data are searched)",
    )
    p.add_argument(
        "--lock-joint",
        action="append",
        type=_lock,
        metavar="NAME[=ANGLE]",
        help="lock a joint at ANGLE [rad] (default 0; repeatable)",
    )
    if ee:
        p.add_argument(
            "--ee-frame",
            metavar="FRAME",
            help="frame where --payload is attached (default: the child link of the last joint)",
        )


def _executor_flags(p: argparse.ArgumentParser) -> None:
    """Where a study's runs go: a local pool or a Dask cluster (sweep, compare, tune)."""
    p.add_argument("--workers", type=_positive_int("--workers"), default=None, help="local processes")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="a Dask scheduler address (tcp://host:port); needs ftsmc[dask]",
    )
    p.add_argument(
        "--scheduler-file",
        default=None,
        metavar="FILE",
        help="a Dask scheduler file (as dask-jobqueue and dask-mpi write it)",
    )
    p.add_argument(
        "--connect-timeout",
        type=_positive_float("--connect-timeout"),
        default=5.0,
        metavar="SECONDS",
        help="how long to try to reach the scheduler (default 5)",
    )


def _params_flags(p: argparse.ArgumentParser) -> None:
    """A law's parameters: ``--params-file`` (a best.toml) and ``--param NAME=VALUE`` over it."""
    p.add_argument(
        "--params-file",
        default=None,
        metavar="BEST.toml",
        help="the law's parameters from a TOML's [params] table (ftsmc tune's best.toml); --param "
        "overrides single values",
    )
    p.add_argument(
        "--param",
        action="append",
        type=_assignment("--param", numbers_only=False),
        metavar="NAME=VALUE",
        help="a parameter of the law (repeatable), checked like a scenario's [params]",
    )


def _plugin_flag(p: argparse.ArgumentParser, then: str = "") -> None:
    """``--plugin``: a file or module defining a law, imported first (trusted code)."""
    p.add_argument(
        "--plugin",
        action="append",
        default=[],
        metavar="FILE.py|MODULE",
        help="import a file or module defining a law first (trusted code: importing it runs it, as does a "
        f"scenario naming it; repeatable){then}",
    )


def _on_dask(args, work):
    """``work(executor)`` on the Dask cluster the arguments name; an unreachable or malformed
    address is a one-line error."""
    try:
        from distributed import Client
    except ImportError:
        raise FtsmcError("--scheduler needs Dask: pip install 'ftsmc[dask]'") from None
    where = args.scheduler or args.scheduler_file
    if args.scheduler and "://" not in args.scheduler and ":" not in args.scheduler:
        raise FtsmcError(f"--scheduler must be an address like tcp://127.0.0.1:8786; got {args.scheduler!r}")
    if args.scheduler_file and not Path(args.scheduler_file).is_file():
        raise FtsmcError(f"--scheduler-file not found: {args.scheduler_file}")
    if args.scheduler_file:
        try:
            info = json.loads(Path(args.scheduler_file).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise FtsmcError(
                f"--scheduler-file {args.scheduler_file} is not a Dask scheduler file (JSON): {exc}"
            ) from None
        if not (isinstance(info, dict) and isinstance(info.get("address"), str)):
            raise FtsmcError(
                f"--scheduler-file {args.scheduler_file} names no scheduler address (a JSON table "
                'with "address", as dask scheduler --scheduler-file writes)'
            )
    try:
        client = (
            Client(args.scheduler, timeout=args.connect_timeout)
            if args.scheduler
            else Client(scheduler_file=args.scheduler_file, timeout=args.connect_timeout)
        )
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise FtsmcError(f"cannot reach the Dask scheduler {where} within {args.connect_timeout:g} s: {msg}") from None
    with client:
        return work(client.get_executor())


def _params_file(path: str, controller: str, flag: str) -> dict[str, Any]:
    """``{"params": …}`` (and ``controller``) of a parameters file for a scenario of ``controller``."""
    from ..scenarios import load_params_file

    kind, params = load_params_file(path)
    if kind is not None and kind != controller:
        raise FtsmcError(
            f"{flag} {path} holds parameters of {kind!r}, not of the scenario's controller "
            f"{controller!r}; pass --controller {kind} or another file"
        )
    return {"params": params}
