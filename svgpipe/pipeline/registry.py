"""The stage registry: stages are plain functions with declared inputs, outputs and params.

A stage is registered with :func:`stage`::

    @stage(
        name="steady",
        inputs={"timeseries": "ingest/timeseries.parquet", "cases": "ingest/cases.parquet"},
        outputs=("deltas.parquet", "steady.json"),
        params=SteadyParams,          # a pydantic model: the config section named like the stage
        uses=("reference",),          # global config sections the stage reads (hashed with params)
    )
    def steady(inputs: dict, params: SteadyParams, ctx: StageContext) -> dict:
        ...
        return {"deltas.parquet": df, "steady.json": {...}}

Inputs are named references ``"<stage>/<artifact>"`` to artifacts of earlier stages,
or ``"source:data"`` for the dataset folder given by the config's ``data:`` key (passed
as a :class:`pathlib.Path`). A reference ending in ``?`` is optional: in a pipeline without
that stage the input is ``None`` (e.g. ``export`` on a gust-only run has no LPV models).
Outputs are file names: ``*.parquet`` takes a
:class:`pandas.DataFrame`, ``*.json`` a JSON-able ``dict``, anything else ``bytes`` or
``str``. A name prefixed ``models:`` or ``report:`` is written under the run's
``models/`` or ``report/`` folder instead of ``artifacts/<stage>/``. A declared output ending in
``?`` is optional: the stage may leave it out of its result (it returns it under the name without
``?``), and a stale copy from an earlier run is then removed.

A built-in stage is also *declared* (:func:`declare`, in :mod:`svgpipe.stages`) so that its name, inputs,
outputs and ``uses`` are known before its module is imported; see :class:`Stage`.

The runner, not the stage, loads inputs, writes outputs atomically, hashes, caches,
times and logs. A stage never knows where files live; it talks to the run only through
its :class:`StageContext`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, TypeVar

from pydantic import BaseModel, ConfigDict

T = TypeVar("T")
R = TypeVar("R")


class Params(BaseModel):
    """Base of every stage's params model: unknown keys are errors, values are typed."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class StageContext(Protocol):
    """What a stage may ask of the run it is part of."""

    globals: dict[str, Any]
    """The global config sections named in the stage's ``uses`` (e.g. ``reference``, ``structure``,
    ``seed``), as dicts. Two more can be asked for: ``provenance`` (config hash, data hash, svgpipe
    version, this stage's input hashes) and ``manifest`` (the run manifest so far; not part of the
    cache key)."""

    def warn(self, message: str) -> None:
        """Print a warning and record it in the run manifest under this stage."""

    def note(self, key: str, value: Any) -> None:
        """Record a JSON-able fact in the manifest (e.g. the resampling method used)."""

    def progress(self, items: Iterable[T], total: int | None = None, label: str = "") -> Iterator[T]:
        """Iterate over ``items`` showing progress (a bar on a terminal, log lines otherwise)."""

    def map(self, func: Callable[[T], R], items: Sequence[T], label: str = "") -> list[R]:
        """Map a picklable top-level ``func`` over ``items`` through the configured executor.

        Results come back in the order of ``items`` whatever the executor.
        """


@dataclass(frozen=True)
class Stage:
    """A registered stage, or a declared one whose module is not imported yet.

    A built-in stage is *declared* first (:func:`declare`, by :mod:`svgpipe.stages`): its name, module, inputs,
    outputs and ``uses`` are known without importing its module, so that reading a config and a pipeline does not
    import every stage's libraries. Its ``func``, ``params`` and ``doc`` import the module (whose :func:`stage`
    decorator registers the implementation in the declaration's place) on first use.
    """

    name: str
    inputs: dict[str, str]
    outputs: tuple[str, ...]
    uses: tuple[str, ...] = ()
    module: str = ""
    implementation: Callable[..., dict[str, Any]] | None = field(default=None, repr=False, compare=False)
    """the stage function; None for a stage declared only"""
    params_model: type[Params] | None = field(default=None, compare=False)
    summary: str = ""
    warm: tuple[str, ...] = ()
    """modules the stage's work items import, which the executor's workers import as the stage starts
    (:meth:`~svgpipe.pipeline.executors.Executor.warm`); given by the declaration"""

    @property
    def loaded(self) -> bool:
        """Whether the stage's module is imported (its implementation registered)."""
        return self.implementation is not None or _registered(self.name, self.module) is not None

    def load(self) -> Stage:
        """The registered implementation of this stage, its module imported first if need be."""
        if self.implementation is not None:
            return self
        found = _registered(self.name, self.module)
        if found is None:
            importlib.import_module(self.module)
            found = _registered(self.name, self.module)
        if found is None:
            raise RuntimeError(f"module {self.module} does not register the declared stage '{self.name}'")
        return found

    @property
    def func(self) -> Callable[..., dict[str, Any]]:
        impl = self.load().implementation
        assert impl is not None
        return impl

    @property
    def params(self) -> type[Params]:
        model = self.load().params_model
        assert model is not None
        return model

    @property
    def doc(self) -> str:
        """The first line of the stage function's docstring."""
        return self.load().summary

    @property
    def output_names(self) -> tuple[str, ...]:
        """Every declared output, without the ``?`` of the optional ones."""
        return tuple(input_ref(o)[0] for o in self.outputs)

    @property
    def required_outputs(self) -> tuple[str, ...]:
        return tuple(o for o in self.outputs if not o.endswith("?"))


REGISTRY: dict[str, Stage] = {}


def input_ref(ref: str) -> tuple[str, bool]:
    """``(reference, optional)`` of a declared input or output (optional ones end in ``?``)."""
    return (ref[:-1], True) if ref.endswith("?") else (ref, False)


def _registered(name: str, module: str) -> Stage | None:
    """The implementation registered under ``name`` by ``module``, if that module is imported."""
    found = REGISTRY.get(name)
    return found if found is not None and found.implementation is not None and found.module == module else None


def declare(*, name: str, module: str, inputs: dict[str, str], outputs: Sequence[str],
            uses: Sequence[str] = (), warm: Sequence[str] = ()) -> None:
    """Declare the stage ``name``, implemented in ``module`` (not imported now; see :class:`Stage`). The
    module's :func:`stage` decorator must declare the same inputs, outputs and ``uses``."""
    if name not in REGISTRY:
        REGISTRY[name] = Stage(name=name, inputs=dict(inputs), outputs=tuple(outputs), uses=tuple(uses),
                               module=module, warm=tuple(warm))


def stage(
    *,
    name: str,
    inputs: dict[str, str],
    outputs: Sequence[str],
    params: type[Params],
    uses: Sequence[str] = (),
) -> Callable[[Callable[..., dict[str, Any]]], Callable[..., dict[str, Any]]]:
    """Register ``func`` as the stage ``name`` (see the module docstring)."""

    def register(func: Callable[..., dict[str, Any]]) -> Callable[..., dict[str, Any]]:
        doc = (func.__doc__ or "").strip().splitlines()
        made = Stage(
            name=name,
            inputs=dict(inputs),
            outputs=tuple(outputs),
            uses=tuple(uses),
            module=func.__module__,
            implementation=func,
            params_model=params,
            summary=doc[0] if doc else "",
        )
        declared = REGISTRY.get(name)
        if declared is not None and declared.implementation is None and declared.module == made.module:
            differs = [what for what in ("inputs", "outputs", "uses") if getattr(declared, what) != getattr(made, what)]
            if differs:  # a stage edited in its module but not in svgpipe.stages' declarations (a bug of ours)
                raise RuntimeError(f"stage '{name}': the {', '.join(differs)} of its @stage in {made.module} differ "
                                   "from its declaration in svgpipe.stages")
            made = replace(made, warm=declared.warm)
        REGISTRY[name] = made
        return func

    return register
