"""`make bench`: run every ``bench/bench_*.py``, each in its own process and within a time budget.

Each module records its figures through :func:`bench.results.record` into ``bench/results.json``: a timing is
a ratio against a baseline measured in the same run (the naive or today's path, timed on a sample and
extrapolated where running it whole would take minutes), and every record carries the machine load
(``os.getloadavg``) and the id of the run. A full run starts a fresh results.json; ``python -m bench NAME ...``
runs the modules whose names contain one of the NAMEs and replaces only their records.

Budgets: a module learns its budget (s) from ``BENCH_BUDGET_S`` and should size its measurements to it; one that
overruns twice its budget (+ 30 s) is stopped and reported as failed, so that one module cannot stall
``make bench`` (about 18 min in all on the quiet 2-core machine). A new ``bench_*.py`` runs with
:data:`DEFAULT_BUDGET` unless it is listed in :data:`BUDGETS`.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
BUDGETS: dict[str, float] = {
    # measured on the quiet 2-core machine (2026-12-25); a module's time is mostly its baseline's (today's or the
    # naive path measured in the same run), so these are the times the comparisons take, not ours
    "bench_engine": 140.0,  # a cold demo run first when runs/demo is missing, no-op reruns, then ours against
    # the commit before issue 32: a cold run --until lti and the report stage, once each
    "bench_openfoam": 12.0,
    "bench_ingest": 75.0,
    "bench_lpv": 310.0,  # the lpv stage at its commit, ours and bd75241's on the demo; truth (d)
    "bench_control": 50.0,  # the step on a busy machine, the cvxpy comparison, the turbulence evaluation
    "bench_accuracy": 30.0,
    "bench_rom": 45.0,
    "bench_stlsq": 12.0,
    "bench_synth": 8.0,
    "bench_sindy_grid": 240.0,  # the demo grid, 10x finer, parsimony rules, degree 2 screened and in full
    "bench_scale": 60.0,
    "bench_indicial": 100.0,  # clamped: indicial fixed, fit, fit by the previous path; free wing: fixed, fit
}
"""Seconds per module on the quiet 2-core machine (about 18 min in all)."""
DEFAULT_BUDGET = 20.0


def main() -> int:
    names = sorted(p.stem for p in HERE.glob("bench_*.py"))
    selected = [n for n in names if any(arg in n for arg in sys.argv[1:])] if len(sys.argv) > 1 else names
    results = HERE / "results.json"
    if len(selected) == len(names) and results.exists():
        results.unlink()  # a full run: every figure from this run
    run_id = time.strftime("%Y-%m-%dT%H:%M:%S")
    failed, total = [], time.perf_counter()
    for name in selected:
        budget = BUDGETS.get(name, DEFAULT_BUDGET)
        print(f"== {name} (budget {budget:.0f} s, load {os.getloadavg()[0]:.1f})", flush=True)
        env = {**os.environ, "BENCH_BUDGET_S": str(budget), "BENCH_RUN": run_id, "BENCH_MODULE": name}
        start = time.perf_counter()
        try:
            rc = subprocess.run([sys.executable, "-m", f"bench.{name}"], cwd=HERE.parent, env=env,
                                timeout=2 * budget + 30).returncode
        except subprocess.TimeoutExpired:
            rc = "timeout"
        took = time.perf_counter() - start
        if rc != 0:  # a broken benchmark must not hide the others' figures
            failed.append(name)
            print(f"!! {name} failed ({rc})", flush=True)
        over = " OVER BUDGET" if took > budget else ""
        print(f"   ({took:.1f} s{over})", flush=True)
    print(f"make bench: {time.perf_counter() - total:.0f} s; results: {results}"
          + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
