"""The pieces of work of the sparse LPV search (``ident.lpv.search``): a search generator yields a ``Batch`` of
independent pieces (``Job``) and is sent their results; ``run_steps`` and ``local_steps`` run them in this process,
``ident.lpv.select`` sends those of every (input, state count) under way to the executor together."""

from __future__ import annotations

from collections.abc import Generator, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from svgpipe.ident.lpv.core import SupportFit
from svgpipe.ident.lpv.problem import LpvSupport

T = TypeVar("T")
Steps = Generator[Any, Any, T]
"""A computation that yields a short text after each fit, or a ``Batch`` of independent pieces of work that it is
sent the results of, and returns its result (``run_steps`` runs it in this process)."""


@dataclass(frozen=True)
class FitJob:
    """One fit of the search (``_Search.fit``): ``n`` states, the free blocks of ``support``, warm from ``warm``."""

    n: int
    support: LpvSupport
    warm: SupportFit | None = None
    max_nfev: int | None = None
    tol: float | None = None

    def describe(self, names: Sequence[str]) -> str:
        return f"{self.n} states: {'polish' if self.tol else 'fit'} {self.support.label(names)}"


@dataclass(frozen=True)
class PredictJob:
    """The forward step's predicted cost of adding signal ``i`` to ``current`` (``_Search.predicted_cost``)."""

    current: SupportFit
    i: int

    def describe(self, names: Sequence[str]) -> str:
        return f"{self.current.n_states} states: predicted cost of + {names[self.i]}"


@dataclass(frozen=True)
class BackwardJob:
    """The backward path from ``start`` (``_Search.backward``), its fits in order."""

    start: SupportFit

    def describe(self, names: Sequence[str]) -> str:
        return f"{self.start.n_states} states: backward from {self.start.support.label(names)}"


@dataclass(frozen=True)
class ImportanceJob:
    """``group_importance`` of ``fit`` (the ``fixed_blocks`` search's one model)."""

    fit: SupportFit

    def describe(self, names: Sequence[str]) -> str:
        return f"{self.fit.n_states} states: importance of {self.fit.support.label(names)}"


Job = FitJob | PredictJob | BackwardJob | ImportanceJob


@dataclass(frozen=True)
class Batch:
    """Independent pieces of work a search generator needs next (it is sent their results, in order): run here by
    ``search.run`` (``run_steps``, ``local_steps``), or in any process that rebuilds ``search``'s cases
    (``ident.lpv.select``: the pieces of every (input, state count) in flight go to the executor together). Each
    piece's result depends on the piece alone, so the search's result does not depend on where they ran."""

    search: Any  # the search's ``_Search`` (``run(job)``, ``names``); not imported: it imports this module
    jobs: tuple[Job, ...]


def local_steps(steps: Steps[T]) -> Steps[T]:
    """``steps`` with its batches run in this process one piece at a time, one text per piece."""
    reply = None
    while True:
        try:
            event = steps.send(reply)
        except StopIteration as stop:
            return stop.value
        if isinstance(event, Batch):
            reply = []
            for job in event.jobs:
                reply.append(event.search.run(job))
                yield job.describe(event.search.names)
        else:
            reply = None
            yield event


def run_steps(steps: Steps[T]) -> T:
    """Run a generator of progress events (and batches, in this process) to its end and return its result."""
    local = local_steps(steps)
    while True:
        try:
            next(local)
        except StopIteration as stop:
            return stop.value
