"""Where a config's pipeline file is and its text, importing nothing heavy: shared by the pipeline reader
(:mod:`svgpipe.pipeline.spec`) and the no-op check (:mod:`svgpipe.pipeline.fastpath`)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

BUILTIN_PACKAGE = "svgpipe.pipelines"
"""The package holding the built-in pipelines (``builtin:<name>`` is ``svgpipe/pipelines/<name>.yaml``)."""


def locate_pipeline(name: str, config_path: Path) -> Path | str | None:
    """Where pipeline ``name`` of the config ``config_path`` is: a path (``name`` may be a ``.yaml`` path relative
    to the config), ``pipelines/<name>.yaml`` beside or above the config, else ``"builtin:<name>"``; None when
    there is none (the no-op check of :mod:`svgpipe.pipeline.fastpath` asks this too)."""
    if name.endswith((".yaml", ".yml")):
        candidate = (config_path.parent / name).resolve()
        return candidate if candidate.is_file() else None
    for folder in [config_path.parent.resolve(), *config_path.parent.resolve().parents]:
        candidate = folder / "pipelines" / f"{name}.yaml"
        if candidate.is_file():
            return candidate
    return f"builtin:{name}" if (resources.files(BUILTIN_PACKAGE) / f"{name}.yaml").is_file() else None


def pipeline_text(source: Path | str) -> str:
    """The text of a pipeline source: a path, or ``builtin:<name>`` (a file of ``svgpipe/pipelines/``)."""
    if isinstance(source, str) and source.startswith("builtin:"):
        return (resources.files(BUILTIN_PACKAGE) / f"{source.removeprefix('builtin:')}.yaml").read_text(
            encoding="utf-8")
    return Path(source).read_text(encoding="utf-8")
