"""A readable summary of a run directory's manifest (``svgpipe inspect``)."""

from __future__ import annotations

import json
from pathlib import Path

from svgpipe.errors import InputError


def describe_run(run_dir: Path) -> str:
    """Stages in run order with status, key, wall time, warnings and outputs (rows, bytes)."""
    path = run_dir / "manifest.json"
    if not path.exists():
        raise InputError("no manifest.json here: not a svgpipe run directory (or nothing has run yet)", file=run_dir)
    try:
        manifest = json.loads(path.read_text())
    except ValueError as exc:
        raise InputError(f"manifest is not valid JSON: {exc}", file=path) from None
    lines = [
        f"run: {run_dir}",
        f"config: {manifest.get('config', '?')}  pipeline: {manifest.get('pipeline', '?')}  "
        f"executor: {manifest.get('executor', '?')}  svgpipe {manifest.get('svgpipe_version', '?')}",
        "",
    ]
    stages = manifest.get("stages", {})
    order = [n for n in manifest.get("order", []) if n in stages] + sorted(set(stages) - set(manifest.get("order", [])))
    for name in order:
        entry = stages[name]
        status = entry.get("status", "?")
        key = (entry.get("key") or "")[:12]
        wall = entry.get("wall_time_s")
        wall_text = f"{wall:8.2f} s" if isinstance(wall, int | float) else " " * 10
        lines.append(f"{name:<14} {status:<7} {wall_text}  key {key}")
        for _name, out in sorted(entry.get("outputs", {}).items()):
            rows = out.get("rows")
            rows_text = f"{rows} rows" if rows is not None else "-"
            lines.append(f"    {out['path']:<48} {rows_text:>12} {out['bytes']:>10} B  {out['sha256'][:12]}")
        for key_name, value in sorted(entry.get("notes", {}).items()):
            lines.append(f"    note {key_name}: {json.dumps(value)[:100]}")
        for warning in entry.get("warnings", []):
            lines.append(f"    warning: {warning}")
    return "\n".join(lines)
