"""Run configs: safe YAML loading, a typed schema, and validation errors people can act on.

A config names a pipeline (a file in ``pipelines/``), the dataset folder, the output
folder, the global sections (``reference``, ``structure``, ``executor``, ``seed``) and one
section per stage, named like the stage and validated by that stage's params model.
Paths are relative to the config file. Every error names the file, the line and the key
path, with a suggestion for a near miss::

    configs/demo.yaml:14: sindy-grid.treshold: unknown key; did you mean 'threshold'?
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError, field_validator

from svgpipe.errors import InputError
from svgpipe.pipeline.registry import REGISTRY, Stage
from svgpipe.pipeline.spec import RunSpec, find_pipeline, load_pipeline, suggest
from svgpipe.pipeline.yaml_file import load_yaml
from svgpipe.stages.settings import ReferenceSettings, StructureSettings

GLOBAL_KEYS = ("pipeline", "data", "output", "seed", "executor", "reference", "structure")


class GlobalConfig(BaseModel):
    """The keys every config has, whatever its pipeline."""

    model_config = {"extra": "allow", "frozen": True}

    pipeline: str
    data: Path
    output: Path
    seed: int = 0
    executor: str = "local"
    reference: ReferenceSettings = ReferenceSettings()
    structure: StructureSettings = StructureSettings()

    @field_validator("executor")
    @classmethod
    def _executor(cls, value: str) -> str:
        ok = value == "local" or value == "dask" or value.startswith(("processes:", "dask:"))
        if not ok:
            raise ValueError("expected local, processes:N, dask or dask:tcp://host:port")
        return value


# --------------------------------------------------------------------------- errors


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
        message = "unknown key" + (suggest(loc[-1], options) if options else "")
    elif err["type"] == "missing":
        message = "required key is missing"
    else:
        message = err["msg"]
        if "input" in err and not isinstance(err["input"], dict | list):
            message += f" (got {err['input']!r})"
    if len(exc.errors()) > 1:
        message += f" (and {len(exc.errors()) - 1} more problem(s))"
    return InputError(message, file=file, line=line, key=key)


# --------------------------------------------------------------------------- sizes

MAX_AXIS_POINTS = 10_000
"""The most points of a ``{logspace: [start, stop, num]}`` axis (the demo's grid has 26 x 17)."""
MAX_COUNT = 10_000_000
"""The largest integer a stage section may hold (counts, iterations, sizes); ``seed`` is not bounded."""
SIZE_BOUNDS = {("control", "horizon"): (10.0, "s"), ("control", "preview_distance"): (1000.0, "m")}
"""Lengths that set the size of a problem (MPC horizon, gust preview), with their largest value."""


def _as_number(value: Any) -> float:
    """``value`` as a number for a bound check (YAML reads ``1e9`` as a string; pydantic would take it), else 0
    (not a number: the schema reports it)."""
    if isinstance(value, bool):
        return 0.0
    try:
        return float(value)
    except (TypeError, ValueError):
        return 0.0


def _check_sizes(value: Any, path: tuple[str, ...], file: Path, lines: dict[tuple[str, ...], int]) -> None:
    """InputError for any size a user controls beyond its bound, before anything is allocated for it."""
    def fail(message: str) -> InputError:
        line = next((lines[path[:n]] for n in range(len(path), 0, -1) if path[:n] in lines), None)
        return InputError(message, file=file, line=line, key=".".join(path))

    if isinstance(value, dict):
        for k, v in value.items():
            _check_sizes(v, (*path, str(k)), file, lines)
        return
    if isinstance(value, list):
        if path and path[-1] == "logspace" and len(value) == 3 and not _as_number(value[2]) <= MAX_AXIS_POINTS:
            raise fail(f"{value[2]} points: at most {MAX_AXIS_POINTS} on one grid axis")
        for i, v in enumerate(value):
            _check_sizes(v, (*path, str(i)), file, lines)
        return
    bound = SIZE_BOUNDS.get(path[-2:]) if len(path) >= 2 else None
    if bound is not None and not _as_number(value) <= bound[0]:
        raise fail(f"{value} {bound[1]} is beyond the bound of {bound[0]:g} {bound[1]}")
    if isinstance(value, int) and not isinstance(value, bool) and path and path[0] != "seed" and \
            abs(value) > MAX_COUNT:
        raise fail(f"{value} is larger than any count svgpipe takes ({MAX_COUNT:.0e})")


# --------------------------------------------------------------------------- configs


def load_config(path: str | Path, *, import_plugins: bool = True, until: str | None = None) -> RunSpec:
    """Load and validate a run config into the :class:`RunSpec` the runner takes; raises
    :class:`InputError` naming file, line and key. ``import_plugins=False`` (``--dry-run``): the pipeline's
    ``plugins:`` are not imported, the sections of stages they may register are kept unchecked.

    ``until`` (``svgpipe run --until STAGE``): the sections of the stages after STAGE are checked to be mappings
    but their params are not validated (that imports each stage's module: :mod:`svgpipe.stages`); they are
    validated by the run that selects them. A stage up to STAGE that ``uses`` the provenance (the hash of the
    whole validated config) has every section validated."""
    import svgpipe.stages  # noqa: F401 - declares the built-in stages before the pipeline names them

    path = Path(path)
    raw, lines = load_yaml(path)
    if not isinstance(raw, dict):
        raise InputError("a config must be a mapping of keys to values", file=path)
    if "pipeline" not in raw:
        raise InputError("required key is missing", file=path, key="pipeline")
    _check_sizes(raw, (), path, lines)
    # the global keys first: a pipeline's plugins are imported only for a config that is valid so far
    try:
        glob = GlobalConfig.model_validate({k: v for k, v in raw.items() if k in GLOBAL_KEYS})
    except ValidationError as exc:
        raise _validation_error(exc, GlobalConfig, (), path, lines) from None
    base = path.parent
    glob = glob.model_copy(update={"data": (base / glob.data).resolve(), "output": (base / glob.output).resolve()})
    if not glob.data.is_dir():
        raise InputError(f"data folder '{glob.data}' does not exist", file=path, line=lines.get(("data",)),
                         key="data")
    pipeline = load_pipeline(find_pipeline(str(raw["pipeline"]), path), import_plugins=import_plugins)
    stage_names = list(pipeline.all_names)
    allowed = [*GLOBAL_KEYS, *stage_names]
    for key in raw:
        if key not in allowed:
            hint = suggest(str(key), allowed)
            if str(key) in REGISTRY:
                hint = f"; stage '{key}' is not part of pipeline '{pipeline.name}'"
            raise InputError("unknown key" + hint, file=path, line=lines.get((str(key),)), key=str(key))
    params: dict[str, Any] = {}
    checked = _validated_stages(pipeline.stages, until)
    for stage in pipeline.stages:
        section = raw.get(stage.name) or {}
        if not isinstance(section, dict):
            raise InputError("a stage section must be a mapping", file=path, line=lines.get((stage.name,)),
                             key=stage.name)
        if stage.name not in checked:
            continue
        try:
            params[stage.name] = stage.params.model_validate(section)
        except ValidationError as exc:
            raise _validation_error(exc, stage.params, (stage.name,), path, lines) from None
    return RunSpec(pipeline=pipeline, params=params,
                   globals={"reference": glob.reference, "structure": glob.structure, "seed": glob.seed},
                   data_dir=glob.data, output_dir=glob.output, executor=glob.executor, source=path.resolve())


def _validated_stages(stages: tuple[Stage, ...], until: str | None) -> set[str]:
    """The stages whose params :func:`load_config` validates: all, or for ``until`` those up to it, unless one
    of them uses the provenance (see there)."""
    names = [s.name for s in stages]
    if until is None or until not in names:
        return set(names)
    first = stages[: names.index(until) + 1]
    return set(names) if any("provenance" in s.uses for s in first) else {s.name for s in first}
