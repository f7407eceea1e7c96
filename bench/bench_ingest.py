"""Reader throughput on 1e6-row Fluent report files, against ``pyarrow.csv.read_csv`` in the same run.

Run from the repo root: ``.venv/bin/python -m bench.bench_ingest [--rows N] [--cases N]`` (about 20 s;
the files are written once into the temp folder and reused).

Figures recorded (times: best of 7 rounds for the clean file, 3 for the others, each round ours then
pyarrow, so that load from other processes hits both alike; ``ratio`` in results.json is pyarrow time
/ our time; the note gives our time / pyarrow time, best of the rounds and median of the per-round
ratios, the figure of the goal "within 1.2x"; the 1-minute load average is recorded beside each):

- ``ingest_read_s``: :func:`read_report_file` (header, body, step-0 drop, restart dedup, time checks,
  columns as numpy arrays) on a clean file (single spaces, as Fluent writes); baseline:
  ``pyarrow.csv.read_csv`` of the same file (3 header lines skipped, space delimiter, float64
  columns, left as an arrow table) -- the goal is within 1.2x;
- ``ingest_read_tabs_s``: the same rows tab separated; baseline: pyarrow with a tab delimiter on it;
- ``ingest_read_respaced_s``: the same rows with runs of spaces between fields and trailing spaces
  (the vectorised repair path; pyarrow cannot read this file, so the baseline is pyarrow on the clean
  one); ``ingest_read_restart_header_s``: the clean rows with a repeated header block in the middle;
- ``ingest_read_python_MBps``: the naive line-by-line Python parser on 50,000 rows, to show why the
  fast path exists;
- ``ingest_process_s``: the whole ``svgpipe run --until ingest`` process (start-up, hashing, the stage, the
  Parquet artifacts written) on 4 cases of the 1e6-row file, against two bare ``python`` + ``pyarrow``
  processes on the same files: reading them (the column names from the third line, ``pyarrow.csv.read_csv``
  with float64 columns as above; the goal "within 2x"), and reading them and writing one Parquet file as
  svgpipe writes its artifacts (LZ4, no dictionary on float columns: the same work minus svgpipe's checks,
  repairs, gust, time base, hashes and manifest); best of 3 interleaved rounds. (Until 2026-12-23 the bare
  script read every line of each file in Python for its header and had pyarrow infer the column types: a
  baseline 1.6x slower than it should be, which flattered the ratio.) Wall and CPU (user + system of the process
  and its children) are both given, and the same command at :data:`PREVIOUS_COMMIT` (``git archive`` of its
  ``svgpipe`` into the temp folder) runs in the same rounds: ours / previous;
- ``ingest_process_startup_cpu_s``: the CPU time of ``svgpipe run --until ingest --dry-run`` on those files (start-up,
  config, pipeline, the plan: what the lazy stage registry changes, without the files' reading), ours against
  :data:`PREVIOUS_COMMIT` and a bare python importing pyarrow's csv and parquet; best of 5 interleaved rounds;
- ``ingest_process_imports_s``: the import time of that process (the sum of ``python -X importtime``'s self
  times), ours against :data:`PREVIOUS_COMMIT`, beside a bare python importing pyarrow's csv and parquet;
- ``ingest_stage_s``: the whole ``ingest`` stage (case table, join, window, units, time base, gust) on
  ``--cases`` cases of 50,000 rows (serial FakeContext).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from bench.git_tree import commit_tree
from bench.results import record
from svgpipe.io.fluent.read import read_report_file
from svgpipe.io.fluent.write import write_report_file
from svgpipe.io.parsing import parse_slow
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.ingest import IngestParams, ingest

ROOT = Path(__file__).resolve().parents[1]
COLUMNS = ("cl(wing)", "cm(wing)", "heave", "pitch", "flow-time")
HEADER_LINES = 3


def write_proto(path: Path, n_rows: int, seed: int = 0) -> Path:
    """A clean report file of ``n_rows`` steps (plus the junk step 0), written once and reused."""
    if not path.exists():
        rng = np.random.default_rng(seed)
        steps = np.arange(1, n_rows + 1)
        data = np.column_stack([rng.standard_normal((n_rows, 4)) * [0.5, 0.02, 1e-3, 1e-2], steps * 1e-4])
        write_report_file(path.with_suffix(".tmp"), name="loads", columns=COLUMNS, steps=steps, data=data,
                          junk_step0=True)
        path.with_suffix(".tmp").rename(path)
    return path


def _split_header(raw: bytes) -> tuple[bytes, bytes]:
    pos = 0
    for _ in range(HEADER_LINES):
        pos = raw.index(b"\n", pos) + 1
    return raw[:pos], raw[pos:]


def write_variants(clean: Path) -> dict[str, Path]:
    """The clean file's rows tab separated, respaced (3 spaces, a trailing space), and with a repeated header."""
    out = {}
    head, body = _split_header(clean.read_bytes())
    makers: dict[str, Callable[[], bytes]] = {
        "tabs": lambda: head + body.replace(b" ", b"\t"),
        "respaced": lambda: head + body.replace(b" ", b"   ").replace(b"\n", b" \n"),
        "restart_header": lambda: head + body[: body.index(b"\n", len(body) // 2) + 1] + head
        + body[body.index(b"\n", len(body) // 2) + 1 :],
    }
    for name, make in makers.items():
        p = clean.with_name(f"{clean.stem}-{name}.out")
        if not p.exists():
            p.with_suffix(".tmp").write_bytes(make())
            p.with_suffix(".tmp").rename(p)
        out[name] = p
    return out


def pyarrow_read(path: Path, delimiter: str = " ") -> pa.Table:
    """The baseline: pyarrow.csv on the file, header lines skipped, float64 columns."""
    names = [f"c{j}" for j in range(len(COLUMNS) + 1)]
    return pacsv.read_csv(
        path,
        read_options=pacsv.ReadOptions(skip_rows=HEADER_LINES, column_names=names),
        parse_options=pacsv.ParseOptions(delimiter=delimiter),
        convert_options=pacsv.ConvertOptions(column_types={c: pa.float64() for c in names}),
    )


def interleaved(ours: Callable[[], object], base: Callable[[], object], repeat: int) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) of ``repeat`` rounds of ``ours`` then ``base``."""
    t_ours, t_base = np.empty(repeat), np.empty(repeat)
    for k in range(repeat):
        a = time.perf_counter()
        ours()
        b = time.perf_counter()
        base()
        t_ours[k], t_base[k] = b - a, time.perf_counter() - b
    return t_ours, t_base


def _load() -> str:
    return f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"


def bench_reader(clean: Path, variants: dict[str, Path], n_rows: int) -> None:
    """Our reader against pyarrow.csv, per file variant (see the module doc)."""
    tb = read_report_file(clean)
    assert tb.n_rows == n_rows and all("Time Step 0" in w for w in tb.warnings)  # Fluent writes step 0
    cases = [
        ("ingest_read_s", clean, lambda: pyarrow_read(clean), "pyarrow.csv same file"),
        ("ingest_read_tabs_s", variants["tabs"], lambda: pyarrow_read(variants["tabs"], "\t"),
         "pyarrow.csv tab delimiter, same file"),
        ("ingest_read_respaced_s", variants["respaced"], lambda: pyarrow_read(clean),
         "pyarrow.csv on the clean file (cannot read this one)"),
        ("ingest_read_restart_header_s", variants["restart_header"], lambda: pyarrow_read(clean),
         "pyarrow.csv on the clean file (cannot read this one)"),
    ]
    for k, (name, path, base, base_name) in enumerate(cases):
        t_ours, t_base = interleaved(lambda p=path: read_report_file(p), base, repeat=7 if k == 0 else 3)
        best, best_base = float(t_ours.min()), float(t_base.min())
        mb = path.stat().st_size / 1e6
        record(name, best, "s", baseline=best_base, baseline_name=base_name,
               note=f"reader / pyarrow = {best / best_base:.2f}x best of {len(t_ours)}, "
               f"{float(np.median(t_ours / t_base)):.2f}x median of the rounds (goal for the clean file: <= 1.2x); "
               f"{n_rows} rows, {mb:.0f} MB, {mb / best:.0f} MB/s; {_load()}")


def bench_python_path(clean: Path) -> None:
    """The naive line-by-line parser on the first 50,000 rows (what the readers avoid)."""
    head, body = _split_header(clean.read_bytes())
    body = body[: body.index(b"\n", min(len(body) - 1, 50_000 * 110)) + 1]
    t0 = time.perf_counter()
    parse_slow(body, first_line=4, names=("Time Step", *COLUMNS), file=clean, splitter=" ")
    t = time.perf_counter() - t0
    record("ingest_read_python_MBps", len(body) / 1e6 / t, "MB/s", note=f"naive line-by-line Python parser; {_load()}")


def bench_stage(folder: Path, proto: Path, n_cases: int) -> None:
    """The whole ingest stage on ``n_cases`` copies of a 50,000-row file."""
    folder.mkdir(parents=True, exist_ok=True)
    lines = ["case_id,kind,files,gust_amplitude,gust_H,gust_t0"]
    for i in range(n_cases):
        f = folder / f"case{i:03d}.out"
        if not f.exists():
            shutil.copyfile(proto, f)
        lines.append(f"c{i:03d},gust,{f.name},{7.62 if i % 2 else -7.62},27.8,1.0")
    (folder / "cases.csv").write_text("\n".join(lines) + "\n")
    ctx = FakeContext({"reference": {"chord": 3.54, "span": 0.708, "u_inf": 70.0, "rho": 1.225}})
    params = IngestParams(columns={"CL": "cl(wing)", "CM": "cm(wing)", "h": "heave", "theta": "pitch"})
    t0 = time.perf_counter()
    ingest({"data": folder}, params, ctx)
    record("ingest_stage_s", time.perf_counter() - t0, "s",
           note=f"whole ingest stage, {n_cases} cases x 50000 rows, serial; {_load()}")


BARE = """
import sys
from pathlib import Path
import pyarrow as pa, pyarrow.csv as c, pyarrow.parquet as pq
tables = []
for f in sorted(Path(sys.argv[1]).glob("*.out")):
    with f.open() as fh:
        columns = [fh.readline() for _ in range(3)][2]
    names = ["step"] + [s.strip('"') for s in columns.strip("()\\n").split('" "')][1:]
    tables.append(c.read_csv(f, read_options=c.ReadOptions(skip_rows=3, column_names=names),
                             parse_options=c.ParseOptions(delimiter=" "),
                             convert_options=c.ConvertOptions(column_types=dict.fromkeys(names, pa.float64()))))
if sys.argv[2] == "write":
    pq.write_table(pa.concat_tables(tables), Path(sys.argv[3]) / "bare.parquet", compression="lz4",
                   use_dictionary=False)
"""


PREVIOUS_COMMIT = "6457eeb"
"""main before the lazy stage registration (issue 32): ``--until ingest`` imported every stage's module."""


def _timed(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """(wall, CPU) seconds of a process (CPU: user + system of it and of the children it waited for). It runs in
    the folder of its ``PYTHONPATH``: ``python -m`` puts the working folder first on ``sys.path``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env,
                   cwd=(env or {}).get("PYTHONPATH"))
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _import_s(cmd: list[str], env: dict[str, str] | None = None) -> float:
    """Seconds the process spent importing (the sum of ``-X importtime``'s self times of its main process)."""
    proc = subprocess.run([cmd[0], "-X", "importtime", *cmd[1:]], check=True, capture_output=True, text=True,
                          env=env, cwd=(env or {}).get("PYTHONPATH"))
    return sum(int(line.split("|")[0].split(":")[1]) for line in proc.stderr.splitlines()
               if line.startswith("import time:") and "self [us]" not in line) / 1e6


def bench_process(folder: Path, clean: Path, n_cases: int = 4) -> None:
    """``svgpipe run --until ingest`` as a process against bare python + pyarrow processes and against the same
    command at :data:`PREVIOUS_COMMIT` (module doc)."""
    data = folder / "data"
    data.mkdir(parents=True, exist_ok=True)
    lines = ["case_id,kind,files,gust_amplitude,gust_H,gust_t0"]
    for i in range(n_cases):
        f = data / f"case{i}.out"
        if not f.exists():
            os.link(clean, f) if clean.stat().st_dev == data.stat().st_dev else shutil.copyfile(clean, f)
        lines.append(f"c{i},gust,{f.name},{7.62 if i % 2 else -7.62},27.8,1.0")
    (data / "cases.csv").write_text("\n".join(lines) + "\n")
    (folder / "run.yaml").write_text(
        "pipeline: gust\ndata: data\noutput: run\ningest:\n  columns: {CL: cl(wing), CM: cm(wing), h: heave, "
        "theta: pitch}\n")
    previous = previous_tree(folder, PREVIOUS_COMMIT)
    trees = {"ours": ROOT, **({"previous": previous} if previous is not None else {})}

    def svgpipe(tree: Path) -> tuple[list[str], dict[str, str]]:
        cmd = [sys.executable, "-m", "svgpipe", "run", str(folder / "run.yaml"), "--until", "ingest", "-q"]
        return cmd, {**os.environ, "PYTHONPATH": str(tree)}

    def bare(mode: str) -> list[str]:
        return [sys.executable, "-c", BARE, str(data), mode, str(folder)]

    rounds = 3
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in (*trees, "read", "write")}
    for _ in range(rounds):  # interleaved: load from other processes hits every variant alike
        for who, tree in trees.items():
            shutil.rmtree(folder / "run", ignore_errors=True)
            times[who].append(_timed(*svgpipe(tree)))
        times["read"].append(_timed(bare("read")))
        times["write"].append(_timed(bare("write")))
    best = {k: (min(w for w, _ in v), min(c for _, c in v)) for k, v in times.items()}
    mb = sum(f.stat().st_size for f in data.glob("*.out")) / 1e6
    (wall, cpu), (read, read_cpu), (write, write_cpu) = best["ours"], best["read"], best["write"]
    prev = ""
    if "previous" in best:
        pw, pc = best["previous"]
        prev = f"; commit {PREVIOUS_COMMIT} {pw:.2f} s wall, {pc:.2f} s CPU: ours / it = {wall / pw:.2f}x wall, " \
               f"{cpu / pc:.2f}x CPU"
    record("ingest_process_s", wall, "s", baseline=read, baseline_name="python + pyarrow.csv reading the files",
           note=f"svgpipe run --until ingest / bare read = {wall / read:.2f}x wall, {cpu / read_cpu:.2f}x CPU "
           f"({cpu:.2f} / {read_cpu:.2f} s; goal <= 2x), / bare read + Parquet write ({write:.2f} s, "
           f"{write_cpu:.2f} s CPU) = {wall / write:.2f}x wall, {cpu / write_cpu:.2f}x CPU{prev}; {n_cases} cases, "
           f"{mb:.0f} MB; best of {rounds} interleaved; {_load()}")
    startup: dict[str, list[tuple[float, float]]] = {k: [] for k in (*trees, "bare")}
    for _ in range(5):  # start-up to the plan (--dry-run: the config, the pipeline, the stage modules imported)
        for who, tree in trees.items():
            cmd, env = svgpipe(tree)
            shutil.rmtree(folder / "run", ignore_errors=True)  # (a run folder: its outputs' hashes checked)
            startup[who].append(_timed([*cmd, "--dry-run"], env))
        startup["bare"].append(_timed([sys.executable, "-c", "import pyarrow.csv, pyarrow.parquet"]))
    first = {k: (min(w for w, _ in v), min(c for _, c in v)) for k, v in startup.items()}
    (sw, sc), (bw, bc) = first["ours"], first["bare"]
    prev = ""
    if "previous" in first:
        pw, pc = first["previous"]
        prev = f"; commit {PREVIOUS_COMMIT} {pw:.2f} s wall, {pc:.2f} s CPU: ours / it = {sw / pw:.2f}x wall, " \
               f"{sc / pc:.2f}x CPU"
    record("ingest_process_startup_cpu_s", sc, "s", baseline=first.get("previous", (None, None))[1],
           baseline_name=f"the same at commit {PREVIOUS_COMMIT}",
           note=f"svgpipe run --until ingest --dry-run (start-up, config, pipeline, plan): {sw:.2f} s wall, {sc:.2f} s "
           f"CPU{prev}; a bare python importing pyarrow.csv and pyarrow.parquet {bw:.2f} s wall, {bc:.2f} s CPU "
           f"(ours / bare = {sc / bc:.2f}x CPU); best of 5 interleaved; {_load()}")
    imports = {who: _import_s(*svgpipe(tree)) for who, tree in trees.items()}
    bare_imports = _import_s([sys.executable, "-c", "import pyarrow, pyarrow.csv, pyarrow.parquet"])
    prev = (f", commit {PREVIOUS_COMMIT} {imports['previous']:.2f} s: ours / it = "
            f"{imports['ours'] / imports['previous']:.2f}x") if "previous" in imports else ""
    record("ingest_process_imports_s", imports["ours"], "s", baseline=imports.get("previous"),
           baseline_name=f"the same at commit {PREVIOUS_COMMIT}",
           note=f"import time of svgpipe run --until ingest (sum of -X importtime self times){prev}; a bare python "
           f"importing pyarrow, pyarrow.csv, pyarrow.parquet {bare_imports:.2f} s (ours / bare = "
           f"{imports['ours'] / bare_imports:.2f}x); {_load()}")


def previous_tree(folder: Path, commit: str) -> Path | None:
    """This repository's ``svgpipe`` package at ``commit`` (extracted into ``folder`` once), or None outside a git
    checkout that has it."""
    tree = folder / f"svgpipe-{commit}"
    if (tree / "svgpipe").is_dir():
        return tree
    if not commit_tree(commit, tree):
        print(f"ingest_process: no commit {commit} in this checkout: ours against the bare processes only")
        return None
    return tree


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--cases", type=int, default=20)
    args, _ = ap.parse_known_args()  # (`python -m bench ingest` passes its filter words on)
    folder = Path(tempfile.gettempdir()) / "svgpipe-bench-ingest"
    folder.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    clean = write_proto(folder / f"loads-{args.rows}.out", args.rows)
    variants = write_variants(clean)
    small = write_proto(folder / "loads-50000.out", 50_000, seed=1)
    print(f"files: {folder} ({time.perf_counter() - t0:.1f} s to prepare)", flush=True)
    bench_reader(clean, variants, args.rows)
    bench_python_path(clean)
    bench_stage(folder / f"stage-{args.cases}", small, args.cases)
    bench_process(folder / "process", clean)


if __name__ == "__main__":
    main()
