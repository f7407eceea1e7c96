"""Reader throughput: 100 cases x 50,000 rows of Fluent report files, against pyarrow.csv on the same bytes.

Run from the repo root: ``.venv/bin/python -m bench.bench_ingest [--cases N] [--rows N]``.

Figures recorded:
- ``ingest_read_MBps``: our :func:`read_report_file` (header handling, pyarrow body, restart dedup,
  time checks) over all files; baseline: ``pyarrow.csv.read_csv`` on the same files (skip the 3 header
  lines, space delimiter, float64 columns) -- the target is within 2x of it;
- ``ingest_read_python_MBps``: the naive line-by-line Python parser on a few files, to show why the
  fast path exists;
- ``ingest_stage_s``: the whole ``ingest`` stage (case table, join, window, units, time base, gust) on
  the dataset (serial FakeContext).

The files are written once (one real file per case would take minutes to format in Python, so 4
distinct files are written and copied; every byte is still read from disk or page cache).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from bench.results import record
from svgpipe.io.fluent_read import _parse_slow, read_report_file
from svgpipe.io.fluent_write import write_report_file
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.ingest import IngestParams, ingest

COLUMNS = ("cl(wing)", "cm(wing)", "heave", "pitch", "flow-time")


def make_dataset(folder: Path, n_cases: int, n_rows: int) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    protos = []
    for j in range(4):
        p = folder / f"proto{j}.out"
        if not p.exists():
            steps = np.arange(1, n_rows + 1)
            t = steps * 1e-4
            data = np.column_stack([rng.standard_normal((n_rows, 4)) * [0.5, 0.02, 1e-3, 1e-2], t])
            write_report_file(p, name=f"loads-{j}", columns=COLUMNS, steps=steps, data=data, junk_step0=True)
        protos.append(p)
    files = []
    for i in range(n_cases):
        f = folder / f"case{i:03d}.out"
        if not f.exists():
            shutil.copyfile(protos[i % 4], f)
        files.append(f)
    lines = ["case_id,kind,files,gust_amplitude,gust_H,gust_t0"]
    lines += [f"c{i:03d},gust,{f.name},{7.62 if i % 2 else -7.62},27.8,1.0" for i, f in enumerate(files)]
    (folder / "cases.csv").write_text("\n".join(lines) + "\n")
    return files


def pyarrow_read(path: Path) -> pa.Table:
    return pacsv.read_csv(
        path,
        read_options=pacsv.ReadOptions(skip_rows=3, column_names=[f"c{j}" for j in range(len(COLUMNS) + 1)]),
        parse_options=pacsv.ParseOptions(delimiter=" "),
        convert_options=pacsv.ConvertOptions(column_types={f"c{j}": pa.float64() for j in range(6)}),
    )


def best(func, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--rows", type=int, default=50_000)
    args = ap.parse_args()
    folder = Path(tempfile.gettempdir()) / f"svgpipe-bench-ingest-{args.cases}x{args.rows}"
    t0 = time.perf_counter()
    files = make_dataset(folder, args.cases, args.rows)
    print(f"dataset: {folder} ({time.perf_counter() - t0:.1f} s to prepare)")
    mb = sum(f.stat().st_size for f in files) / 1e6

    # interleaved, per file: each file read by ours then by pyarrow, best of 3 per file and path,
    # so that load from other processes hits both paths alike
    t_ours = np.full(len(files), np.inf)
    t_pa = np.full(len(files), np.inf)
    for _ in range(3):
        for k, f in enumerate(files):
            a = time.perf_counter()
            read_report_file(f)
            b = time.perf_counter()
            pyarrow_read(f)
            c = time.perf_counter()
            t_ours[k] = min(t_ours[k], b - a)
            t_pa[k] = min(t_pa[k], c - b)
    t_o, t_p = float(t_ours.sum()), float(t_pa.sum())
    record("ingest_read_MBps", mb / t_o, "MB/s", note=f"{args.cases} files x {args.rows} rows, {mb:.0f} MB")
    record(
        "ingest_read_s",
        t_o,
        "s",
        baseline=t_p,
        baseline_name="pyarrow.csv same bytes",
        note=f"ratio < 1: slower than pyarrow; target >= 0.5 (within 2x); pyarrow {mb / t_p:.0f} MB/s",
    )

    few = files[:2]
    raw = [f.read_bytes() for f in few]

    def python_path() -> None:
        for f, r in zip(few, raw, strict=True):
            body = r.split(b"\n", 3)[3]
            _parse_slow(body, first_line=4, names=("Time Step", *COLUMNS), file=f, splitter=" ")

    t_py = best(python_path, repeat=1)
    mb_few = sum(len(r) for r in raw) / 1e6
    record("ingest_read_python_MBps", mb_few / t_py, "MB/s", note="naive line-by-line Python parser")

    ctx = FakeContext({"reference": {"chord": 3.54, "span": 0.708, "u_inf": 70.0, "rho": 1.225}})
    params = IngestParams(columns={"CL": "cl(wing)", "CM": "cm(wing)", "h": "heave", "theta": "pitch"})
    t_stage = best(lambda: ingest({"data": folder}, params, ctx), repeat=1)
    record("ingest_stage_s", t_stage, "s", note=f"whole ingest stage, {args.cases} cases, serial")


if __name__ == "__main__":
    main()
