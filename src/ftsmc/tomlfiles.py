"""Reading TOML files a user hands ftsmc: :func:`read_toml` (any of them, with the error naming the file) and
:func:`load_params_file` (a ``[params]`` table, as ``ftsmc tune``'s ``best.toml``). Untrusted input: checked
here as read; the parameters themselves are checked by the law that takes them."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from .errors import ScenarioError


def read_toml(file: str | os.PathLike, what: str) -> tuple[Path, dict[str, Any]]:
    """``(path, table)`` of a TOML file, or a :class:`ScenarioError` naming the file (``what`` it
    should be: "sweep file", …) when it is missing or not TOML."""
    p = Path(file)
    if not p.is_file():
        raise ScenarioError(str(p), f"{what} not found")
    try:
        return p, tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(str(p), f"malformed TOML: {exc}") from None


def load_params_file(file: str | os.PathLike) -> tuple[str | None, dict[str, Any]]:
    """``(controller, params)`` of a parameters file: a TOML with a ``[params]`` table and, optionally,
    the ``controller`` they belong to (``best.toml`` of ``ftsmc tune`` is one; so is any scenario
    file: its other keys are ignored). The parameters are checked when a scenario takes them.

    Raises:
        ScenarioError: the file is missing, not TOML, or has no ``[params]`` table.
    """
    p, data = read_toml(file, "parameters file")
    params = data.get("params")
    if not isinstance(params, dict) or not params:
        raise ScenarioError(f"{p}: params", "expected a [params] table of NAME = VALUE (as ftsmc tune's best.toml)")
    kind = data.get("controller")
    if kind is not None and not isinstance(kind, str):
        raise ScenarioError(f"{p}: controller", f"expected a controller name, got {kind!r}")
    return kind, dict(params)


def load_tuned_for(file: str | os.PathLike) -> dict[str, Any] | None:
    """A parameters file's ``[tuned_for]`` table (``ftsmc tune``'s record of the sensing its gains were tuned
    under: ``velocity`` one of ``measured``, ``estimated``, ``mixed``; ``estimating_cases`` and ``cases``
    counts; optionally ``estimator``), or None where it has none (a hand-written file).

    Raises:
        ScenarioError: the table is malformed, naming the file and the key.
    """
    p, data = read_toml(file, "parameters file")
    return None if data.get("tuned_for") is None else check_tuned_for(data["tuned_for"], p)


def check_tuned_for(table: Any, p: Path) -> dict[str, Any]:
    """A ``[tuned_for]`` table read from the file ``p`` (:func:`load_tuned_for`), checked."""
    if not isinstance(table, dict):
        raise ScenarioError(f"{p}: tuned_for", f"expected a table (as ftsmc tune writes it), got {table!r}")
    if table.get("velocity") not in ("measured", "estimated", "mixed"):
        raise ScenarioError(
            f"{p}: tuned_for.velocity", f"expected measured, estimated or mixed, got {table.get('velocity')!r}"
        )
    for key in ("estimating_cases", "cases"):
        v = table.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ScenarioError(f"{p}: tuned_for.{key}", f"expected a count >= 0, got {v!r}")
    if "estimator" in table and not isinstance(table["estimator"], str):
        raise ScenarioError(f"{p}: tuned_for.estimator", f"expected an estimator's name, got {table['estimator']!r}")
    for key, ok, what in (
        ("arm", lambda v: isinstance(v, str) and bool(v), "the arm's name or file"),
        ("arm_model", lambda v: isinstance(v, str) and len(v) == 16 and all(c in "0123456789abcdef" for c in v),
         "16 hex digits (the arm's models' hash)"),
        ("nv", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1, "a joint count >= 1"),
    ):  # fmt: skip
        if key in table and not ok(table[key]):
            raise ScenarioError(f"{p}: tuned_for.{key}", f"expected {what}, got {table[key]!r}")
    unknown = sorted(set(table) - set(TUNED_FOR_KEYS))
    if unknown:
        raise ScenarioError(
            f"{p}: tuned_for.{unknown[0]}", f"is not a key ftsmc tune writes; keys: {', '.join(TUNED_FOR_KEYS)}"
        )
    return dict(table)


#: the keys of a ``best.toml``'s ``[tuned_for]``: the sensing the gains were tuned under, and the arm they were
#: tuned on (its name or file, its models' hash :func:`ftsmc.compare.arm_identity`, its joint count)
TUNED_FOR_KEYS = ("velocity", "estimating_cases", "cases", "estimator", "arm", "arm_model", "nv")


__all__ = ["TUNED_FOR_KEYS", "check_tuned_for", "load_params_file", "load_tuned_for", "read_toml"]
