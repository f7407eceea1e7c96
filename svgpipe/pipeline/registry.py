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

The runner, not the stage, loads inputs, writes outputs atomically, hashes, caches,
times and logs. A stage never knows where files live; it talks to the run only through
its :class:`StageContext`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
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
    """A registered stage."""

    name: str
    func: Callable[..., dict[str, Any]]
    inputs: dict[str, str]
    outputs: tuple[str, ...]
    params: type[Params]
    uses: tuple[str, ...] = ()
    doc: str = ""
    module: str = field(default="")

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
        REGISTRY[name] = Stage(
            name=name,
            func=func,
            inputs=dict(inputs),
            outputs=tuple(outputs),
            params=params,
            uses=tuple(uses),
            doc=doc[0] if doc else "",
            module=func.__module__,
        )
        return func

    return register
