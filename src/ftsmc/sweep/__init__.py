r"""Sweeps: many scenarios on any ``concurrent.futures.Executor`` — a local process pool by
default, or a Dask cluster (``dask.distributed.Client(address).get_executor()``).

A sweep is a base :class:`~ftsmc.scenarios.Scenario` and axes (field paths such as
``"params.alpha2"``, ``"q0"``, ``"seed"``, ``"mass_scale"``, or ``"e0_norm"``: the initial
tracking-error norm along ``e0_direction``), expanded lazily as a Cartesian grid; or any list of
scenarios. Each run is identified by a hash of its scenario, so re-running a sweep into the
same folder skips the runs already finished there (``results.jsonl``, appended one chunk at a
time and headed by the ftsmc version); a run that diverges or raises is recorded as failed with
its error and the sweep goes on; a fault of the machinery leaves its runs unfinished. The result
is one table (one row per run: the swept fields, status, warnings and the metrics), written as
``table.parquet`` (and ``table.csv`` for small sweeps) and returned as a :class:`SweepTable`.
"""

from __future__ import annotations

from ..errors import SweepLockedError, SweepVersionError
from .execution import _warm_up as _warm_up  # for ftsmc.tune
from .execution import chunk_key, run_chunk, run_one
from .grid import MAX_RUNS, Grid, load_sweep, run_id
from .log import _lock as _lock  # for the tests
from .runner import sweep
from .table import LIST_METRICS, SCALAR_METRICS, SweepTable, parse_warnings, warnings_text

__all__ = [
    "Grid",
    "LIST_METRICS",
    "MAX_RUNS",
    "SCALAR_METRICS",
    "SweepLockedError",
    "SweepTable",
    "SweepVersionError",
    "chunk_key",
    "load_sweep",
    "parse_warnings",
    "run_chunk",
    "run_id",
    "run_one",
    "sweep",
    "warnings_text",
]
