r"""A sweep's result table: typed columns (per-joint metrics as lists), :class:`SweepTable`, and its
Parquet and CSV files.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .._io import atomic_path, atomic_write_text

#: the metric columns of a row: per-joint lists, then scalars (None where a run failed)
LIST_METRICS = (
    "iae",
    "itae",
    "settling_time",
    "reaching_time",
    "peak_torque",
    "torque_energy",
    "torque_variation",
    "torque_hf_share",
)
SCALAR_METRICS = (
    "total_settling_time",
    "total_reaching_time",
    "peak_torque_max",
    "rms_error_late",
    "effort_excess",
    "effort_ratio_late",
    "saturated_share",
    "worst_torque_variation",
    "worst_torque_hf_share",
    "velocity_error_rms_max",
    "effort_ratio",
    "effort_until",
    "velocity_ratio",
    "velocity_until",
    "position_excess",
    "position_until",
)


def warnings_text(warned: Iterable[dict[str, Any]]) -> str:
    """A row's ``warnings`` column: its warnings (:func:`ftsmc.verdict.run_warnings`) as ``"kind:joint; …"``,
    each once, sorted."""
    return "; ".join(sorted({f"{w['kind']}:{w['joint']}" for w in warned}))


def parse_warnings(text: Any) -> list[tuple[str, str]]:
    """``(kind, joint)`` of each warning in a row's ``warnings`` column (:func:`warnings_text`; empty or
    None: none)."""
    return [(kind, joint) for kind, _, joint in (w.partition(":") for w in str(text or "").split("; ") if w)]


#: the most rows for which ``table.csv`` is written beside ``table.parquet``
CSV_MAX_ROWS = 10_000
#: the largest sweep for which the client loads the compiled kernels before its local pool forks
#: (each worker then inherits them instead of spending about a CPU-second loading them; beyond
#: this the saving is negligible and the client stays about 60 MB smaller without LLVM)
WARM_UP_MAX_RUNS = 20_000


class SweepTable:
    """One row per run: ``run_id``, ``name``, the swept fields, ``status`` (``ok`` / ``failed``),
    ``error``, ``warnings`` and the metrics (per-joint lists ``iae``, ``settling_time``, … and
    scalars), held as one typed, columnar ``pyarrow.Table`` (:attr:`arrow`)."""

    def __init__(self, arrow: Any = None, unfinished: int = 0, faults: list[str] | None = None) -> None:
        if isinstance(arrow, Path):  # a Parquet file: opened now (it stays readable if replaced), read when needed
            import pyarrow as pa
            import pyarrow.parquet as pq

            arrow = pq.ParquetFile(pa.memory_map(str(arrow)))
        self._arrow = arrow  # a pyarrow.Table, or an open ParquetFile
        #: runs left unfinished by faults of the machinery (not in the table; a rerun runs them)
        self.unfinished = unfinished
        #: the faults met (one line each)
        self.faults = list(faults or [])
        self._rows: list[dict[str, Any]] | None = None

    @property
    def arrow(self):
        """The table as a ``pyarrow.Table``."""
        import pyarrow as pa

        if self._arrow is None:
            self._arrow = pa.table({})
        elif not isinstance(self._arrow, pa.Table):
            self._arrow = self._arrow.read()
        return self._arrow

    def _columns(self, names: list[str]):
        """Just these columns (read from the file alone if the table is not loaded)."""
        if self._arrow is not None and not hasattr(self._arrow, "select"):
            return self._arrow.read(columns=names)
        return self.arrow.select(names)

    @property
    def rows(self) -> list[dict[str, Any]]:
        """The rows as dicts (lists for list columns, None for missing values)."""
        if self._rows is None:
            self._rows = self.arrow.to_pylist()
        return self._rows

    @property
    def columns(self) -> list[str]:
        if self._arrow is not None and not hasattr(self._arrow, "select"):
            return list(self._arrow.schema_arrow.names)
        return list(self.arrow.column_names)

    def column(self, name: str) -> np.ndarray:
        """A column as floats (nan where missing); a list column as a 2-D array padded with nan."""
        if name not in self.arrow.column_names:
            raise KeyError(f"no column {name!r}; columns: {', '.join(self.columns)}")
        values = self.arrow.column(name).to_pylist()
        if any(isinstance(v, list) for v in values):
            n = max((len(v) for v in values if isinstance(v, list)), default=0)
            return np.array(
                [
                    [np.nan if (not isinstance(v, list) or j >= len(v) or v[j] is None) else v[j] for j in range(n)]
                    for v in values
                ],
                dtype=float,
            )
        return np.array([np.nan if v is None else v for v in values], dtype=float)

    def failed(self) -> list[dict[str, Any]]:
        """The rows of the runs that failed."""
        return [r for r in self.rows if r["status"] != "ok"]

    def count(self, status: str | None = None, *, warned: bool = False) -> int:
        """How many rows have ``status`` (any if None), and warnings if ``warned``."""
        if not len(self):
            return 0
        cols = self._columns(["status", "warnings"])
        pairs = zip(cols.column("status").to_pylist(), cols.column("warnings").to_pylist())
        return sum(1 for st, w in pairs if (status is None or st == status) and (not warned or w))

    def to_pandas(self):
        """The table as a ``pandas.DataFrame`` (needs pandas)."""
        return self.arrow.to_pandas()

    def to_csv(self) -> str:
        """CSV text, each list column ``x`` flattened into ``x_1``, ``x_2``, … (empty cells where
        a value is missing)."""
        import csv
        import io

        arrow = self.arrow
        header: list[str] = []
        cells: list[list[Any]] = []  # one list of cell values per CSV column
        for k in arrow.column_names:
            values = arrow.column(k).to_pylist()
            width = max((len(v) for v in values if isinstance(v, list)), default=-1)
            if width < 0:  # not a list column
                header.append(k)
                cells.append(values)
                continue
            for j in range(width):
                header.append(f"{k}_{j + 1}")
                cells.append([v[j] if isinstance(v, list) and j < len(v) else None for v in values])
        blank = lambda v: "" if v is None or (type(v) is float and v != v) else v  # noqa: E731 - nan, None: empty
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(header)
        w.writerows([blank(v) for v in row] for row in zip(*cells))
        return buf.getvalue()

    def __len__(self) -> int:
        if self._arrow is not None and not hasattr(self._arrow, "select"):
            return self._arrow.metadata.num_rows
        return self.arrow.num_rows

    def __repr__(self) -> str:
        n_bad = len(self) - self.count("ok")
        return (
            f"SweepTable({len(self)} runs: {len(self) - n_bad} ok, {n_bad} failed"
            + (f", {self.unfinished} unfinished" if self.unfinished else "")
            + ")"
        )


def _schema(swept: list[str], values: dict[str, list[Any]]):
    """The table's columns and types: the swept fields typed from their values by Arrow's JSON
    reader (JSON text where one column would mix lists and numbers), then the fixed ones."""
    import io

    import pyarrow as pa
    import pyarrow.json as pj

    fields = [pa.field("run_id", pa.string()), pa.field("name", pa.string())]
    text = set()
    for k in swept:
        t = pa.float64()
        if k != "e0_norm":
            block = "".join(json.dumps({"v": v}, default=float) + "\n" for v in values.get(k, [])).encode()
            try:
                t = (
                    pj.read_json(
                        io.BytesIO(block), read_options=pj.ReadOptions(use_threads=False, block_size=len(block) + 1)
                    )
                    .schema.field("v")
                    .type
                    if block
                    else pa.float64()
                )
            except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError, KeyError):
                t = pa.string()
                text.add(k)
            if pa.types.is_null(t):
                t = pa.float64()
            if pa.types.is_struct(t):  # a table of values (e.g. a reference): kept as JSON text
                t = pa.string()
                text.add(k)
        fields.append(pa.field(k, t))
    fields += [pa.field(k, pa.string()) for k in ("status", "error", "warnings")]
    fields += [pa.field(k, pa.list_(pa.float64())) for k in LIST_METRICS]
    fields += [pa.field(k, pa.float64()) for k in SCALAR_METRICS]
    return pa.schema(fields), text


def _batches(ids: Iterable[str], log: Any, schema, text: set[str], size: int = 1024):
    """The latest rows of ``ids`` (in that order) as record batches of ``schema``: parsed by
    Arrow's JSON reader straight from the log's lines; in Python where a column holds JSON text
    or a block does not fit the schema."""
    import io

    import pyarrow as pa
    import pyarrow.json as pj

    names = schema.names
    opts = pj.ParseOptions(explicit_schema=schema, unexpected_field_behavior="ignore")

    def python(lines: list[bytes]):
        rows = []
        for line in lines:
            r = json.loads(line)
            for k in text:
                if r.get(k) is not None and not isinstance(r[k], str):
                    r[k] = json.dumps(r[k], default=float)
            rows.append({k: r.get(k) for k in names})
        return pa.RecordBatch.from_pylist(rows, schema=schema)

    def batch(lines: list[bytes]):
        if text:
            return python(lines)
        block = b"".join(lines)
        try:
            t = pj.read_json(
                io.BytesIO(block),
                read_options=pj.ReadOptions(use_threads=False, block_size=len(block) + 1),
                parse_options=opts,
            )
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
            return python(lines)
        return t.combine_chunks().to_batches()[0] if t.num_rows else python(lines)

    pending: list[bytes] = []
    for rid in ids:
        line = log.line(rid)
        if line is None:
            continue
        pending.append(line)
        if len(pending) >= size:
            yield batch(pending)
            pending = []
    if pending:
        yield batch(pending)


def _build_table(log: Any, index_of: dict[str, None], schema, text: set[str], out_dir: Path | None):
    """The grid's runs, each its latest row, in grid order: streamed batch by batch into
    ``table.parquet`` when there is a folder (the table then reads it when first asked), so the
    rows never sit in memory all at once; gathered in memory otherwise."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    with log.lines():
        if out_dir is None:
            return pa.Table.from_batches(list(_batches(index_of, log, schema, text)), schema=schema)
        with atomic_path(out_dir / "table.parquet") as tmp:
            with pq.ParquetWriter(tmp, schema) as writer:
                for batch in _batches(index_of, log, schema, text):
                    writer.write_batch(batch)
    return out_dir / "table.parquet"


def _write_csv(table: SweepTable, out_dir: Path) -> None:
    """``table.csv`` for up to :data:`CSV_MAX_ROWS` rows (a larger sweep removes a smaller one's,
    which would no longer match the table)."""
    if len(table) <= CSV_MAX_ROWS:
        atomic_write_text(out_dir / "table.csv", table.to_csv())
    else:
        (out_dir / "table.csv").unlink(missing_ok=True)


__all__ = ["CSV_MAX_ROWS", "LIST_METRICS", "SCALAR_METRICS", "SweepTable", "WARM_UP_MAX_RUNS"]
