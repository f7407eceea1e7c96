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

Each figure also against :data:`PREVIOUS_COMMIT` (main before this session's lazy stage registration and the
pool's warm-up of the report's matplotlib), in the same rounds, wall and CPU (user + system of the process and its
workers) both: ours / previous.
"""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.git_tree import commit_tree
from bench.results import record

ROOT = Path(__file__).resolve().parents[1]
SVGPIPE = [sys.executable, "-m", "svgpipe.cli"]
BASELINE_COMMIT = "456c6e4"
"""main before issue 32's start-up, pool and report work ("today's path" of the cold-run figures)."""
PREVIOUS_COMMIT = "6457eeb"
"""main before the lazy stage registration and the report's warm pool (the previous path of this session)."""


def _time(cmd: list[str], repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _baseline_tree(folder: Path, commit: str = BASELINE_COMMIT) -> Path | None:
    """The repository at ``commit`` (svgpipe, configs, pipelines, data), or None outside a git checkout that has
    it."""
    tree = folder / f"baseline-{commit}"
    return tree if commit_tree(commit, tree, ("svgpipe", "configs", "pipelines", "data")) else None


def _config(tree: Path, output: Path) -> Path:
    """The demo config of ``tree`` writing into ``output`` (absolute paths: the config lives in the temp folder)."""
    text = (tree / "configs" / "demo.yaml").read_text()
    text = text.replace("data: ../data/demo", f"data: {tree / 'data' / 'demo'}")
    text = text.replace("output: ../runs/demo", f"output: {output}")
    path = output.with_suffix(".yaml")
    path.write_text(text)
    return path


def _process(tree: Path, args: list[str]) -> tuple[float, float]:
    """(wall, CPU) s of ``python -m svgpipe ARGS`` with ``tree``'s svgpipe (CPU: user + system, workers included)."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "svgpipe", *args], cwd=tree, env=env, check=True, capture_output=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def bench_cold(folder: Path, rounds: int) -> None:
    """The cold run up to lti and the report stage, ours against :data:`BASELINE_COMMIT` and
    :data:`PREVIOUS_COMMIT` (module doc)."""
    trees = {"ours": ROOT}
    for who, commit in (("base", BASELINE_COMMIT), ("previous", PREVIOUS_COMMIT)):
        tree = _baseline_tree(folder, commit)
        if tree is None:
            print(f"engine.cold_*: no commit {commit} in this checkout: not compared")
        else:
            trees[who] = tree
    demo = ROOT / "runs" / "demo"
    times: dict[str, dict[str, list[tuple[float, float]]]] = {"cold": {w: [] for w in trees},
                                                               "report": {w: [] for w in trees}}
    for k in range(rounds):
        for who, tree in trees.items():
            out = folder / f"cold-{who}-{k}"
            times["cold"][who].append(_process(tree, ["run", str(_config(tree, out)), "--until", "lti", "-q"]))
            shutil.rmtree(out, ignore_errors=True)
    for k in range(rounds):
        for who, tree in trees.items():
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
        best = {w: (min(t for t, _ in v), min(c for _, c in v)) for w, v in times[key].items()}
        (ours, ours_cpu) = best["ours"]
        versus = [f"ours / commit {commit} = {ours / best[w][0]:.2f}x wall, {ours_cpu / best[w][1]:.2f}x CPU "
                  f"({best[w][0]:.2f} s, {best[w][1]:.2f} s CPU)"
                  for w, commit in (("base", BASELINE_COMMIT), ("previous", PREVIOUS_COMMIT)) if w in best]
        base = best.get("base", best.get("previous", (None, None)))[0]
        record(name, ours, "s", baseline=base, baseline_name=f"the same at commit {BASELINE_COMMIT}",
               note=f"{what}: ours {ours:.2f} s wall, {ours_cpu:.2f} s CPU; {'; '.join(versus)} (best of {rounds}, "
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
