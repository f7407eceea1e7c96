"""The artifact store: where a run's files live, and atomic writes (temp file + rename).

Layout of a run directory::

    <output>/artifacts/<stage>/<name>.parquet|json   tables and records of each stage
    <output>/models/                                  exported models (``models:<name>`` outputs)
    <output>/report/                                  the report (``report:<name>`` outputs)
    <output>/manifest.json                            the run manifest
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from svgpipe.errors import InputError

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


def encode(name: str, value: Any) -> bytes:
    """Serialise one output by its file name; deterministic for equal values."""
    if name.endswith(".parquet"):
        import pandas as pd  # lazy, as below: a no-op rerun never needs pandas/pyarrow (~0.4 s)
        import pyarrow as pa
        import pyarrow.parquet as pq

        if isinstance(value, pd.DataFrame):
            table = pa.Table.from_pandas(value, preserve_index=False)
        elif isinstance(value, pa.Table):  # a stage that assembles a large table without pandas (ingest)
            table = value
        else:
            raise TypeError(f"{name}: a .parquet output needs a DataFrame or a pyarrow Table, "
                            f"got {type(value).__name__}")
        sink = pa.BufferOutputStream()
        # dictionary-encode only the text columns (case ids, model names): on float columns the dictionary
        # attempt costs ~40 % of the write and makes the file larger
        text = [f.name for f in table.schema if not pa.types.is_floating(f.type) and not pa.types.is_integer(f.type)]
        pq.write_table(table, sink, compression="zstd", use_dictionary=text)
        return sink.getvalue().to_pybytes()
    if name.endswith(".json"):
        return (json.dumps(value, indent=2, sort_keys=True, allow_nan=False) + "\n").encode()
    if isinstance(value, str):
        return value.encode()
    if isinstance(value, bytes):
        return value
    raise TypeError(f"{name}: expected bytes or str, got {type(value).__name__}")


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


def row_count(name: str, data: bytes) -> int | None:
    """Rows of a Parquet output (from its footer), None for other files."""
    if not name.endswith(".parquet"):
        return None
    import pyarrow as pa
    import pyarrow.parquet as pq

    return pq.ParquetFile(pa.BufferReader(data)).metadata.num_rows
