"""The sweep's result table: rows streamed to Parquet part files, merged into ``results.parquet``.

Finished rows are written, every :data:`PART_ROWS` of them, as a complete
part file in ``<out>/parts/`` (so memory stays bounded and a killed sweep
loses at most those rows and the chunks in flight; Ctrl-C loses nothing);
at the end, or on Ctrl-C, the parts and any earlier
table are merged into ``results.parquet``, one row per run, sorted by run
index, written to a temporary file and renamed (never half-written). The
content depends only on the runs, not on the engine, the workers or the
order the chunks finished in.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from refmrac_ros.errors import ConfigError
from refmrac_ros.files import output_file

TABLE = "results.parquet"
PARTS = "parts"
#: Rows per part file (a part per chunk would cost the parent a file per chunk to write and read back).
PART_ROWS = 100


_TYPES = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "text": pa.string(), "json": pa.string()}


def _column(values: list, kind: str):
    """An Arrow array of one column of ``kind`` (see :meth:`SweepSpec.columns`); ``json`` is JSON text, NaN null."""
    if kind == "json":
        values = [None if v is None else json.dumps(v, sort_keys=True) for v in values]
    elif kind == "float":       # NaN (a metric that does not exist for the run, e.g. no settling) is null
        values = [None if v is None or v != v else float(v) for v in values]
    return pa.array(values, type=_TYPES[kind])


def rows_table(rows: list[dict], columns: dict[str, str]) -> pa.Table:
    """The rows as a table of ``columns`` (name -> kind, in order); a row missing one has null there."""
    return pa.table({c: _column([r.get(c) for r in rows], kind) for c, kind in columns.items()})


class ResultTable:
    """Parts of the table of a sweep into ``out``; :meth:`merge` writes ``results.parquet``."""

    def __init__(self, out: Path, columns: dict[str, str]) -> None:
        self.out = Path(out)
        self.columns = columns
        self.parts = self.out / PARTS
        self.parts.mkdir(parents=True, exist_ok=True)
        self._n = len(list(self.parts.glob("part-*.parquet")))
        self._pending: list[dict] = []

    def add(self, rows: list[dict]) -> None:
        """Take finished ``rows``; every :data:`PART_ROWS` rows are written as one more complete part file."""
        self._pending += rows
        if len(self._pending) >= PART_ROWS:
            self.flush()

    def flush(self) -> None:
        """Write the rows taken since the last part as a complete part file."""
        if not self._pending:
            return
        self._n += 1
        final = self.parts / f"part-{os.getpid()}-{self._n:06d}.parquet"
        tmp = final.with_suffix(".tmp")
        pq.write_table(rows_table(self._pending, self.columns), tmp)
        tmp.replace(final)
        self._pending = []

    def done_runs(self) -> set[int]:
        """Run indices already in the table or in parts (what ``--resume`` skips)."""
        done: set[int] = set()
        for t in self._tables():
            done.update(t.column("run").to_pylist())
        return done

    def _tables(self) -> list[pa.Table]:
        out = []
        table = self.out / TABLE
        if table.exists():
            out.append(read_table(table))
        for p in sorted(self.parts.glob("part-*.parquet")):
            out.append(pq.read_table(p))
        return out

    def merge(self) -> pa.Table:
        """``results.parquet`` from the earlier table and the parts, one row per run, by run index."""
        self.flush()
        tables = self._tables()
        merged = pa.concat_tables(tables) if tables else rows_table([], self.columns)
        runs = merged.column("run").to_pylist()
        first = {}
        for i, r in enumerate(runs):          # a run twice (resumed after a kill mid-write): keep one
            first.setdefault(r, i)
        order = sorted(first.values(), key=lambda i: runs[i])
        merged = merged.take(pa.array(order, type=pa.int64()))
        path = self.out / TABLE
        tmp = self.out / (TABLE + ".tmp")
        output_file(path, "results table")
        pq.write_table(merged, tmp)
        tmp.replace(path)
        for p in self.parts.glob("part-*.parquet"):
            p.unlink()
        return merged


def read_table(path) -> pa.Table:
    """A ``results.parquet``; a file that is not one is a one-line error."""
    try:
        return pq.read_table(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise ConfigError(str(path), f"is not a sweep results table ({str(exc).splitlines()[0][:120]})") from None
