"""Engine overhead: the wall time of a no-op rerun of the demo config (every stage cached), and the cold run.

Target (issue 2): under 1 s on 2 cores, interpreter start-up included. For scale, the bare
start-up of ``svgpipe --help`` is recorded beside it.

Cold run (issue 32: the cold demo under 8 s on 2 cores; the ``lpv`` stage is bench_lpv's): two figures, each
ours against today's path, the code of :data:`BASELINE_COMMIT` (``git archive`` into a temporary folder, run with
its own svgpipe on ``PYTHONPATH``), in the same run, interleaved (ours, then the baseline), best of
``BENCH_COLD_ROUNDS`` (default 1) rounds:

- ``engine.cold_demo_until_lti_s``: ``svgpipe run configs/demo.yaml --until lti`` into a new output folder
  (start-up, the pool, ingest, steady, differentiate, library, sindy-grid, residuals, lti);
- ``engine.report_stage_s``: the report stage alone (``--only report --force-stage report``) as a process, on a
  copy of the demo's finished run (``runs/demo``, made first when missing).
"""

from __future__ import annotations

import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.results import record

ROOT = Path(__file__).resolve().parents[1]
SVGPIPE = [sys.executable, "-m", "svgpipe.cli"]
BASELINE_COMMIT = "456c6e4"
"""main before issue 32's start-up, pool and report work ("today's path" of the cold-run figures)."""


def _time(cmd: list[str], repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _baseline_tree(folder: Path) -> Path | None:
    """The repository at :data:`BASELINE_COMMIT` (svgpipe, configs, pipelines, data), or None outside a git checkout
    that has it."""
    tree = folder / "baseline"
    archive = subprocess.run(["git", "archive", BASELINE_COMMIT, "svgpipe", "configs", "pipelines", "data"],
                             cwd=ROOT, capture_output=True)
    if archive.returncode != 0:
        return None
    tree.mkdir()
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive.stdout, check=True)
    return tree


def _config(tree: Path, output: Path) -> Path:
    """The demo config of ``tree`` writing into ``output`` (absolute paths: the config lives in the temp folder)."""
    text = (tree / "configs" / "demo.yaml").read_text()
    text = text.replace("data: ../data/demo", f"data: {tree / 'data' / 'demo'}")
    text = text.replace("output: ../runs/demo", f"output: {output}")
    path = output.with_suffix(".yaml")
    path.write_text(text)
    return path


def _process(tree: Path, args: list[str]) -> float:
    """Wall time (s) of ``python -m svgpipe ARGS`` with ``tree``'s svgpipe."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "svgpipe", *args], cwd=tree, env=env, check=True, capture_output=True)
    return time.perf_counter() - start


def bench_cold(folder: Path, rounds: int) -> None:
    """The cold run up to lti and the report stage, ours against :data:`BASELINE_COMMIT` (module doc)."""
    base = _baseline_tree(folder)
    if base is None:
        print(f"engine.cold_*: skipped (no commit {BASELINE_COMMIT} in this checkout)")
        return
    demo = ROOT / "runs" / "demo"
    times: dict[str, dict[str, list[float]]] = {"cold": {"ours": [], "base": []}, "report": {"ours": [], "base": []}}
    for k in range(rounds):
        for who, tree in (("ours", ROOT), ("base", base)):
            out = folder / f"cold-{who}-{k}"
            times["cold"][who].append(_process(tree, ["run", str(_config(tree, out)), "--until", "lti", "-q"]))
            shutil.rmtree(out, ignore_errors=True)
    for k in range(rounds):
        for who, tree in (("ours", ROOT), ("base", base)):
            out = folder / f"report-{who}-{k}"
            shutil.copytree(demo, out, ignore=shutil.ignore_patterns("report", ".svgpipe.lock"))
            times["report"][who].append(_process(tree, ["run", str(_config(tree, out)), "--only", "report",
                                                       "--force-stage", "report", "-q"]))
            shutil.rmtree(out, ignore_errors=True)
    load = f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    figures = (("engine.cold_demo_until_lti_s", "cold", "cold `svgpipe run configs/demo.yaml --until lti`"),
               ("engine.report_stage_s", "report", "the report stage alone as a process "
                "(--only report --force-stage report) on the demo's finished run"))
    for name, key, what in figures:
        ours, base_t = min(times[key]["ours"]), min(times[key]["base"])
        record(name, ours, "s", baseline=base_t, baseline_name=f"the same at commit {BASELINE_COMMIT}",
               note=f"{what}: ours / commit {BASELINE_COMMIT} = {ours / base_t:.2f}x (best of {rounds}, "
               f"interleaved); {load}")


def main() -> None:
    config = ROOT / "configs" / "demo.yaml"
    subprocess.run([*SVGPIPE, "run", str(config), "--quiet"], cwd=ROOT, check=True)  # make sure all is cached
    noop = _time([*SVGPIPE, "run", str(config), "--quiet"])
    startup = _time([*SVGPIPE, "--help"])
    record("engine.noop_rerun_demo", noop, "s", note="median of 5, all stages cached, incl. interpreter start-up")
    record("engine.cli_startup", startup, "s", note="svgpipe --help, for scale")
    with tempfile.TemporaryDirectory(prefix="svgpipe-bench-engine-") as tmp:
        bench_cold(Path(tmp), int(os.environ.get("BENCH_COLD_ROUNDS", "1")))


if __name__ == "__main__":
    main()
