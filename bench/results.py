"""Shared recorder for `make bench`: prints each figure and appends it to bench/results.json."""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results.json"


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
    ``baseline / value`` for times (how many times faster ours is).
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
    print(line, flush=True)
    records = json.loads(RESULTS.read_text()) if RESULTS.exists() else []
    records = [r for r in records if r.get("name") != name] + [rec]
    RESULTS.write_text(json.dumps(records, indent=2) + "\n")
    return rec
