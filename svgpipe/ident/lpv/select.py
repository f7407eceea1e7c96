"""Sparse LPV selection: which scheduling signals enter, which matrix blocks depend on them, and how many hidden
states -- chosen by the data (the paper's future work: "LPV system in combination with STLSQ in SINDYc
fashion").

Model: x' = (A0 + sum_i p_i A_i) x + (B0 + sum_i p_i B_i) u, y = (C0 + sum_i p_i C_i) x + (D0 + sum_i p_i D_i) u
(+ a constant output offset c shared by all cases, ``SelectionOptions.offset``, not part of the model) over a
library of candidate signals p_i (``ident.lpv.library``); a support says which of the blocks A_i, B_i, C_i, D_i
are free (the rest zero), fitted by the output-error fit of ``ident.lpv.core``.

Search, for each input candidate u and each state count n (increasing; ``patience``: the search stops after a
state count whose best model does not improve the criterion on the smaller ones):

1. forward over signals (greedy, with a beam over the first signal): from the best LTI model (screened
   multi-starts; the candidate pole sets are computed once per n), the ``n_refit`` candidates with the best cost
   predicted by one Gauss-Newton step are each fitted with all four blocks free from screened multi-starts, and
   each starts a branch (the best one the main branch); every later step of a branch gives every free signal a
   short warm run from the branch's model and refines the ``n_refit`` best. Up to ``max_signals`` signals. (The
   best single signal need not be part of the best pair: ``search._Search.forward``.)
2. backward over blocks (sequential thresholding, STLSQ-like on block groups), from the model of every
   forward step: the group with the smallest importance (``ident.lpv.criteria.group_importance``: relative cost
   increase per parameter when it is set to zero and the rest re-optimised, to first order) is removed and the
   model refitted (warm), until every group reaches the largest threshold. Not with ``fixed_blocks``.

A threshold lambda picks the table's model for n: each forward step's backward path is cut at lambda (its
first model whose groups all have importance >= lambda), and lambda keeps forward step k of a branch only if the
signal it added survives that cut and the cut model lowers the cost of step k - 1's cut by at least lambda per
added parameter -- the analogue of STLSQ's threshold, for blocks and signals alike (costs relative to the cost
plus ``error_floor``); another branch's model replaces the main branch's when the larger of the two pays for its
extra parameters by the same rule. With N_eff samples lambda =
2 / N_eff is where the AIC would stop. The distinct models of the threshold x state-count table are scored
by the criteria of ``ident.lpv.criteria``: every one in-sample, the contenders (per input and state count the
best, and the ``n_contenders`` best overall) after polishing, and by leave-one-schedule-out cross-validation when
the criterion needs it; the minimum of the chosen criterion (default ``bic-eff``) is selected.

The search is a generator of progress events (one short text per fit: ``select_lpv_steps``), so a caller can
show progress inside it; ``select_lpv`` runs it to the end. ``select_lpv`` works on arrays;
``select_lpv_records`` builds them from measured SVG records.
"""

from __future__ import annotations

import uuid
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np

from svgpipe.ident.lpv.core import SupportFit, single_threaded_blas
from svgpipe.ident.lpv.criteria import CRITERIA, in_sample_companion
from svgpipe.ident.lpv.jobs import Batch, local_steps
from svgpipe.ident.lpv.library import (
    PAPER_REFERENCE,
    PAPER_SIGNAL,
    SvgRecord,
    available_signals,
    library_cases,
    shippable,
)
from svgpipe.ident.lpv.problem import LpvSupport
from svgpipe.ident.lpv.search import (
    ScoreMemo,
    Steps,
    _n_eff,
    _paths,
    _scored,
    _Search,
    _stalled,
    criteria_floor,
    fold_fits,
    loso_folds,
    run_steps,
)
from svgpipe.ident.lpv.sensitivity import ScheduledCase
from svgpipe.ident.lpv.table import DEFAULT_THRESHOLDS, LpvSelection, ScoredFit, SelectionOptions
from svgpipe.ident.numerical_warnings import collected_runtime_warnings
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, IndicialFunction
from svgpipe.physics.reference import Reference

__all__ = ["CRITERIA", "DEFAULT_THRESHOLDS", "LpvSelection", "Mapper", "ScoredFit", "SelectionOptions", "Steps",
           "criteria_floor", "fit_with_support", "fold_fits", "loso_folds", "run_steps", "select_lpv",
           "select_lpv_records", "select_lpv_records_steps", "select_lpv_steps", "serial_map", "CaseRecipe"]


T = TypeVar("T")
Mapper = Callable[[Callable[[Any], Any], list, str], list]
"""How the search maps its independent pieces of work: a picklable top-level function over a list of picklable
items, results in item order, with a label to show (``serial_map``, or the stage's executor through
``StageContext.map``)."""


def serial_map(func: Callable[[Any], Any], items: list, label: str = "") -> list:
    """The serial ``Mapper``: ``func`` over ``items`` in this process."""
    return [func(item) for item in items]


def collected_call(func: Callable[..., T], *args: Any) -> tuple[T, list[str]]:
    """``func(*args)`` with numpy's floating-point warnings collected (``collected_runtime_warnings``): (result,
    their messages), for a piece of work that may run in another process; ``reemit`` raises them again in the
    caller's process, where the stage collects them into its one warning."""
    with collected_runtime_warnings() as messages:
        result = func(*args)
    return result, messages


def reemit(messages: Sequence[str]) -> None:
    """The RuntimeWarnings of ``collected_call`` raised again here (the stage's capture names them)."""
    for text in messages:
        warnings.warn(text, RuntimeWarning, stacklevel=2)


@dataclass(frozen=True)
class CaseRecipe:
    """One input's fit cases as ``library_cases`` builds them from the records, for another process: the records
    travel ``shippable`` (their memory order kept), so that the cases built there are the ones built here, down to
    the layout numpy's reductions depend on."""

    records: tuple[SvgRecord, ...]
    signals: tuple[str, ...]
    input: str
    ref: Reference
    kuessner: IndicialFunction
    decimate: int
    key: str = field(default_factory=lambda: uuid.uuid4().hex, compare=False)
    """names these cases in the processes that build them (``_worker_search``)"""

    @classmethod
    def of(cls, records: Sequence[SvgRecord], signals: Sequence[str], input_name: str, *, ref: Reference,
           kuessner: IndicialFunction, decimate: int) -> CaseRecipe:
        return cls(tuple(shippable(records)), tuple(signals), input_name, ref, kuessner, decimate)

    def cases(self) -> list[ScheduledCase]:
        return library_cases(self.records, self.signals, self.input, ref=self.ref, kuessner=self.kuessner,
                             decimate=self.decimate)


def _cases(source: Sequence[ScheduledCase] | CaseRecipe) -> Sequence[ScheduledCase]:
    return source.cases() if isinstance(source, CaseRecipe) else source


def _merge_problems(into: dict[str, list[str]], more: dict[str, list[str]]) -> None:
    for label, texts in more.items():
        into[label] = sorted({*into.get(label, []), *texts})


def _path_steps(cases: Sequence[ScheduledCase], signals: Sequence[str], opts: SelectionOptions, n: int
                ) -> Steps[tuple[list[tuple[float, SupportFit, dict]], dict[str, list[str]], int]]:
    """One (input, state count) of the search in this process (``_paths``), one event per fit: the threshold
    models, the numerical problems met and the number of pieces of work."""
    with single_threaded_blas():
        search = _Search(cases, signals, opts)
        steps, fits = local_steps(_paths(search, n)), 0
        while True:
            try:
                yield next(steps)
                fits += 1
            except StopIteration as stop:
                return stop.value, search.problems, fits


_WORKER_SEARCHES: dict[tuple, _Search] = {}
"""The searches of the pieces of work this process ran, per (recipe, signals, options): the cases built once
(and the screened starts' pole sets once per state count, which depend on nothing else)."""


def _worker_search(source: Sequence[ScheduledCase] | CaseRecipe, signals: Sequence[str], opts: SelectionOptions
                   ) -> _Search:
    if not isinstance(source, CaseRecipe):
        return _Search(source, signals, opts)
    key = (source.key, tuple(signals), opts)
    if key not in _WORKER_SEARCHES:
        while len(_WORKER_SEARCHES) >= 4:
            _WORKER_SEARCHES.pop(next(iter(_WORKER_SEARCHES)))
        _WORKER_SEARCHES[key] = _Search(source.cases(), signals, opts)
    return _WORKER_SEARCHES[key]


def _job_task(item: tuple) -> tuple[tuple[Any, dict[str, list[str]]], list[str]]:
    """One piece of work of an (input, state count) of the search (``search.Job``: a fit, a predicted cost, a
    backward path), in whichever process the mapper runs it, on the cases its recipe builds there: its result and
    the numerical problems met (and the other numpy warnings: ``collected_call``). A piece's result depends on the
    piece alone (the pole sets of the screened starts on the cases and the state count), so the search's result
    is the serial one, bit for bit."""
    return collected_call(_job_work, *item)


def _job_work(cases: Sequence[ScheduledCase] | CaseRecipe, signals: Sequence[str], opts: SelectionOptions, job: Any
              ) -> tuple[Any, dict[str, list[str]]]:
    with single_threaded_blas():
        search = _worker_search(cases, signals, opts)
        search.problems = {}
        return search.run(job), search.problems


class _InFlight:
    """The (input, state count) searches under way in this process (``_paths`` generators): their next batches
    of work go to the mapper together, each gets its results back."""

    def __init__(self, tasks: dict[str, tuple], cases_by_input: dict[str, Sequence[ScheduledCase]],
                 signals: Sequence[str], opts: SelectionOptions) -> None:
        self.tasks, self.cases_by_input, self.signals, self.opts = tasks, cases_by_input, signals, opts
        self.active: dict[tuple[str, int], tuple[Any, Batch, _Search, list[int]]] = {}
        self.started: list[tuple[str, int]] = []  # since the last round: its label names them

    def start(self, key: tuple[str, int]) -> None:
        search = _Search(self.cases_by_input[key[0]], self.signals, self.opts)  # its pieces run by the mapper
        steps = _paths(search, key[1])
        self.active[key] = (steps, self._next(steps, None), search, [0])
        self.started.append(key)

    @staticmethod
    def _next(steps: Any, reply: Any) -> Batch:
        return steps.send(reply)  # (every event of ``_paths`` is a batch)

    def round(self, mapper: Mapper) -> list[tuple[tuple[str, int], tuple]]:
        """Every search's next batch through ``mapper`` at once; returns the searches that ended, with
        (threshold models, numerical problems, pieces of work)."""
        keys = list(self.active)
        items = [(*self.tasks[key[0]], job) for key in keys for job in self.active[key][1].jobs]
        label = "LPV search: " + ", ".join(f"u = {u}, {n} states" for u, n in self.started) if self.started else ""
        self.started = []  # (a round without a new search shows no line of its own)
        results = iter(mapper(_job_task, items, label))
        done = []
        for key in keys:
            steps, batch, search, count = self.active[key]
            reply = []
            for _ in batch.jobs:
                (result, found_problems), messages = next(results)
                reemit(messages)
                _merge_problems(search.problems, found_problems)
                reply.append(result)
            count[0] += len(reply)
            try:
                self.active[key] = (steps, self._next(steps, reply), search, count)
            except StopIteration as stop:
                del self.active[key]
                done.append((key, (stop.value, search.problems, count[0])))
        return done


def _contender_task(item: tuple) -> tuple[tuple[SupportFit, np.ndarray, dict[str, list[str]]], list[str]]:
    """One contender polished to ``score_tol`` (and its leave-one-schedule-out errors when the criterion is
    cross-validated), with the numerical problems met (and the other numpy warnings: ``collected_call``)."""
    return collected_call(_contender_work, *item)


def _contender_work(cases: Sequence[ScheduledCase] | CaseRecipe, signals: Sequence[str], opts: SelectionOptions,
                    fit: SupportFit) -> tuple[SupportFit, np.ndarray, dict[str, list[str]]]:
    with single_threaded_blas():
        search = _Search(_cases(cases), signals, opts)
        polished = search.polish(fit)
        cv = run_steps(search.cross_validate(polished)) if opts.cross_validated else np.array([])
        return polished, cv, search.problems


class _Replay:
    """The serial search's order over (input, state count) -- every state count of the first input until it
    stalls (``_stalled``), then the next input -- replayed on the paths computed so far: ``advance`` goes as far
    as the computed paths allow and returns the (input, state count) it needs next (None when the search is
    over). The found models, the table and the searched state counts are built exactly as the serial loop
    builds them, whatever order the paths were computed in."""

    def __init__(self, cases_by_input: dict[str, Sequence[ScheduledCase]], signals: Sequence[str],
                 opts: SelectionOptions) -> None:
        self.cases_by_input, self.signals, self.opts = cases_by_input, signals, opts
        self.names = list(cases_by_input)
        self.i = self.j = 0
        self.found: list[tuple[str, SupportFit, dict]] = []
        self.table: list[dict] = []
        self.searched_states: set[int] = set()
        self.searched: list[int] = []
        self.stopped: set[str] = set()
        self.memo = ScoreMemo()  # the found models' simulations, shared by every early stop and the final scores

    def _finish(self) -> None:
        self.stopped.add(self.names[self.i])
        self.searched_states.update(self.searched)
        self.searched, self.i, self.j = [], self.i + 1, 0

    def advance(self, paths: dict[tuple[str, int], list]) -> tuple[str, int] | None:
        while self.i < len(self.names):
            name = self.names[self.i]
            if self.j >= len(self.opts.states):
                self._finish()
                continue
            n = self.opts.states[self.j]
            if (name, n) not in paths:
                return name, n
            index: dict[int, int] = {}
            for lam, fit, importance in paths[(name, n)]:
                if id(fit) not in index:
                    index[id(fit)] = len(self.found)
                    self.found.append((name, fit, importance))
                self.table.append({"candidate": index[id(fit)], "threshold": lam})
            self.searched.append(n)
            self.j += 1
            if _stalled(self.found, name, self.searched, self.cases_by_input, self.opts, self.signals, self.memo):
                self._finish()
        return None

    def batch(self, need: tuple[str, int], paths: dict[tuple[str, int], list], width: int) -> list[tuple[str, int]]:
        """``need`` and, up to ``width`` items, work the search will probably need too: the next state count of
        every later input, then the next ones of ``need``'s input (wasted only if an input stalls before)."""
        out = [need]
        later = [u for u in self.names[self.names.index(need[0]) + 1:] if u not in self.stopped]
        for u in later:
            nxt = next(((u, n) for n in self.opts.states if (u, n) not in paths and (u, n) not in out), None)
            if nxt is not None and len(out) < width:
                out.append(nxt)
        for n in self.opts.states[self.opts.states.index(need[1]) + 1:]:
            if len(out) >= width:
                break
            if (need[0], n) not in paths:
                out.append((need[0], n))
        return out


def select_lpv_steps(cases_by_input: dict[str, Sequence[ScheduledCase]], signals: Sequence[str],
                     options: SelectionOptions | None = None, *, mapper: Mapper = serial_map, width: int = 1,
                     recipes: dict[str, CaseRecipe] | None = None) -> Steps[LpvSelection]:
    """``select_lpv`` as a generator of progress events (one per piece of work; ``run_steps`` runs it).

    With ``width`` > 1 up to ``width`` (the executor's workers) (input, state count) searches are under way at
    once: the one the search needs and the ones it will probably need (``_Replay.batch``; a state count the early
    stop ends up skipping may be computed for nothing), each started as soon as one ends. Their pieces of work --
    the fits, predicted costs and backward paths of ``_paths``, the beam's branches in lock step -- go through
    ``mapper`` together, one round after another (``_InFlight``: a piece needs the results of the round before),
    so that the last state count of an input (u = theta_SVG with 4 states on the demo, a chain of fits) keeps both
    workers busy; then the contenders' polish, one piece each. The result does not depend
    on ``mapper`` or ``width``, when the pieces get the cases as ``recipes`` (per input, how they were built
    from records: ``CaseRecipe``); arrays sent as they are lose their memory layout in another process, and the
    fits there may differ from the serial ones in the last bits."""
    opts = options or SelectionOptions()
    source = {**cases_by_input, **(recipes or {})} if width > 1 else cases_by_input
    tasks = {name: (source[name], tuple(signals), opts) for name in cases_by_input}
    problems: dict[str, dict[str, list[str]]] = {name: {} for name in cases_by_input}
    paths: dict[tuple[str, int], list] = {}
    replay = _Replay(cases_by_input, signals, opts)
    flight = _InFlight(tasks, cases_by_input, signals, opts)
    with single_threaded_blas():  # as the workers: the replay's N_eff simulations are those of the serial search
        while True:
            need = replay.advance(paths)
            if width <= 1 and need is not None:  # in this process, one event per fit
                paths[need], found_problems, _ = yield from _path_steps(cases_by_input[need[0]], signals, opts,
                                                                        need[1])
                _merge_problems(problems[need[0]], found_problems)
                continue
            if need is not None:  # up to ``width`` searches under way: the one needed, then the likely ones
                busy = {**paths, **dict.fromkeys(flight.active)}
                for key in replay.batch(need, busy, width):
                    if len(flight.active) < width and key not in busy:
                        flight.start(key)
            if not flight.active:
                break
            for (u, n), (result, found_problems, fits) in flight.round(mapper):
                paths[(u, n)] = result
                _merge_problems(problems[u], found_problems)
                yield f"u = {u}, {n} states: {fits} fits"
        found, table, searched_states = replay.found, replay.table, replay.searched_states
        searches = {name: _Search(cases, signals, opts) for name, cases in cases_by_input.items()}
        n_eff = _n_eff(found, cases_by_input, replay.memo)
        rank = in_sample_companion(opts.criterion)
        provisional = [_scored(nm, f, imp, cases_by_input[nm], np.array([]), n_eff,
                               criteria_floor(f, signals, opts), replay.memo).scores[rank] for nm, f, imp in found]
        contenders = set(sorted(range(len(found)), key=lambda k: (provisional[k], k))[: opts.n_contenders])
        for name in searches:
            for n in sorted({f.n_states for nm, f, _ in found if nm == name}):
                group = [k for k, (nm, f, _) in enumerate(found) if nm == name and f.n_states == n]
                contenders.add(min(group, key=lambda k: (provisional[k], k)))
        order = sorted(contenders)
        polished = {}
        if order:
            results = mapper(_contender_task, [(*tasks[found[k][0]], found[k][1]) for k in order],
                             "LPV search: polish contenders")
            for k, ((fit, cv, found_problems), messages) in zip(order, results, strict=True):
                reemit(messages)
                polished[k] = (fit, cv)
                _merge_problems(problems[found[k][0]], found_problems)
                yield f"{fit.n_states} states: polish contender {fit.support.label(signals)}"
        final = []
        for k, (name, fit, importance) in enumerate(found):
            fit, cv = polished.get(k, (fit, np.array([])))
            with searches[name].watch(fit.n_states, fit.support):
                final.append(_scored(name, fit, importance, cases_by_input[name], cv, n_eff,
                                     criteria_floor(fit, signals, opts), replay.memo))
            _merge_problems(problems[name], searches[name].problems)
    chosen = min(final, key=lambda s: (s.scores[opts.criterion], s.n_params, s.n_states))
    texts = tuple(f"u = {name}, {label}: {'; '.join(t)}" for name in cases_by_input
                  for label, t in sorted(problems[name].items()))
    return LpvSelection(tuple(signals), tuple(cases_by_input), opts, n_eff, tuple(final), tuple(table), chosen,
                        tuple(sorted(searched_states)), texts)


def select_lpv(cases_by_input: dict[str, Sequence[ScheduledCase]], signals: Sequence[str],
               options: SelectionOptions | None = None) -> LpvSelection:
    """Select scheduling signals, blocks and state count (module docstring).

    cases_by_input: for each input candidate u (name), the cases (t, P (n_t, n_signals), u (n_t,), y (n_t, n_y))
    with the same ``signals`` columns in P (``ident.lpv.library.library_cases``), every case from rest; at least two
    cases for the cross-validated criteria.

    Scoring: every distinct model of the table gets the in-sample criteria from its search fit; the
    contenders -- per input and state count the best by the criterion's in-sample companion, and the
    ``n_contenders`` best overall -- are polished to ``score_tol`` (and cross-validated, leave one schedule out,
    for "cv" and "eq11-cv"); the others keep cv_error = NaN (their cross-validated criteria are inf). N_eff is
    taken from the residuals of the lowest-error model. Deterministic.
    """
    return run_steps(select_lpv_steps(cases_by_input, signals, options))


def fit_with_support(cases: Sequence[ScheduledCase], signals: Sequence[str], n_states: int, blocks: Sequence[str],
                     options: SelectionOptions | None = None, max_nfev: int = 400) -> SupportFit:
    """One fit of a given support (``blocks``, one entry per signal) and state count with the search's settings
    (screened multi-starts, the stability penalty on the same scheduling points, the constant output offset),
    converged to ``score_tol`` within ``max_nfev`` residual evaluations: a structure selected on other data refitted
    to these cases."""
    opts = options or SelectionOptions()
    with single_threaded_blas():
        return _Search(cases, signals, opts).fit(n_states, LpvSupport(tuple(blocks)), max_nfev=max_nfev,
                                                  tol=opts.score_tol)


def select_lpv_records_steps(records: Sequence[SvgRecord], *, signals: Sequence[str] | None = None,
                             inputs: Sequence[str] = (PAPER_SIGNAL,), options: SelectionOptions | None = None,
                             decimate: int = 1, ref: Reference = PAPER_REFERENCE,
                             kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS, mapper: Mapper = serial_map,
                             width: int = 1) -> Steps[LpvSelection]:
    """``select_lpv_records`` as a generator of progress events (``run_steps`` runs it); ``mapper`` and ``width``
    as for ``select_lpv_steps``."""
    names = tuple(signals) if signals is not None else available_signals(records)
    by_input = {u: library_cases(records, names, u, ref=ref, kuessner=kuessner, decimate=decimate)
                for u in inputs}
    recipes = {u: CaseRecipe.of(records, names, u, ref=ref, kuessner=kuessner, decimate=decimate)
               for u in inputs} if width > 1 else None
    return (yield from select_lpv_steps(by_input, names, options, mapper=mapper, width=width, recipes=recipes))


def select_lpv_records(records: Sequence[SvgRecord], *, signals: Sequence[str] | None = None,
                       inputs: Sequence[str] = (PAPER_SIGNAL,), options: SelectionOptions | None = None,
                       decimate: int = 1, ref: Reference = PAPER_REFERENCE,
                       kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS) -> LpvSelection:
    """``select_lpv`` on measured SVG records (``ident.lpv.library.SvgRecord``: residual loads, theta_SVG and, when
    measured, heave and pitch): the candidate signals default to every one the records provide
    (``available_signals``), the input to the paper's u = z_K(theta_SVG); every ``decimate``-th sample is
    fitted (the signals are computed on the full grid first)."""
    return run_steps(select_lpv_records_steps(records, signals=signals, inputs=inputs, options=options,
                                              decimate=decimate, ref=ref, kuessner=kuessner))
