"""The artifact store: where a run's files live, and atomic writes (temp file + rename).

Layout of a run directory::

    <output>/artifacts/<stage>/<name>.parquet|json   tables and records of each stage
    <output>/models/                                  exported models (``models:<name>`` outputs)
    <output>/report/                                  the report (``report:<name>`` outputs)
    <output>/manifest.json                            the run manifest
"""

from __future__ import annotations

import hashlib
import io
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from svgpipe.errors import InputError
from svgpipe.io.files import atomic_write
from svgpipe.pipeline.hashing import hash_file

if TYPE_CHECKING:
    import pyarrow as pa

PREFIXES = {"models:": "models", "report:": "report"}


def output_path(run_dir: Path, stage: str, name: str) -> Path:
    """Where the output ``name`` of ``stage`` lives inside ``run_dir``."""
    for prefix, folder in PREFIXES.items():
        if name.startswith(prefix):
            return run_dir / folder / name[len(prefix) :]
    return run_dir / "artifacts" / stage / name


def artifact_path(run_dir: Path, ref: str) -> Path:
    """Path of an input reference ``"<stage>/<name>"``."""
    stage, _, name = ref.partition("/")
    return output_path(run_dir, stage, name)


def prepare(name: str, value: Any) -> bytes | pa.Table:
    """One output made ready to write, by its file name: a Parquet output as an arrow table, anything else
    as the file's bytes. Everything that can fail on the value fails here, before the runner writes any of a
    stage's outputs."""
    if name.endswith(".parquet"):
        import pyarrow as pa

        if isinstance(value, pa.Table):  # a stage that assembles a large table without pandas (ingest)
            return value
        import pandas as pd  # lazy, as below: a no-op rerun never needs pandas/pyarrow (~0.4 s)

        if isinstance(value, pd.DataFrame):
            return pa.Table.from_pandas(value, preserve_index=False)
        raise TypeError(f"{name}: a .parquet output needs a DataFrame or a pyarrow Table, got {type(value).__name__}")
    if name.endswith(".json"):
        return (json.dumps(value, indent=2, sort_keys=True, allow_nan=False) + "\n").encode()
    if isinstance(value, str):
        return value.encode()
    if isinstance(value, bytes):
        return value
    raise TypeError(f"{name}: expected bytes or str, got {type(value).__name__}")


def _write_parquet(table: pa.Table, where: Any) -> None:
    """The one Parquet writer of artifacts; deterministic for equal tables.

    Dictionary encoding only for the text columns (case ids, model names): on float columns the dictionary
    attempt costs ~40 % of the write and makes the file larger. LZ4 (LZ4_RAW, read by pyarrow, polars and
    duckdb) rather than zstd: float histories barely compress either way (the demo's artifacts are 14 %
    larger), and it writes in ~0.6x the time.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    text = [f.name for f in table.schema if not pa.types.is_floating(f.type) and not pa.types.is_integer(f.type)]
    pq.write_table(table, where, compression="lz4", use_dictionary=text)


def write(path: Path, prepared: bytes | pa.Table) -> dict[str, Any]:
    """Write a :func:`prepare`-d output to ``path`` atomically; its record: ``sha256``, ``bytes``, ``rows``
    (rows of a Parquet output, else None).

    Not fsync-ed: the runner hashes a cached output again before it reuses it, so a file cut short by a power
    failure is made again, not trusted. A table is written by pyarrow straight into the temp file (no copy of
    it in memory; for a 4 x 1e6-row table that copy, on fresh memory, cost more than the encoding).
    """
    if isinstance(prepared, bytes):
        atomic_write(path, prepared, durable=False)
        return {"sha256": hashlib.sha256(prepared).hexdigest(), "bytes": len(prepared), "rows": None}
    atomic_write(path, lambda tmp: _write_parquet(prepared, str(tmp)), durable=False)
    return {"sha256": hash_file(path), "bytes": path.stat().st_size, "rows": prepared.num_rows}


def encode(name: str, value: Any) -> bytes:
    """The bytes :func:`write` would put on disk for this output (for tests)."""
    prepared = prepare(name, value)
    if isinstance(prepared, bytes):
        return prepared
    sink = io.BytesIO()
    _write_parquet(prepared, sink)
    return sink.getvalue()


def load(path: Path) -> Any:
    """Read an artifact back: DataFrame for Parquet, dict for JSON, bytes otherwise."""
    if not path.exists():
        raise InputError("artifact is missing; run the stage that makes it first", file=path)
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path).to_pandas()
    if path.suffix == ".json":
        return json.loads(path.read_text())
    return path.read_bytes()
