"""Decide that a rerun has nothing to do without importing the stages (a no-op ``svgpipe run`` in well under a second).

The full decision (:class:`~svgpipe.pipeline.runner.Runner`) validates the config with every stage's params
model, which imports the stage modules and with them pandas, numpy and scipy. That is not needed to see
that NOTHING changed: after a complete run the runner records a *run key* in the manifest, the hash of

- the config file's text and the pipeline file's text (built-in or a file),
- the dataset folder's content (:func:`~svgpipe.pipeline.hashing.hash_tree`),
- the source of every svgpipe module the stages import (the code closures, read from the files without
  importing them; the module names are recorded with the key),
- the svgpipe version;

and a rerun of the same config recomputes it from the files alone. When it matches and every recorded output
is on disk with its recorded size and hash, every stage is cached. Anything else (a changed byte anywhere, a
missing output, a corrupt manifest, an option such as ``--force``) falls back to the full decision, which
gives the same answer whenever this one says "nothing to do".
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from svgpipe._version import __version__
from svgpipe.pipeline.hashing import TreeHashInBackground, hash_file, hash_obj, hash_text, hash_tree, module_source
from svgpipe.pipeline.sources import locate_pipeline, pipeline_text

RUN_KEY = "run_key"


def _pipeline_text(name: str, config_path: Path) -> str | None:
    """The text of the pipeline the config names (:func:`svgpipe.pipeline.sources.locate_pipeline`), or None."""
    found = locate_pipeline(name, config_path)
    return None if found is None else pipeline_text(found)



def _code_hash(modules: Iterable[str], source: Callable[[str], tuple[str, str] | None]) -> str | None:
    parts = []
    for name in sorted(modules):
        found = source(name)
        if found is None:
            return None
        parts.append(name + "\0" + found[1])
    return hash_text("\n".join(parts))


def run_key(config_text: str, pipeline_text: str, data_dir: Path, modules: Iterable[str], *,
            data_hash: str | None = None,
            source: Callable[[str], tuple[str, str] | None] = module_source) -> str | None:
    """The run key of a config (see the module docstring); None when a module's source cannot be read.

    ``data_hash``: the data folder's :func:`hash_tree` when already known (the runner's); ``source``: how a
    module's source is read (the runner passes the cached reader its stage keys used, so that the key records
    the code that ran, not an edit made meanwhile)."""
    code = _code_hash(modules, source)
    if code is None:
        return None
    return hash_obj({"config": hash_text(config_text), "pipeline": hash_text(pipeline_text),
                     "data": data_hash or hash_tree(data_dir), "code": code, "version": __version__})


def _config_paths(config_path: Path) -> tuple[str, Path, Path, str] | None:
    """(config text, data folder, output folder, pipeline name) read with a plain YAML load, or None."""
    import yaml

    try:
        text = config_path.read_text(encoding="utf-8")
        raw = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))  # noqa: S506 - safe loaders
    except (OSError, yaml.YAMLError):
        return None
    if not isinstance(raw, dict) or not all(isinstance(raw.get(k), str) for k in ("pipeline", "data", "output")):
        return None
    base = config_path.parent
    return text, (base / raw["data"]).resolve(), (base / raw["output"]).resolve(), raw["pipeline"]


def _outputs_intact(run_dir: Path, stages: dict[str, Any], names: list[str]) -> bool:
    for name in names:
        entry = stages.get(name)
        if not isinstance(entry, dict) or entry.get("status") != "done":
            return False
        for out in (entry.get("outputs") or {}).values():
            path = run_dir / out["path"]
            if not path.is_file() or path.stat().st_size != out["bytes"] or hash_file(path) != out["sha256"]:
                return False
    return True


def nothing_to_do(config_path: str | Path, data_hash: TreeHashInBackground | None = None
                  ) -> tuple[Path, list[str]] | None:
    """``(run directory, stage names)`` when a rerun of the config would find every stage cached, else None.

    Any doubt, a damaged manifest included, is None: the full decision of the runner then answers, with its
    errors. ``data_hash``: the data folder's hash under way (:func:`start_data_hash`)."""
    try:
        return _nothing_to_do(Path(config_path), data_hash)
    except Exception:  # noqa: BLE001 - see the docstring
        return None


def _nothing_to_do(config_path: Path, data_hash: TreeHashInBackground | None) -> tuple[Path, list[str]] | None:
    found = _config_paths(config_path)
    if found is None:
        return None
    text, data_dir, run_dir, pipeline = found
    try:
        manifest = json.loads((run_dir / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    recorded = manifest.get(RUN_KEY) if isinstance(manifest, dict) else None
    pipeline_text = _pipeline_text(pipeline, config_path)
    if not isinstance(recorded, dict) or pipeline_text is None or not data_dir.is_dir():
        return None
    names = manifest.get("order") or []
    # the outputs first: their hashes overlap the data hash running in the background
    if not _outputs_intact(run_dir, manifest.get("stages", {}), names):
        return None
    key = run_key(text, pipeline_text, data_dir, recorded.get("modules") or [],
                  data_hash=data_hash.result(data_dir) if data_hash else None)
    if key is None or key != recorded.get("key"):
        return None
    return run_dir, list(names)


def start_data_hash(config_path: str | Path, *, keep: bool = False) -> TreeHashInBackground | None:
    """The hash of the config's data folder, started in the background (:class:`TreeHashInBackground`), or
    None when the config does not name a data folder plainly (the runner then hashes it, or reports the error).

    ``keep``: for the console script, which asks :func:`say_nothing_to_do` before the CLI loads; the CLI's run
    then takes this hash (:func:`take_data_hash`) instead of hashing the data again."""
    found = _config_paths(Path(config_path))
    if found is None or not found[1].is_dir():
        return None
    started = TreeHashInBackground(found[1])
    if keep:
        _KEPT[Path(config_path).resolve()] = started
    return started


def take_data_hash(config_path: str | Path) -> TreeHashInBackground | None:
    """The data hash the console script kept for this config (taken once), or one started now."""
    return _KEPT.pop(Path(config_path).resolve(), None) or start_data_hash(config_path)


_KEPT: dict[Path, TreeHashInBackground] = {}
"""Data hashes started by the console script (``keep=True``), each for one run of the CLI to take."""

_ANSWERED_NO: set[Path] = set()
"""Configs this process already found something to do for (the console script asks before the CLI loads)."""


def say_nothing_to_do(config_path: str | Path, *, quiet: bool = False,
                      data_hash: TreeHashInBackground | None = None) -> bool:
    """True, after saying so on stderr (unless ``quiet``), when a plain rerun of the config has nothing to do.
    Asked once per config and process: the answer "no" is remembered (the check hashes the whole dataset)."""
    path = Path(config_path).resolve()
    if path in _ANSWERED_NO:
        return False
    done = nothing_to_do(path, data_hash)
    if done is None:
        _ANSWERED_NO.add(path)
        return False
    if not quiet:
        index = done[0] / "report" / "index.html"
        print(f"nothing to do: all {len(done[1])} stages cached -> {index if index.exists() else done[0]}",
              file=sys.stderr)
    return True

