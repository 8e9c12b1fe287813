r"""What a sweep runs: a run's id (a hash of its scenario), the lazy Cartesian :class:`Grid` of
scenarios, and sweep files (``load_sweep``).
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Iterator, Sequence

import numpy as np

from ..errors import ParameterError
from ..scenarios import PER_RUN_FIELDS, Scenario, ScenarioError, read_toml, resolve_paths


def run_id(scenario: Scenario | dict[str, Any]) -> str:
    """A stable id of a scenario (or of its :meth:`~ftsmc.Scenario.to_dict`): the first 16 hex
    digits of the SHA-1 of its canonical JSON, with the code of each plug-in file it names (so that an
    edited law is never resumed on the old law's runs; issue 38, 4)."""
    d = scenario.to_dict() if isinstance(scenario, Scenario) else scenario
    plugins = d.get("plugins") if isinstance(d, dict) else None
    if plugins:
        d = {**d, "plugin_code": [_code_hash(str(p)) for p in plugins]}
    text = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _code_hash(plugin: str) -> str:
    """A plug-in file's content hash ("" for a module name or a file that is not there: its path is the id)."""
    try:
        st = os.stat(plugin)
    except OSError:
        return ""
    return _file_hash(plugin, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=256)
def _file_hash(path: str, mtime_ns: int, size: int) -> str:
    """SHA-1 of a file's bytes, cached per (path, modification time, size): a sweep of many runs reads each
    plug-in once."""
    try:
        with open(path, "rb") as fh:
            return hashlib.sha1(fh.read()).hexdigest()[:16]
    except OSError:
        return ""


#: the most runs a sweep takes unless told otherwise (``max_runs``)
MAX_RUNS = 1_000_000


@dataclass
class Grid:
    """A Cartesian grid of scenarios around ``base``, expanded lazily (:meth:`points`).

    Args:
        base: the scenario every run starts from.
        axes: field path → list of values. ``"e0_norm"`` sets ``q0 = qd(t0) + e0_norm · u`` with
            ``u = e0_direction / ‖e0_direction‖`` (``e0_direction`` defaults to all ones).
        e0_direction: direction of the initial error for ``"e0_norm"``.
        zipped: field path → list of values, all of one length, taken together (one run per
            position) and crossed with ``axes``.
    """

    base: Scenario
    axes: dict[str, list[Any]]
    e0_direction: Sequence[float] | None = None
    zipped: dict[str, list[Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.base, Scenario):
            raise ParameterError("base", "be an ftsmc.Scenario", type(self.base).__name__)
        if not isinstance(self.axes, dict):
            raise ParameterError("axes", "be a table of field path -> list of values", type(self.axes).__name__)
        for k, v in self.axes.items():
            if not isinstance(v, (list, tuple)) or len(v) == 0:
                raise ScenarioError(f"grid.{k}", f"expected a non-empty list of values, got {v!r}")
        lengths = {len(v) if isinstance(v, (list, tuple)) else -1 for v in self.zipped.values()}
        if self.zipped and (len(lengths) != 1 or -1 in lengths or 0 in lengths):
            raise ScenarioError(
                "zip",
                "expected lists of one common, non-zero length, "
                f"got lengths {[len(v) if isinstance(v, (list, tuple)) else v for v in self.zipped.values()]}",
            )
        both = set(self.axes) & set(self.zipped)
        if both:
            raise ScenarioError(f"zip.{sorted(both)[0]}", "is also a [grid] axis")
        # plain JSON values; without the q0 and reference the base took by default, so that each
        # point fits them to its own robot and horizon
        self._base_dict = {
            k: v
            for k, v in json.loads(json.dumps(self.base.to_dict())).items()
            if k not in self.base._defaulted  # type: ignore[attr-defined]
        }

    @property
    def swept(self) -> list[str]:
        return list(self.axes) + list(self.zipped)

    def __len__(self) -> int:
        n = math.prod(len(v) for v in self.axes.values())
        return n * (len(next(iter(self.zipped.values()))) if self.zipped else 1)

    def _combos(self):
        names = list(self.axes)
        znames = list(self.zipped)
        zrows = list(zip(*(self.zipped[k] for k in znames))) if znames else [()]
        for combo in itertools.product(*(self.axes[k] for k in names)):
            for z in zrows:
                yield names + znames, tuple(combo) + tuple(z)

    def _dict(self, names: Sequence[str], combo: Sequence[Any]) -> dict[str, Any]:
        """The base's dict with the point's values set: a shallow copy, copied further only along
        the paths set (the rest is shared with the base and never changed)."""
        d = dict(self._base_dict)
        e0 = None
        for k, v in zip(names, combo):
            if k == "e0_norm":
                e0 = v
                continue
            keys = k.split(".")
            cur = d
            for key in keys[:-1]:
                nxt = cur.get(key)
                cur[key] = nxt = dict(nxt) if isinstance(nxt, dict) else ({} if nxt is None else nxt)
                if not isinstance(nxt, dict):
                    raise ScenarioError(k, f"{key} is not a table")
                cur = nxt
            cur[keys[-1]] = list(v) if isinstance(v, tuple) else v
        if e0 is not None:
            d["q0"] = self._q0_at_error(d.get("reference", self.base.reference), e0)
            d["name"] = (d.get("name", "") + " " if d.get("name") else "") + f"e0={e0:g}"
        return d

    def points(self) -> Iterator[tuple[dict[str, Any], dict[str, Any], Scenario | ScenarioError]]:
        """Lazily, in grid order: ``(swept values, scenario dict, Scenario)`` per point, or the
        :class:`ScenarioError` of a point whose combination of values is invalid."""
        # a grid of per-run fields only: each point checks those, the rest is the base's, checked once
        per_run = all(k == "e0_norm" or k.split(".")[0] in PER_RUN_FIELDS for k in self.swept)
        for names, combo in self._combos():
            values = dict(zip(names, combo))
            try:
                d = self._dict(names, combo)
                yield values, d, (self.base.vary(d, "grid") if per_run else Scenario.from_dict(d, "grid"))
            except ScenarioError as exc:
                yield values, {"grid": values}, exc

    def check(self) -> None:
        """Every value of every axis (and every row of ``zipped``) put into ``base`` alone and
        validated, so a bad value is refused before anything runs; costs the sum of the axes'
        lengths, not their product. (A point whose values are each valid but not together is
        recorded as a failed run, with its error, when the sweep reaches it.)"""
        zrows = list(zip(*self.zipped.values())) if self.zipped else []
        for k, values in self.axes.items():
            for i, v in enumerate(values):
                self._check_one([k], [v], f"grid.{k}[{i}]")
        for i, row in enumerate(zrows):
            self._check_one(list(self.zipped), list(row), f"zip[{i}]")

    def _check_one(self, names: list[str], values: list[Any], where: str) -> None:
        try:
            Scenario.from_dict(self._dict(names, values))
        except ScenarioError as exc:
            same = exc.path in names or exc.path.split(".")[0] in names  # the axis itself: named once
            raise ScenarioError(
                f"{where}: {exc.path}" if exc.path and not same else where,
                str(exc).split(": ", 1)[-1] if exc.path else str(exc),
            ) from None

    def scenarios(self) -> list[Scenario]:
        """Every point's scenario (the grid expanded at once; a sweep expands it lazily)."""
        out = []
        for _, _, scn in self.points():
            if isinstance(scn, ScenarioError):
                raise scn
            out.append(scn)
        return out

    def _q0_at_error(self, reference: Any, e0: Any) -> list[float]:
        """``qd(0) + e0 · u``, u the unit ``e0_direction``."""
        from ..references import reference_from_dict

        if isinstance(e0, bool) or not isinstance(e0, (int, float)) or not math.isfinite(e0) or e0 < 0:
            raise ScenarioError("grid.e0_norm", f"expected numbers >= 0, got {e0!r}")
        qd0 = np.asarray(reference_from_dict(reference)(0.0)[0])
        u = np.ones(qd0.size) if self.e0_direction is None else np.asarray(self.e0_direction, float)
        if u.shape != qd0.shape or not np.linalg.norm(u) > 0:
            raise ScenarioError("e0_direction", f"expected {qd0.size} numbers, not all zero, got {u.tolist()}")
        return (qd0 + e0 * u / np.linalg.norm(u)).tolist()


def load_sweep(file: str | os.PathLike) -> tuple[Grid, dict[str, Any]]:
    """Read a sweep TOML: ``[base]`` (a scenario), ``[grid]`` (axes, Cartesian), optional ``[zip]``
    (lists of one length, taken together, crossed with the grid) and ``[options]``
    (``save_runs``, ``error_tol``, ``sliding_tol``, ``e0_direction``)."""
    p, data = read_toml(file, "sweep file")
    unknown = sorted(set(data) - {"base", "grid", "zip", "options"})
    if unknown:
        raise ScenarioError(f"{p}: {unknown[0]}", "unknown table; expected [base], [grid], [zip], [options]")
    if "grid" not in data or not isinstance(data["grid"], dict) or not data["grid"]:
        raise ScenarioError(f"{p}: grid", "expected a [grid] table of field path = [values]")
    opts = data.get("options", {})
    known = {"save_runs", "error_tol", "sliding_tol", "e0_direction"}
    for k in opts:
        if k not in known:
            raise ScenarioError(f"{p}: options.{k}", f"unknown option; valid: {', '.join(sorted(known))}")
    for k in ("error_tol", "sliding_tol"):  # checked before anything runs
        v = opts.get(k, 1e-2)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (v > 0 and math.isfinite(v)):
            raise ScenarioError(f"{p}: options.{k}", f"expected a number > 0 [rad], got {v!r}")
    if not isinstance(opts.get("save_runs", False), bool):
        raise ScenarioError(f"{p}: options.save_runs", f"expected true or false, got {opts['save_runs']!r}")
    try:
        base = Scenario.from_dict(resolve_paths(data.get("base", {}), p.parent.resolve()), "base")
        grid = Grid(base, dict(data["grid"]), opts.get("e0_direction"), dict(data.get("zip", {})))
        grid.check()  # every value validated before anything runs
    except ScenarioError as exc:
        raise ScenarioError(f"{p}: {exc.path}", str(exc).split(": ", 1)[-1]) from None
    return grid, {k: v for k, v in opts.items() if k != "e0_direction"}


__all__ = ["Grid", "MAX_RUNS", "load_sweep", "run_id"]
