"""The run manifest (``<output>/manifest.json``): per stage its cache key, hashes, status, timings,
row counts, warnings and notes, plus the svgpipe version. Written atomically after every stage."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from svgpipe._version import __version__
from svgpipe.io.files import atomic_write

SCHEMA = "svgpipe.manifest/1"


def load_manifest(run_dir: Path) -> dict[str, Any]:
    """The manifest of ``run_dir``, or an empty one (a corrupt manifest is treated as none)."""
    path = run_dir / "manifest.json"
    try:
        data = json.loads(path.read_text())
        if data.get("schema") == SCHEMA and isinstance(data.get("stages"), dict):
            return data
    except (OSError, ValueError):
        pass
    return {"schema": SCHEMA, "svgpipe_version": __version__, "stages": {}}


def save_manifest(run_dir: Path, manifest: dict[str, Any]) -> None:
    manifest["svgpipe_version"] = __version__
    text = json.dumps(manifest, indent=2, sort_keys=True, allow_nan=False) + "\n"
    # not fsync-ed, like the artifacts (store.write): a manifest cut short by a power failure reads as none
    # (load_manifest) and the stages run again; its fsync would also flush every artifact written before it
    atomic_write(run_dir / "manifest.json", text.encode(), durable=False)
