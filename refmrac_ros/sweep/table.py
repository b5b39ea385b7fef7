"""The sweep's result table: rows streamed to Parquet part files, merged into ``results.parquet``.

Finished rows are written, every :data:`PART_ROWS` of them, as a complete
part file in ``<out>/parts/`` (so memory stays bounded and a killed sweep
loses at most those rows and the chunks in flight; Ctrl-C loses nothing);
at the end, or on Ctrl-C, the parts and any earlier
table are merged into ``results.parquet``, one row per run, sorted by run
index, written to a temporary file and renamed (never half-written). The
content depends only on the runs, not on the engine, the workers or the
order the chunks finished in.

A folder belongs to one sweep: ``sweep.json`` and the schema metadata of
every part and of the table record the sweep's :func:`fingerprint` (the
resolved spec with its base inlined, and the package version), and a table
or part of another fingerprint is refused with one line, never mixed in.
Every file is written through :func:`refmrac_ros.files.atomic_output`:
never through a link, never half-written.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from refmrac_ros import __version__
from refmrac_ros.errors import ConfigError, OutputError
from refmrac_ros.files import atomic_output, output_file, write_atomic

TABLE = "results.parquet"
PARTS = "parts"
#: The sweep that a folder belongs to: its name, fingerprint, runs and the package version.
SWEEP_FILE = "sweep.json"
#: The key of the fingerprint in a part's or the table's Parquet schema metadata.
FINGERPRINT_KEY = b"refmrac.sweep.fingerprint"


def fingerprint(portable: dict) -> str:
    """SHA-256 of the resolved sweep (:meth:`SweepSpec.portable`: the spec with its base inlined, ``set`` applied)
    and the package version: two sweeps share it only when every run of one is the same run of the other.
    """
    text = json.dumps({"sweep": portable, "version": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def sweep_record(out: Path) -> dict | None:
    """``sweep.json`` of ``out`` (None if there is none); a damaged one is a one-line error."""
    path = Path(out) / SWEEP_FILE
    if not path.exists() and not path.is_symlink():
        return None
    try:
        rec = json.loads(path.read_text())
        if not isinstance(rec, dict) or not isinstance(rec.get("fingerprint"), str):
            raise ValueError("no fingerprint")
        return rec
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise ConfigError(str(path), f"is not a sweep record ({str(exc).splitlines()[0][:80]})") from None


def write_sweep_record(out: Path, name: str, fp: str, total: int) -> None:
    """Write ``sweep.json``: the folder now belongs to this sweep."""
    write_atomic(Path(out) / SWEEP_FILE, json.dumps({"name": name, "fingerprint": fp, "runs": total,
                                                     "version": __version__}, indent=2) + "\n")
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
    """Parts of the table of a sweep into ``out``; :meth:`merge` writes ``results.parquet``.

    ``fp`` is the sweep's :func:`fingerprint`: it is written into every part and the table, and a part or
    table of another fingerprint found in the folder is refused (``ConfigError``), never merged.
    """

    def __init__(self, out: Path, columns: dict[str, str], fp: str = "") -> None:
        self.out = Path(out)
        self.columns = columns
        self.fp = fp
        self.parts = self.out / PARTS
        if self.parts.is_symlink() or (self.parts.exists() and not self.parts.is_dir()):
            raise OutputError("is a symlink or a file, not the sweep's parts folder; not written through",
                              field=str(self.parts))
        self.parts.mkdir(parents=True, exist_ok=True)
        self._n = len(list(self.parts.glob("part-*.parquet")))
        self._pending: list[dict] = []

    def _write(self, table: pa.Table, path: Path) -> None:
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), FINGERPRINT_KEY: self.fp.encode()})
        with atomic_output(path, "wb") as fh:
            pq.write_table(table, fh)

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
        self._write(rows_table(self._pending, self.columns), self.parts / f"part-{os.getpid()}-{self._n:06d}.parquet")
        self._pending = []

    def done_runs(self) -> set[int]:
        """Run indices already in the table or in parts (what ``--resume`` skips)."""
        done: set[int] = set()
        for t in self._tables():
            done.update(t.column("run").to_pylist())
        return done

    def _read(self, path: Path) -> pa.Table:
        if path.is_symlink():
            raise OutputError("is a symlink; not read as a part of this sweep", field=str(path))
        t = read_table(path)
        theirs = (t.schema.metadata or {}).get(FINGERPRINT_KEY, b"").decode(errors="replace")
        if theirs != self.fp:
            raise ConfigError(str(path), "belongs to another sweep (its fingerprint differs); not mixed into this "
                                         "table: give another --out, or --overwrite")
        if t.schema.names != list(self.columns):
            raise ConfigError(str(path), "has other columns than this sweep's table; not mixed in")
        return t

    def _tables(self) -> list[pa.Table]:
        out = []
        table = self.out / TABLE
        if table.exists() or table.is_symlink():
            out.append(self._read(table))
        for p in sorted(self.parts.glob("part-*.parquet")):
            out.append(self._read(p))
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
        output_file(path, "results table")
        self._write(merged, path)
        for p in self.parts.glob("part-*.parquet"):
            p.unlink()
        return merged


def read_table(path) -> pa.Table:
    """A ``results.parquet``; a file that is not one is a one-line error."""
    try:
        return pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise ConfigError(str(path), f"is not a sweep results table ({str(exc).splitlines()[0][:120]})") from None
