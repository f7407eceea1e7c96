"""One input's part of the sparse LPV search (``ident.lpv.select`` module docstring): the fits of one state count
(``_Search``, the forward/backward paths of ``_paths``), the early stop over state counts (``_stalled``), the
error floors and scores of the criteria. ``ident.lpv.select`` orders these pieces over inputs and state counts.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from svgpipe.ident.lpv.core import SupportFit, fit_support, single_threaded_blas, transfer_theta
from svgpipe.ident.lpv.criteria import (
    CRITERIA,
    RATE_SIGNALS,
    case_errors,
    criterion,
    effective_sample_count,
    errors_of_outputs,
    group_importance,
    in_sample_companion,
    model_outputs,
    residuals_of_outputs,
)
from svgpipe.ident.lpv.jobs import (
    BackwardJob,
    Batch,
    FitJob,
    ImportanceJob,
    Job,
    PredictJob,
    Steps,
    run_steps,
)
from svgpipe.ident.lpv.problem import LpvSupport, OutputErrorProblem
from svgpipe.ident.lpv.sensitivity import ScheduledCase
from svgpipe.ident.lpv.starts import candidate_poles
from svgpipe.ident.lpv.table import LpvSelection, ScoredFit, SelectionOptions
from svgpipe.ident.numerical_warnings import collected_runtime_warnings


@dataclass(eq=False)
class _Branch:
    """One branch of the forward search (``_Search.forward``): its rank (0: the main branch), its sequence of
    (fit, gain), its current model, the next model it may take and the free signals it screens."""

    rank: int
    sequence: list[tuple[SupportFit, float]]
    current: SupportFit
    best: SupportFit
    alive: bool = True
    free: list[int] | None = None
    screen: SupportFit | None = None


class _Search:
    """Fits of one input's cases, with the fit settings shared by all of them."""

    def __init__(self, cases: Sequence[ScheduledCase], signals: Sequence[str], opts: SelectionOptions) -> None:
        self.cases, self.names, self.n_signals, self.opts = list(cases), tuple(signals), len(signals), opts
        n_signals = self.n_signals
        P = np.concatenate([np.asarray(c[1], float).reshape(len(c[0]), -1) for c in cases])
        step = max(1, len(P) // 64)
        extremes = [P[np.argmin(P[:, i])] for i in range(n_signals)] + [P[np.argmax(P[:, i])] for i in range(n_signals)]
        self.p_points = np.vstack([P[::step], *extremes]) if n_signals else np.zeros((1, 0))
        self.margin = 0.5 / max(float(np.ptp(np.asarray(c[0], float))) for c in cases)
        self._poles: dict[int, list[np.ndarray]] = {}
        self.problems: dict[str, list[str]] = {}

    def fit(self, n: int, support: LpvSupport, warm: SupportFit | None = None,
            cases: Sequence[ScheduledCase] | None = None, max_nfev: int | None = None,
            tol: float | None = None) -> SupportFit:
        with self.watch(n, support):
            if warm is None and n not in self._poles:  # the screened starts' pole sets depend on the cases and n
                self._poles[n] = candidate_poles(self.cases, n, {})
            return fit_support(cases or self.cases, n, support, p_points=self.p_points,
                               stability_margin=self.margin, stability_weight=self.opts.stability_weight, warm=warm,
                               max_nfev=max_nfev or self.opts.max_nfev, tol=tol or self.opts.search_tol,
                               offset=self.opts.offset, start_poles=None if warm is not None else self._poles[n])

    @contextlib.contextmanager
    def watch(self, n: int, support: LpvSupport) -> Iterator[None]:
        """numpy's floating-point warnings of one candidate's fit or simulation recorded in ``problems`` (one text
        per candidate, naming it) instead of printed: a diverging trial has an infinite cost and loses."""
        with collected_runtime_warnings() as messages:
            yield
        texts = sorted(set(messages))
        if texts:
            label = f"{n} states, {support.label(self.names)}"
            self.problems[label] = sorted({*self.problems.get(label, []), *texts})

    def floor(self, fit: SupportFit) -> float:
        """The error floor of a fit (``criteria_floor``): ``rate_floor`` once it uses a rate signal."""
        return criteria_floor(fit, self.names, self.opts)

    def predicted_cost(self, current: SupportFit, i: int) -> float:
        """Cost after one Gauss-Newton step from ``current`` with all blocks of signal i free (new blocks 0):
        the ranking of the forward step (only the ``n_refit`` best are fitted)."""
        support = current.support.with_block(i, "ABCD") if current.support.blocks[i] == "" else current.support
        prob = OutputErrorProblem(self.cases, current.problem.param, support, self.p_points, self.margin,
                                  self.opts.stability_weight, self.opts.offset)
        theta = transfer_theta(current, prob)
        r, J = prob.residuals(theta), prob.jacobian(theta)
        step = np.linalg.lstsq(J, r, rcond=None)[0]
        return float(np.sum((r - J @ step) ** 2))

    def polish_job(self, fit: SupportFit) -> FitJob:
        """The fit continued to ``score_tol`` (at most ``polish_nfev`` evaluations), as a piece of work."""
        return FitJob(fit.n_states, fit.support, warm=fit, tol=self.opts.score_tol, max_nfev=self.opts.polish_nfev)

    def polish(self, fit: SupportFit) -> SupportFit:
        """The fit continued to ``score_tol`` (at most ``polish_nfev`` evaluations)."""
        return self.run(self.polish_job(fit))

    def run(self, job: Job) -> Any:
        """One piece of work of the search, here."""
        if isinstance(job, FitJob):
            return self.fit(job.n, job.support, warm=job.warm, max_nfev=job.max_nfev, tol=job.tol)
        if isinstance(job, PredictJob):
            return self.predicted_cost(job.current, job.i)
        if isinstance(job, BackwardJob):
            return run_steps(self.backward(job.start))
        return group_importance(job.fit, self.opts.error_floor)

    def forward(self, n: int) -> Steps[list[list[tuple[SupportFit, float]]]]:
        """The greedy forward sequences from the best LTI model, one per branch of the first step: (fit, gain) per
        step, gain = relative cost decrease per added parameter of that step (inf for the LTI start). A branch
        stops at ``max_signals`` signals or when a step gains less than the smallest threshold (not with
        ``fixed_blocks``).

        First step (the big change from LTI): the ``n_refit`` signals with the best predicted cost
        (``predicted_cost``) get screened multi-start fits, as fit_lpv; the best one starts the main branch
        (first in the list), each other one that gains enough its own branch (a beam of ``n_refit`` over the
        first signal). Later steps: every free signal gets a warm start of ``screen_nfev`` evaluations from the
        branch's current model (aliases of a coupled effect, e.g. heave against the angle's square, are too
        close for a one-step prediction), the ``n_refit`` best are refined. The kept model of every step is
        converged to ``score_tol``, so that gains compare. A branch's step that reaches a set of signals an
        earlier branch has is not taken (the same model, fitted from another start).

        Why a beam: the best single signal need not be part of the best pair. Issue 27's truth (e), p =
        (z_K(theta_SVG), |theta_SVG'|) with the rate in D only, 2 states: alone, the unfiltered angle theta_SVG
        (which leads z_K and so imitates part of the rate's pulse at fast steps) fits better than z_K (cost 3.7e-4
        against 7.0e-4), and the greedy step from theta_SVG then adds the pitch; z_K with the rate, which fits the
        noise-free data to its floor, was never tried.

        The branches advance in lock step (their fits of one step are one ``Batch``): the k-th model of every
        branch has k signals, so a branch's step can only reach a set of signals of an earlier branch's step of
        the same k, which is known by then -- the fits and branches of the one-branch-after-the-other order, in
        fewer rounds."""
        (lti,) = yield Batch(self, (FitJob(n, LpvSupport(("",) * self.n_signals)),))
        first = [i for i in range(self.n_signals) if lti.support.blocks[i] == ""]
        if self.opts.max_signals < 1 or not first:
            return [[(lti, float("inf"))]]
        predicted = yield Batch(self, tuple(PredictJob(lti, i) for i in first))
        ranked = sorted(first, key=lambda i: (predicted[first.index(i)], i))[: self.opts.n_refit]
        trials = yield Batch(self, tuple(FitJob(n, lti.support.with_block(i, "ABCD")) for i in ranked))
        order = sorted(range(len(trials)), key=lambda k: (trials[k].cost, k))
        if self.opts.fixed_blocks:
            order = order[:1]
        polished = yield Batch(self, tuple(self.polish_job(trials[k]) for k in order))
        branches = [_Branch(rank, [(lti, float("inf"))], lti, best) for rank, best in enumerate(polished)]
        reached: set[tuple[int, ...]] = set()
        while True:
            live = [b for b in branches if b.alive and self._step(b, reached)]
            if not live:
                break
            screens = yield Batch(self, tuple(FitJob(n, b.current.support.with_block(i, "ABCD"), warm=b.current,
                                                     max_nfev=self.opts.screen_nfev) for b in live for i in b.free))
            k = 0
            for b in live:
                group = sorted(screens[k: k + len(b.free)], key=lambda f: f.cost)[: self.opts.n_refit]
                b.screen, k = min(group, key=lambda f: f.cost), k + len(b.free)
            polished = yield Batch(self, tuple(self.polish_job(b.screen) for b in live))
            for b, best in zip(live, polished, strict=True):
                b.best = best
        return [b.sequence for b in branches if len(b.sequence) > 1 or not b.rank]

    def _step(self, b: _Branch, reached: set[tuple[int, ...]]) -> bool:
        """Branch ``b`` takes its next model ``b.best`` when it gains enough and (not the main branch) reaches no set
        of signals an earlier branch has; True when it goes on to screen the free signals (``b.free``)."""
        gain = self._gain(b.current, b.best)
        used = b.best.support.used()
        if (gain < min(self.opts.thresholds) and not self.opts.fixed_blocks) or (b.rank and used in reached):
            b.alive = False
            return False
        reached.add(used)
        b.current = b.best
        b.sequence.append((b.current, gain))
        b.free = [i for i in range(self.n_signals) if b.current.support.blocks[i] == ""]
        if len(b.current.support.used()) >= self.opts.max_signals or not b.free:
            b.alive = False
        return b.alive

    def _gain(self, current: SupportFit, best: SupportFit) -> float:
        """Relative cost decrease per added parameter from ``current`` to ``best`` (its error floor added)."""
        added = best.support.n_params(best.n_states) - current.support.n_params(current.n_states)
        return (current.cost - best.cost) / (max(best.cost + self.floor(best), 1e-300) * added)

    def backward(self, start: SupportFit) -> Steps[list[tuple[SupportFit, dict[tuple[int, str], float]]]]:
        """The backward path from ``start``: (fit, importance of its groups) per step, removing the least
        important group and refitting until every group's importance reaches the largest threshold."""
        path, current = [], start
        while True:
            importance = group_importance(current, self.opts.error_floor)
            path.append((current, importance))
            if min(importance.values(), default=np.inf) >= max(self.opts.thresholds):
                return path
            i, block = min(importance, key=lambda g: (importance[g], g))
            current = self.fit(start.n_states, current.support.without(i, block), warm=current)
            yield f"{start.n_states} states: - {self.names[i]}:{block}"

    def fold_fit(self, fit: SupportFit, train: Sequence[int]) -> SupportFit:
        """The fit's support refitted (warm, ``cv_nfev`` evaluations) to the cases ``train`` only."""
        return self.fit(fit.n_states, fit.support, warm=fit, cases=[self.cases[j] for j in train],
                        max_nfev=self.opts.cv_nfev, tol=self.opts.score_tol)

    def cross_validate(self, fit: SupportFit) -> Steps[np.ndarray]:
        """Leave-one-schedule-out errors (n_cases,): each case simulated by the fit to the other cases."""
        out = []
        for k, (train, _) in enumerate(loso_folds(len(self.cases))):
            fold = self.fold_fit(fit, train)
            with self.watch(fit.n_states, fit.support):
                out.append(float(np.mean(case_errors(fold.model, [self.cases[k]], fold.offset))))
            yield f"{fit.n_states} states: cross-validation {k + 1}/{len(self.cases)}"
        return np.array(out)


def loso_folds(n_cases: int) -> list[tuple[tuple[int, ...], int]]:
    """Leave-one-schedule-out folds of ``n_cases`` training cases: (training indices, the held-out index) per
    case in order; none with fewer than two cases (nothing to train a fold on)."""
    if n_cases < 2:
        return []
    return [(tuple(j for j in range(n_cases) if j != k), k) for k in range(n_cases)]


def fold_fits(sel: LpvSelection, cases_by_input: dict[str, Sequence[ScheduledCase]], k: int
              ) -> list[tuple[SupportFit, int]]:
    """Candidate ``k`` of the selection refitted on each leave-one-schedule-out fold (``loso_folds`` of its
    input's cases): (fold fit, held-out case index) per fold, warm from the candidate, ``cv_nfev`` evaluations."""
    cand = sel.candidates[k]
    cases = cases_by_input[cand.input]
    with single_threaded_blas():
        search = _Search(cases, sel.signals, sel.options)
        return [(search.fold_fit(cand.fit, train), held) for train, held in loso_folds(len(cases))]


def _step_pays(before: SupportFit, after: SupportFit, lam: float, floor: float) -> bool:
    """True when ``after`` lowers the cost of ``before`` by at least lambda per added parameter, relative to its
    cost plus the error floor (or by anything with no more parameters)."""
    added = after.support.n_params(after.n_states) - before.support.n_params(before.n_states)
    if added <= 0:
        return after.cost < before.cost
    return (before.cost - after.cost) / (max(after.cost + floor, 1e-300) * added) >= lam


def _paths(search: _Search, n: int) -> Steps[list[tuple[float, SupportFit, dict]]]:
    """For each threshold lambda the model of the table. The backward path of every forward endpoint k (the
    model after k greedy steps of a branch, ``_Search.forward``) is cut at lambda (its first model whose groups
    all have importance >= lambda); in each branch lambda takes the largest k for which every step j <= k still
    pays on the cut models: the signal added in step j survives the cut of path j, and that cut lowers the cost
    of the cut of path j - 1 by at least lambda per added parameter. Between branches (the main one first) a
    branch's model replaces the one kept when the larger of the two pays for its extra parameters at lambda
    (``_step_pays``; with as many parameters, the lower cost). Returns (lambda, fit, importance) per threshold;
    each backward path is computed once. With ``fixed_blocks`` every threshold takes the last forward model."""
    branches = yield from search.forward(n)
    if search.opts.fixed_blocks:
        last = branches[0][-1][0]
        (importance,) = yield Batch(search, (ImportanceJob(last),))
        return [(lam, last, importance) for lam in search.opts.thresholds]
    starts = list({id(fit): fit for sequence in branches for fit, _ in sequence}.values())
    paths = yield Batch(search, tuple(BackwardJob(fit) for fit in starts))  # independent of each other
    backward: dict[int, list] = {}
    for fit, path in zip(starts, paths, strict=True):
        backward[id(fit)] = [(fit, path[0][1]), *path[1:]]  # the start itself (it may have come from elsewhere)
    out = []
    for lam in search.opts.thresholds:
        kept: tuple[SupportFit, dict] | None = None
        for sequence in branches:
            cut = _branch_cut(search, sequence, [backward[id(f)] for f, _ in sequence], lam)
            if kept is None or _replaces(search, kept[0], cut[0], lam):
                kept = cut
        assert kept is not None
        out.append((lam, *kept))
    return out


def _branch_cut(search: _Search, sequence: list[tuple[SupportFit, float]], backward: list[list], lam: float
                ) -> tuple[SupportFit, dict]:
    """One branch's model at threshold ``lam`` (``_paths``)."""
    cuts = [next((f, imp) for f, imp in path if min(imp.values(), default=np.inf) >= lam) for path in backward]
    k = 0
    while k + 1 < len(sequence):
        added = set(sequence[k + 1][0].support.used()) - set(sequence[k][0].support.used())
        if not (all(cuts[k + 1][0].support.blocks[i] for i in added)
                and _step_pays(cuts[k][0], cuts[k + 1][0], lam, search.floor(cuts[k + 1][0]))):
            break
        k += 1
    return cuts[k]


def _replaces(search: _Search, kept: SupportFit, other: SupportFit, lam: float) -> bool:
    """True when another branch's model ``other`` is kept instead of ``kept`` at threshold ``lam``: with more
    parameters, when they pay (``_step_pays``); with fewer, when ``kept``'s extra ones do not; with as many, when
    its cost is lower."""
    if other is kept:
        return False
    d_kept, d_other = (f.support.n_params(f.n_states) for f in (kept, other))
    if d_other > d_kept:
        return _step_pays(kept, other, lam, search.floor(other))
    if d_other < d_kept:
        return not _step_pays(other, kept, lam, search.floor(kept))
    return other.cost < kept.cost


def criteria_floor(fit: SupportFit, signals: Sequence[str], opts: SelectionOptions) -> float:
    """The error floor f of a fit's effective-sample criteria: ``opts.rate_floor`` when one of the scheduling
    signals it uses is a rate (``RATE_SIGNALS``), else ``opts.error_floor`` (``lpv_criteria`` module docstring:
    a signal that is large only at fast steps, where the gust model's error of the differentiated motion is,
    must earn its place against the larger floor)."""
    rate = any(signals[i] in RATE_SIGNALS for i in fit.support.used())
    return max(opts.rate_floor, opts.error_floor) if rate else opts.error_floor


class ScoreMemo:
    """The outputs of the found models on their cases, simulated once per search: the early stop (``_stalled``)
    scores every model found so far after each state count, N_eff takes the residuals of the best of them, and
    the final scoring scores them again -- the same simulation each time. Keyed by the fit and the cases
    objects (both kept, so that their ids stay theirs); lives as long as one search."""

    def __init__(self) -> None:
        self._outputs: dict[tuple[int, int], tuple[SupportFit, Sequence[ScheduledCase], list[np.ndarray]]] = {}

    def outputs(self, fit: SupportFit, cases: Sequence[ScheduledCase]) -> list[np.ndarray]:
        """``criteria.model_outputs`` of the fit's model on the cases (do not modify them)."""
        key = (id(fit), id(cases))
        if key not in self._outputs:
            self._outputs[key] = (fit, cases, model_outputs(fit.model, cases))
        return self._outputs[key][2]


def _scored(name: str, fit: SupportFit, importance: dict, cases: Sequence[ScheduledCase],
            cv_errors: np.ndarray, n_eff: float, floor: float, memo: ScoreMemo | None = None) -> ScoredFit:
    raw = (case_errors(fit.model, cases, fit.offset) if memo is None
           else errors_of_outputs(memo.outputs(fit, cases), cases, fit.offset))
    errors = np.mean(raw, axis=1)
    d = fit.support.n_params(fit.n_states) + (fit.problem.n_y if fit.problem.offset else 0)
    cv = float(np.mean(cv_errors)) if len(cv_errors) else float("nan")
    scores = {c: criterion(c, float(np.mean(errors)), cv, d, n_eff, floor) for c in CRITERIA}
    return ScoredFit(name, fit, errors, cv_errors, d, importance, scores)


def _n_eff(found: Sequence[tuple[str, SupportFit, dict]], cases_by_input: dict[str, Sequence[ScheduledCase]],
           memo: ScoreMemo | None = None) -> float:
    """N_eff from the residuals of the lowest-error model among ``found``."""
    memo = memo or ScoreMemo()
    scored = [(_scored(nm, f, imp, cases_by_input[nm], np.array([]), 1.0, 0.0, memo).error, k)
              for k, (nm, f, imp) in enumerate(found)]
    name, fit, _ = found[min(scored)[1]]
    cases = cases_by_input[name]
    return effective_sample_count(residuals_of_outputs(memo.outputs(fit, cases), cases, fit.offset))


def _stalled(found: Sequence[tuple[str, SupportFit, dict]], name: str, searched: Sequence[int],
             cases_by_input: dict[str, Sequence[ScheduledCase]], opts: SelectionOptions,
             signals: Sequence[str], memo: ScoreMemo | None = None) -> bool:
    """True when none of the last ``patience`` searched state counts of input ``name`` improved the in-sample
    criterion (``in_sample_companion``) on the smaller ones (N_eff, which simulates every model found so far,
    only once there is something to compare)."""
    if opts.patience <= 0 or len(searched) <= opts.patience:
        return False
    memo = memo or ScoreMemo()
    cases, n_eff = cases_by_input[name], _n_eff(found, cases_by_input, memo)
    rank = in_sample_companion(opts.criterion)
    best = {n: min(_scored(nm, f, imp, cases, np.array([]), n_eff, criteria_floor(f, signals, opts), memo).scores[rank]
                   for nm, f, imp in found if nm == name and f.n_states == n) for n in searched}
    before = min(best[n] for n in searched[: -opts.patience])
    return all(best[n] >= before for n in searched[-opts.patience:])

