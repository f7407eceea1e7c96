"""What the runner runs: a pipeline (ordered stages) and a run spec (the pipeline with its params and globals).

The engine never reads a run config: the CLI has :mod:`svgpipe.config` validate the YAML into a
:class:`RunSpec` and hands that to the :class:`~svgpipe.pipeline.runner.Runner`. Pipelines are found by
:func:`find_pipeline` (a path, a ``pipelines/`` folder beside the config or above it up to its repository root, or a
built-in one shipped in :mod:`svgpipe.pipelines`) and read by :func:`load_pipeline`, which imports the pipeline's
``plugins:`` and looks its stages up in the registry (built-in stages must be declared first: ``import
svgpipe.stages``, which does not import their modules).
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from svgpipe.errors import InputError
from svgpipe.pipeline.registry import REGISTRY, Params, Stage, input_ref
from svgpipe.pipeline.sources import BUILTIN_PACKAGE, locate_pipeline, pipeline_text
from svgpipe.pipeline.yaml_file import load_yaml, parse_yaml


@dataclass(frozen=True)
class PipelineSpec:
    """An ordered list of stages, read from a pipeline file (``source``: its path or ``builtin:<name>``)."""

    name: str
    source: str
    stages: tuple[Stage, ...]
    description: str = ""
    plugins: tuple[str, ...] = ()
    """the modules the pipeline file imported to register its own stages"""
    deferred: tuple[str, ...] = ()
    """stages left unresolved because the plugins were not imported (``--dry-run``); empty for a real run"""
    order: tuple[str, ...] = ()
    """every stage name in pipeline order, the deferred ones included (empty: ``stage_names``)"""

    @property
    def stage_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.stages)

    @property
    def all_names(self) -> tuple[str, ...]:
        """The pipeline's stage names in order, with the deferred (plugin, not imported) ones."""
        return self.order or self.stage_names


@dataclass(frozen=True)
class RunSpec:
    """Everything a run needs, validated: the pipeline, each stage's params, the global sections.

    ``globals`` maps a section name (``reference``, ``structure``, ``seed``, ...) to the value handed to the
    stages that declare it in ``uses`` (a pydantic model or a JSON-able value; both enter the cache keys in
    their JSON form). Paths and the executor are kept apart: results never depend on them, so they are not
    part of the provenance hash. ``source`` is the config file, for messages.
    """

    pipeline: PipelineSpec
    params: Mapping[str, Params]
    globals: Mapping[str, Any]
    data_dir: Path
    output_dir: Path
    executor: str = "local"
    source: Path | None = None


def suggest(word: str, options: list[str]) -> str:
    """``"; did you mean 'x'?"`` for a near miss, else the list of options."""
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else f"; expected one of: {', '.join(sorted(options))}"


def builtin_pipelines() -> list[str]:
    """Names of the pipelines shipped with svgpipe."""
    return sorted(p.name[:-5] for p in resources.files(BUILTIN_PACKAGE).iterdir() if p.name.endswith(".yaml"))


def find_pipeline(name: str, config_path: Path) -> Path | str:
    """:func:`locate_pipeline`, or an InputError naming the config and what was searched."""
    found = locate_pipeline(name, config_path)
    if found is not None:
        return found
    if name.endswith((".yaml", ".yml")):
        raise InputError(f"pipeline file '{name}' not found (relative to the config's folder)", file=config_path,
                         key="pipeline")
    raise InputError(f"pipeline '{name}' not found: not a built-in one ({', '.join(builtin_pipelines())}) and no "
                     f"pipelines/{name}.yaml beside the config or above it up to its repository root; 'pipeline:' "
                     "may also be the path of a pipeline file", file=config_path, key="pipeline")


def _read(source: Path | str) -> tuple[Any, dict[tuple[str, ...], int]]:
    if isinstance(source, Path):
        return load_yaml(source)
    return parse_yaml(pipeline_text(source), source)


def _from_plugin(name: str, plugins: tuple[str, ...]) -> bool:
    """A stage not registered, or registered by one of ``plugins`` (imported earlier in this process)."""
    stage = REGISTRY.get(name)
    plugins = tuple(m for m in plugins if m.partition(".")[0] != "svgpipe")  # svgpipe's own: imported already
    return stage is None or any(stage.module == m or stage.module.startswith(m + ".") for m in plugins)


def load_pipeline(source: Path | str, *, import_plugins: bool = True) -> PipelineSpec:
    """Read a pipeline file and check that every stage's inputs are made by an earlier stage.

    A pipeline file holds ``stages:`` (stage names, in order), optionally ``description:`` and
    ``plugins:`` (modules to import first, which register stages of the user's own). With
    ``import_plugins=False`` (``--dry-run``) the plugins are not imported: a stage name the registry does not
    know is kept as *deferred* (it may come from a plugin), and inputs made by a deferred stage are not checked.
    """
    data, lines = _read(source)
    where = str(source)
    if not isinstance(data, dict) or not isinstance(data.get("stages"), list):
        raise InputError("a pipeline file needs a 'stages:' list", file=where)
    keys = ["name", "description", "plugins", "stages"]
    unknown = set(data) - set(keys)
    if unknown:
        key = sorted(unknown)[0]
        raise InputError("unknown key" + suggest(key, keys), file=where, line=lines.get((key,)), key=key)
    plugins = tuple(str(m) for m in data.get("plugins") or ())
    for i, module in enumerate(plugins if import_plugins else ()):
        # stages of the user's own, registered with @stage in an importable module
        try:
            importlib.import_module(str(module))
        except ImportError as exc:
            raise InputError(f"cannot import plugin module '{module}': {exc}", file=where,
                             line=lines.get(("plugins", str(i))), key=f"plugins[{i}]") from None
        except Exception as exc:  # the plugin's own code failed (a SyntaxError, an error at import): the user's
            raise InputError(f"plugin module '{module}' failed on import: {type(exc).__name__}: {exc}", file=where,
                             line=lines.get(("plugins", str(i))), key=f"plugins[{i}]") from None
    stages: list[Stage] = []
    produced: set[str] = set()
    deferred: list[str] = []
    for i, name in enumerate(data["stages"]):
        line = lines.get(("stages", str(i)))
        if plugins and not import_plugins and isinstance(name, str) and _from_plugin(name, plugins):
            deferred.append(name)  # from a plugin, perhaps: known only once the plugins are imported
            continue
        if not isinstance(name, str) or name not in REGISTRY:
            raise InputError(f"unknown stage '{name}'" + suggest(str(name), list(REGISTRY)),
                             file=where, line=line, key=f"stages[{i}]")
        stage = REGISTRY[name]
        for declared in stage.inputs.values():
            ref, optional = input_ref(declared)
            if optional and ref.partition("/")[0] not in [s.name for s in stages]:
                continue  # an optional input this pipeline does not make: the stage gets None
            if not ref.startswith("source:") and ref not in produced and ref.partition("/")[0] not in deferred:
                raise InputError(f"stage '{name}' needs '{ref}', which no earlier stage makes",
                                 file=where, line=line, key=f"stages[{i}]")
        produced.update(f"{name}/{out}" for out in stage.output_names)
        stages.append(stage)
    default_name = source.stem if isinstance(source, Path) else source.removeprefix("builtin:")
    return PipelineSpec(name=str(data.get("name", default_name)), source=where, stages=tuple(stages),
                        description=str(data.get("description", "")),
                        plugins=plugins, deferred=tuple(deferred),
                        order=tuple(str(n) for n in data["stages"]) if deferred else ())
