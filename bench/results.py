"""Shared recorder for `make bench`: prints each figure and appends it to bench/results.json."""

from __future__ import annotations

import json
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results.json"


def budget(default: float = 60.0) -> float:
    """This module's time budget in s (set by ``python -m bench``; ``default`` when run on its own)."""
    return float(os.environ.get("BENCH_BUDGET_S", default))


def median_time(fn: Callable[[], Any], repeat: int = 3) -> tuple[float, Any]:
    """Median wall time (s) of ``repeat`` calls of ``fn`` and the last result."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def record(
    name: str,
    value: float,
    unit: str,
    *,
    baseline: float | None = None,
    baseline_name: str | None = None,
    note: str = "",
) -> dict:
    """Print one figure and add it to ``bench/results.json`` (replacing a record of the same name).

    For a comparison give ``baseline`` (the naive path's value, same unit); the ratio is
    ``baseline / value`` for times (how many times faster ours is). Each record also gets the machine load
    at the time (``os.getloadavg()``: 1, 5, 15 min) and the run it belongs to (``python -m bench`` sets it).
    """
    rec: dict = {"name": name, "value": value, "unit": unit}
    line = f"{name}: {value:.4g} {unit}"
    if baseline is not None:
        ratio = baseline / value if value else float("inf")
        rec.update(baseline=baseline, ratio=ratio)
        if baseline_name:
            rec["baseline_name"] = baseline_name
        line += f"  (baseline {baseline_name or ''} {baseline:.4g} {unit}, ratio {ratio:.1f}x)"
    if note:
        rec["note"] = note
        line += f"  [{note}]"
    rec["load"] = [round(v, 2) for v in os.getloadavg()]
    rec["run"] = os.environ.get("BENCH_RUN", "standalone")
    rec["module"] = os.environ.get("BENCH_MODULE", "")
    print(line + f"  (load {rec['load'][0]:.1f})", flush=True)
    records = json.loads(RESULTS.read_text()) if RESULTS.exists() else []
    records = [r for r in records if r.get("name") != name] + [rec]
    RESULTS.write_text(json.dumps(records, indent=2) + "\n")
    return rec
