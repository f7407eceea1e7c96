"""Run configs: safe YAML loading, a typed schema, and validation errors people can act on.

A config names a pipeline (a file in ``pipelines/``), the dataset folder, the output
folder, the global sections (``reference``, ``structure``, ``executor``, ``seed``) and one
section per stage, named like the stage and validated by that stage's params model.
Paths are relative to the config file. Every error names the file, the line and the key
path, with a suggestion for a near miss::

    configs/demo.yaml:14: sindy-grid.treshold: unknown key; did you mean 'threshold'?
"""

from __future__ import annotations

import difflib
import importlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, Field, PositiveFloat, ValidationError, field_validator, model_validator

from svgpipe.errors import InputError
from svgpipe.pipeline.registry import REGISTRY, Params, Stage

GLOBAL_KEYS = ("pipeline", "data", "output", "seed", "executor", "reference", "structure")


class ReferenceConfig(Params):
    """Reference values: SI units. ``moment_point`` is where the data's C_M is taken and
    ``elastic_axis`` where the model's C_M is taken, both as fractions of chord from the
    leading edge (C_M positive nose-up)."""

    chord: PositiveFloat = 3.54
    span: PositiveFloat = 0.708
    u_inf: PositiveFloat = 70.0
    rho: PositiveFloat = 1.225
    moment_point: float = Field(0.5, ge=-1.0, le=2.0)
    elastic_axis: float = Field(0.5, ge=-1.0, le=2.0)


class StructureConfig(Params):
    """The wing's structure (paper Eq. 1, Table 3) and how the ROM treats its motion.

    ``mode``: ``free`` (Eq. 1 integrated, coupled with the aero model), ``prescribed``
    (measured motion fed to the aero model) or ``clamped`` (no motion). The coupled
    eigenvalues (1/s) are the specification; decoupled parameters are solved from them.
    """

    mode: Literal["free", "prescribed", "clamped"] = "free"
    eigenvalues: dict[Literal["heave", "pitch"], tuple[float, float]] = {
        "heave": (-0.619, 31.3),
        "pitch": (-2.95, 134.0),
    }
    x_theta: float = 0.2
    r2: PositiveFloat = 0.333
    mass: PositiveFloat = 50.0
    g: float = 9.81
    nonlinear: bool = True

    @model_validator(mode="before")
    @classmethod
    def _mode_shorthand(cls, value: Any) -> Any:
        return {"mode": value} if isinstance(value, str) else value


class GlobalConfig(BaseModel):
    """The keys every config has, whatever its pipeline."""

    model_config = {"extra": "allow", "frozen": True}

    pipeline: str
    data: Path
    output: Path
    seed: int = 0
    executor: str = "local"
    reference: ReferenceConfig = ReferenceConfig()
    structure: StructureConfig = StructureConfig()

    @field_validator("executor")
    @classmethod
    def _executor(cls, value: str) -> str:
        ok = value == "local" or value == "dask" or value.startswith(("processes:", "dask:"))
        if not ok:
            raise ValueError("expected local, processes:N, dask or dask:tcp://host:port")
        return value


@dataclass(frozen=True)
class PipelineSpec:
    """An ordered list of stages, read from ``pipelines/<name>.yaml``."""

    name: str
    path: Path
    stages: tuple[Stage, ...]
    description: str = ""


@dataclass(frozen=True)
class RunConfig:
    """A validated config: paths resolved, stage params typed."""

    path: Path
    globals: GlobalConfig
    pipeline: PipelineSpec
    params: dict[str, Params]
    raw: dict[str, Any] = field(repr=False)

    @property
    def data_dir(self) -> Path:
        return self.globals.data

    @property
    def output_dir(self) -> Path:
        return self.globals.output

    def global_section(self, name: str) -> Any:
        value = getattr(self.globals, name)
        return value.model_dump(mode="json") if isinstance(value, BaseModel) else value


# --------------------------------------------------------------------------- YAML with lines


class _UniqueKeyLoader(yaml.SafeLoader):
    """Safe loader that refuses duplicate keys (a silent override is a classic config bug)."""


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    mapping: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in mapping:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key '{key}'", key_node.start_mark
            )
        mapping[key] = loader.construct_object(value_node, deep=deep)
    return mapping


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _key_lines(node: yaml.Node, prefix: tuple[str, ...] = ()) -> dict[tuple[str, ...], int]:
    """1-based line of every key path in a composed YAML document."""
    lines: dict[tuple[str, ...], int] = {}
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            path = (*prefix, str(key_node.value))
            lines[path] = key_node.start_mark.line + 1
            lines.update(_key_lines(value_node, path))
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            path = (*prefix, str(i))
            lines[path] = item.start_mark.line + 1
            lines.update(_key_lines(item, path))
    return lines


def load_yaml(path: Path) -> tuple[Any, dict[tuple[str, ...], int]]:
    """Parse a YAML file safely; returns the data and the line of every key path."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("config file not found", file=path) from None
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", file=path) from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else None
        raise InputError(f"invalid YAML: {exc.problem or exc.context}", file=path, line=line) from None
    return data, (_key_lines(node) if node is not None else {})


# --------------------------------------------------------------------------- errors


def _suggest(word: str, options: list[str]) -> str:
    close = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    return f"; did you mean '{close[0]}'?" if close else f"; expected one of: {', '.join(sorted(options))}"


def _fields_at(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """Field names of the (nested) model found at ``loc``, if it is a model."""
    current: Any = model
    for part in loc:
        if not (isinstance(current, type) and issubclass(current, BaseModel)):
            return None
        info = current.model_fields.get(str(part))
        if info is None:
            return None
        current = info.annotation
    if isinstance(current, type) and issubclass(current, BaseModel):
        return list(current.model_fields)
    return None


def _validation_error(
    exc: ValidationError,
    model: type[BaseModel],
    prefix: tuple[str, ...],
    file: Path,
    lines: dict[tuple[str, ...], int],
) -> InputError:
    err = exc.errors()[0]
    loc = tuple(str(p) for p in err["loc"])
    # pydantic adds union/validator tags ("function-before[...]"); keep the real keys
    loc = tuple(p for p in loc if "[" not in p)
    path = (*prefix, *loc)
    key = ".".join(path)
    line = None
    for n in range(len(path), 0, -1):
        if path[:n] in lines:
            line = lines[path[:n]]
            break
    if err["type"] == "extra_forbidden":
        options = _fields_at(model, tuple(loc[:-1])) or []
        message = "unknown key" + (_suggest(loc[-1], options) if options else "")
    elif err["type"] == "missing":
        message = "required key is missing"
    else:
        message = err["msg"]
        if "input" in err and not isinstance(err["input"], dict | list):
            message += f" (got {err['input']!r})"
    if len(exc.errors()) > 1:
        message += f" (and {len(exc.errors()) - 1} more problem(s))"
    return InputError(message, file=file, line=line, key=key)


# --------------------------------------------------------------------------- pipelines


def find_pipeline(name: str, config_path: Path) -> Path:
    """``pipelines/<name>.yaml`` next to the config or in a parent folder (or a path to a file)."""
    if name.endswith((".yaml", ".yml")):
        candidate = (config_path.parent / name).resolve()
        if candidate.exists():
            return candidate
    for folder in [config_path.parent.resolve(), *config_path.parent.resolve().parents]:
        candidate = folder / "pipelines" / f"{name}.yaml"
        if candidate.exists():
            return candidate
    raise InputError(f"pipeline '{name}' not found (looked for pipelines/{name}.yaml beside and above the config)",
                     file=config_path, key="pipeline")


def load_pipeline(path: Path) -> PipelineSpec:
    """Read a pipeline file and check that every stage's inputs are made by an earlier stage.

    A pipeline file holds ``stages:`` (stage names, in order), optionally ``description:`` and
    ``plugins:`` (modules to import first, which register stages of the user's own).
    """
    import svgpipe.stages  # noqa: F401 - registers the stages

    data, lines = load_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get("stages"), list):
        raise InputError("a pipeline file needs a 'stages:' list", file=path)
    keys = ["name", "description", "plugins", "stages"]
    unknown = set(data) - set(keys)
    if unknown:
        key = sorted(unknown)[0]
        raise InputError("unknown key" + _suggest(key, keys), file=path, line=lines.get((key,)), key=key)
    for i, module in enumerate(data.get("plugins") or []):
        # stages of the user's own, registered with @stage in an importable module
        try:
            importlib.import_module(str(module))
        except ImportError as exc:
            raise InputError(f"cannot import plugin module '{module}': {exc}", file=path,
                             line=lines.get(("plugins", str(i))), key=f"plugins[{i}]") from None
    stages: list[Stage] = []
    produced: set[str] = set()
    for i, name in enumerate(data["stages"]):
        line = lines.get(("stages", str(i)))
        if not isinstance(name, str) or name not in REGISTRY:
            raise InputError(f"unknown stage '{name}'" + _suggest(str(name), list(REGISTRY)),
                             file=path, line=line, key=f"stages[{i}]")
        stage = REGISTRY[name]
        for ref in stage.inputs.values():
            if not ref.startswith("source:") and ref not in produced:
                raise InputError(f"stage '{name}' needs '{ref}', which no earlier stage makes",
                                 file=path, line=line, key=f"stages[{i}]")
        produced.update(f"{name}/{out}" for out in stage.outputs)
        stages.append(stage)
    return PipelineSpec(name=str(data.get("name", path.stem)), path=path, stages=tuple(stages),
                        description=str(data.get("description", "")))


# --------------------------------------------------------------------------- configs


def load_config(path: str | Path) -> RunConfig:
    """Load and validate a run config; raises :class:`InputError` naming file, line and key."""
    path = Path(path)
    raw, lines = load_yaml(path)
    if not isinstance(raw, dict):
        raise InputError("a config must be a mapping of keys to values", file=path)
    if "pipeline" not in raw:
        raise InputError("required key is missing", file=path, key="pipeline")
    pipeline = load_pipeline(find_pipeline(str(raw["pipeline"]), path))
    stage_names = [s.name for s in pipeline.stages]
    allowed = [*GLOBAL_KEYS, *stage_names]
    for key in raw:
        if key not in allowed:
            hint = _suggest(str(key), allowed)
            if str(key) in REGISTRY:
                hint = f"; stage '{key}' is not part of pipeline '{pipeline.name}'"
            raise InputError("unknown key" + hint, file=path, line=lines.get((str(key),)), key=str(key))
    try:
        glob = GlobalConfig.model_validate({k: v for k, v in raw.items() if k in GLOBAL_KEYS})
    except ValidationError as exc:
        raise _validation_error(exc, GlobalConfig, (), path, lines) from None
    base = path.parent
    glob = glob.model_copy(update={"data": (base / glob.data).resolve(), "output": (base / glob.output).resolve()})
    if not glob.data.is_dir():
        raise InputError(f"data folder '{glob.data}' does not exist", file=path, line=lines.get(("data",)),
                         key="data")
    params: dict[str, Params] = {}
    for stage in pipeline.stages:
        section = raw.get(stage.name) or {}
        if not isinstance(section, dict):
            raise InputError("a stage section must be a mapping", file=path, line=lines.get((stage.name,)),
                             key=stage.name)
        try:
            params[stage.name] = stage.params.model_validate(section)
        except ValidationError as exc:
            raise _validation_error(exc, stage.params, (stage.name,), path, lines) from None
    return RunConfig(path=path.resolve(), globals=glob, pipeline=pipeline, params=params, raw=raw)
