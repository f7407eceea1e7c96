"""Sparse LPV selection: which scheduling signals enter, which matrix blocks depend on them, and how many hidden
states -- chosen by the data (the paper's future work: "LPV system in combination with STLSQ in SINDYc
fashion").

Model: x' = (A0 + sum_i p_i A_i) x + (B0 + sum_i p_i B_i) u, y = (C0 + sum_i p_i C_i) x + (D0 + sum_i p_i D_i) u
over a library of candidate signals p_i (``ident.lpv_library``); a support says which of the blocks A_i, B_i,
C_i, D_i are free (the rest zero), fitted by the output-error fit of ``ident.lpv_core``.

Search, for each input candidate u and each state count n:

1. forward over signals (greedy): from the best LTI model (screened multi-starts), the first signal is chosen
   among the ``n_refit`` candidates with the best cost predicted by one Gauss-Newton step, each fitted with
   all four blocks free from screened multi-starts; every later step gives every free signal a short warm run
   from the current model and refines the ``n_refit`` best. Up to ``max_signals`` signals.
2. backward over blocks (sequential thresholding, STLSQ-like on block groups), from the model of every
   forward step: the group with the smallest importance (``lpv_criteria.group_importance``: relative cost
   increase per parameter when it is set to zero and the rest re-optimised, to first order) is removed and the
   model refitted (warm), until every group reaches the largest threshold.

A threshold lambda picks the table's model for n: each forward step's backward path is cut at lambda (its
first model whose groups all have importance >= lambda), and lambda keeps forward step k only if the signal it
added survives that cut and the cut model lowers the cost of step k - 1's cut by at least lambda per added
parameter -- the analogue of STLSQ's threshold, for blocks and signals alike; with N_eff samples lambda =
2 / N_eff is where the AIC would stop. The distinct models of the threshold x state-count table are scored
by the criteria of ``ident.lpv_criteria``: every one in-sample, the contenders also by leave-one-schedule-out
cross-validation after polishing (``select_lpv``); the minimum of the chosen criterion (default ``cv``) is
selected. ``select_lpv`` works on arrays; ``select_lpv_records`` builds them from measured SVG records.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from svgpipe.ident.lpv_core import SupportFit, fit_support, single_threaded_blas, transfer_theta
from svgpipe.ident.lpv_criteria import (
    CRITERIA,
    case_errors,
    criterion,
    effective_sample_count,
    group_importance,
    residual_series,
)
from svgpipe.ident.lpv_fit import to_modal
from svgpipe.ident.lpv_library import (
    PAPER_REFERENCE,
    PAPER_SIGNAL,
    SCHEDULING_SIGNALS,
    SvgRecord,
    available_signals,
    library_cases,
)
from svgpipe.ident.lpv_problem import LpvSupport, OutputErrorProblem
from svgpipe.ident.lpv_sensitivity import ScheduledCase
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, IndicialFunction
from svgpipe.physics.lpv import MultiLpvModel
from svgpipe.physics.reference import Reference

DEFAULT_THRESHOLDS = tuple(float(v) for v in np.logspace(-3.5, -1, 6))


@dataclass(frozen=True)
class SelectionOptions:
    """Settings of the search (module docstring). ``max_nfev`` bounds every warm-started refit (residual
    evaluations), ``cv_nfev`` every cross-validation refit, ``polish_nfev`` every polishing refit, ``screen_nfev``
    the short warm runs that rank the forward candidates.
    ``search_tol`` is the least-squares tolerance (ftol, xtol, gtol) of the search's refits; the contenders
    (``select_lpv``) are polished to ``score_tol`` before they are compared and cross-validated (a criterion
    moves by about N_eff * tol: the search only has to rank, the final scores must compare).
    ``stability_weight`` as in ``fit_lpv``."""

    states: tuple[int, ...] = (1, 2, 3, 4)
    thresholds: tuple[float, ...] = DEFAULT_THRESHOLDS
    criterion: str = "cv"
    max_signals: int = 2
    n_refit: int = 2
    max_nfev: int = 40
    cv_nfev: int = 20
    polish_nfev: int = 30
    screen_nfev: int = 10
    n_contenders: int = 3
    search_tol: float = 1e-5
    score_tol: float = 1e-9
    stability_weight: float = 10.0

    def __post_init__(self) -> None:
        if self.criterion not in CRITERIA:
            raise ValueError(f"unknown criterion {self.criterion!r}; expected one of {', '.join(CRITERIA)}")
        if not self.states or min(self.states) < 1 or not self.thresholds or min(self.thresholds) <= 0:
            raise ValueError("states must be >= 1 and thresholds > 0 (both non-empty)")


@dataclass(frozen=True)
class ScoredFit:
    """One distinct (input, n_states, support) of the table, fitted to all training cases: per-case errors
    (in-sample and, for ``cv``, of the fold fits), their means, d and the criteria."""

    input: str
    fit: SupportFit = field(repr=False)
    errors: np.ndarray
    cv_errors: np.ndarray
    n_params: int
    importance: dict[tuple[int, str], float]
    scores: dict[str, float]

    @property
    def n_states(self) -> int:
        return self.fit.n_states

    @property
    def error(self) -> float:
        return float(np.mean(self.errors))

    @property
    def cv_error(self) -> float:
        return float(np.mean(self.cv_errors)) if len(self.cv_errors) else float("nan")


@dataclass(frozen=True)
class LpvSelection:
    """Result of ``select_lpv``: the candidate names, the threshold x state-count table per input (rows with an
    index into ``candidates``), N_eff, and the selected model (minimum of ``criterion``)."""

    signals: tuple[str, ...]
    inputs: tuple[str, ...]
    options: SelectionOptions
    n_eff: float
    candidates: tuple[ScoredFit, ...]
    table: tuple[dict, ...]
    selected: ScoredFit

    @property
    def selected_signals(self) -> tuple[str, ...]:
        """Names of the scheduling signals the selected model uses, in matrix order."""
        return tuple(self.signals[i] for i in self.selected.fit.support.used())

    @property
    def model(self) -> MultiLpvModel:
        """The selected model over its own signals only (``selected_signals``, in that order), in the real modal
        coordinates of A0 as ``fit_lpv`` returns its models (``to_modal``; zero blocks stay zero)."""
        m, used = self.selected.fit.model, list(self.selected.fit.support.used())
        restricted = MultiLpvModel(m.A0, m.Ap[used], m.B0, m.Bp[used], m.C0, m.Cp[used], m.D0, m.Dp[used])
        modal = to_modal(restricted)
        return modal if isinstance(modal, MultiLpvModel) else restricted

    @property
    def selected_units(self) -> tuple[tuple[str, str], ...]:
        """(name, unit) of each selected scheduling signal, then of the input: what the model file names."""
        return tuple((n, SCHEDULING_SIGNALS[n].unit) for n in (*self.selected_signals, self.selected.input))

    def rows(self) -> list[dict]:
        """JSON-ready rows: input, n_states, threshold, support label, signals, n_params, errors, every
        criterion and its delta to the table minimum, and whether the row is the selected model."""
        best = {c: min(s.scores[c] for s in self.candidates) for c in CRITERIA}
        out = []
        for row in self.table:
            sf = self.candidates[row["candidate"]]
            out.append({
                "input": sf.input, "n_states": sf.n_states, "threshold": row["threshold"],
                "support": sf.fit.support.label(self.signals),
                "signals": [self.signals[i] for i in sf.fit.support.used()], "n_params": sf.n_params,
                "error": sf.error, "cv_error": sf.cv_error,
                **{c: sf.scores[c] for c in CRITERIA}, **{f"delta_{c}": sf.scores[c] - best[c] for c in CRITERIA},
                "selected": sf is self.selected,
            })
        return out

    def delta_map(self, name: str | None = None, input_name: str | None = None
                  ) -> tuple[tuple[int, ...], tuple[float, ...], np.ndarray]:
        """(states, thresholds, Delta (n_states x n_thresholds)) of criterion ``name`` (default: the selection's)
        for one input (default: the selected one): the Delta-AIC map over threshold x state count (Fig. 5)."""
        name = name or self.options.criterion
        input_name = input_name or self.selected.input
        best = min(s.scores[name] for s in self.candidates)
        grid = np.full((len(self.options.states), len(self.options.thresholds)), np.inf)
        for row in self.table:
            sf = self.candidates[row["candidate"]]
            if sf.input == input_name:
                grid[self.options.states.index(sf.n_states), self.options.thresholds.index(row["threshold"])] = (
                    sf.scores[name] - best)
        return self.options.states, self.options.thresholds, grid


# --------------------------------------------------------------------------------------------------
# the search
# --------------------------------------------------------------------------------------------------


class _Search:
    """Fits of one input's cases, with the fit settings shared by all of them."""

    def __init__(self, cases: Sequence[ScheduledCase], n_signals: int, opts: SelectionOptions) -> None:
        self.cases, self.n_signals, self.opts = list(cases), n_signals, opts
        P = np.concatenate([np.asarray(c[1], float).reshape(len(c[0]), -1) for c in cases])
        step = max(1, len(P) // 64)
        extremes = [P[np.argmin(P[:, i])] for i in range(n_signals)] + [P[np.argmax(P[:, i])] for i in range(n_signals)]
        self.p_points = np.vstack([P[::step], *extremes]) if n_signals else np.zeros((1, 0))
        self.margin = 0.5 / max(float(np.ptp(np.asarray(c[0], float))) for c in cases)

    def fit(self, n: int, support: LpvSupport, warm: SupportFit | None = None,
            cases: Sequence[ScheduledCase] | None = None, max_nfev: int | None = None,
            tol: float | None = None) -> SupportFit:
        return fit_support(cases or self.cases, n, support, p_points=self.p_points, stability_margin=self.margin,
                           stability_weight=self.opts.stability_weight, warm=warm,
                           max_nfev=max_nfev or self.opts.max_nfev, tol=tol or self.opts.search_tol)

    def predicted_cost(self, current: SupportFit, i: int) -> float:
        """Cost after one Gauss-Newton step from ``current`` with all blocks of signal i free (new blocks 0):
        the ranking of the forward step (only the ``n_refit`` best are fitted)."""
        support = current.support.with_block(i, "ABCD") if current.support.blocks[i] == "" else current.support
        prob = OutputErrorProblem(self.cases, current.problem.param, support, self.p_points, self.margin,
                                  self.opts.stability_weight)
        theta = transfer_theta(current, prob)
        r, J = prob.residuals(theta), prob.jacobian(theta)
        step = np.linalg.lstsq(J, r, rcond=None)[0]
        return float(np.sum((r - J @ step) ** 2))

    def forward(self, n: int) -> list[tuple[SupportFit, float]]:
        """The greedy forward sequence from the best LTI model: (fit, gain) per step, gain = relative cost
        decrease per added parameter of that step (inf for the LTI start). Stops at ``max_signals`` signals or
        when a step gains less than the smallest threshold.

        First step (the big change from LTI): the ``n_refit`` signals with the best predicted cost
        (``predicted_cost``) get screened multi-start fits, as fit_lpv. Later steps: every free signal gets a
        warm start of ``screen_nfev`` evaluations from the current model (aliases of a coupled effect, e.g.
        heave against the angle's square, are too close for a one-step prediction), the ``n_refit`` best are
        refined. The kept model of every step is converged to ``score_tol``, so that gains compare."""
        current = self.polish(fit_support(self.cases, n, LpvSupport(("",) * self.n_signals), p_points=self.p_points,
                                          stability_margin=self.margin, stability_weight=self.opts.stability_weight,
                                          max_nfev=self.opts.max_nfev, tol=self.opts.search_tol))
        sequence = [(current, float("inf"))]
        for _ in range(self.opts.max_signals):
            free = [i for i in range(self.n_signals) if current.support.blocks[i] == ""]
            if not free:
                break
            if not current.support.used():
                ranked = sorted(free, key=lambda i: (self.predicted_cost(current, i), i))[: self.opts.n_refit]
                trials = [self.fit(n, current.support.with_block(i, "ABCD")) for i in ranked]
            else:
                short = [self.fit(n, current.support.with_block(i, "ABCD"), warm=current,
                                  max_nfev=self.opts.screen_nfev) for i in free]
                trials = sorted(short, key=lambda f: f.cost)[: self.opts.n_refit]
            best = min((self.polish(f) for f in trials), key=lambda f: f.cost)
            added = best.support.n_params(n) - current.support.n_params(n)
            gain = (current.cost - best.cost) / (max(best.cost, 1e-300) * added)
            if gain < min(self.opts.thresholds):
                break
            current = best
            sequence.append((current, gain))
        return sequence

    def polish(self, fit: SupportFit) -> SupportFit:
        """The fit continued to ``score_tol`` (at most ``polish_nfev`` evaluations)."""
        return self.fit(fit.n_states, fit.support, warm=fit, tol=self.opts.score_tol, max_nfev=self.opts.polish_nfev)

    def backward(self, start: SupportFit) -> list[tuple[SupportFit, dict[tuple[int, str], float]]]:
        """The backward path from ``start``: (fit, importance of its groups) per step, removing the least
        important group and refitting until every group's importance reaches the largest threshold."""
        path, current = [], start
        while True:
            importance = group_importance(current)
            path.append((current, importance))
            if min(importance.values(), default=np.inf) >= max(self.opts.thresholds):
                return path
            i, block = min(importance, key=lambda g: (importance[g], g))
            current = self.fit(start.n_states, current.support.without(i, block), warm=current)

    def cross_validate(self, fit: SupportFit) -> np.ndarray:
        """Leave-one-schedule-out errors (n_cases,): each case simulated by the fit to the other cases."""
        if len(self.cases) < 2:
            return np.array([])
        out = []
        for k in range(len(self.cases)):
            train = [c for j, c in enumerate(self.cases) if j != k]
            fold = self.fit(fit.n_states, fit.support, warm=fit, cases=train, max_nfev=self.opts.cv_nfev,
                            tol=self.opts.score_tol)
            out.append(float(np.mean(case_errors(fold.model, [self.cases[k]]))))
        return np.array(out)


def _step_pays(before: SupportFit, after: SupportFit, lam: float) -> bool:
    """True when ``after`` lowers the cost of ``before`` by at least lambda per added parameter (or by anything
    with no more parameters)."""
    added = after.support.n_params(after.n_states) - before.support.n_params(before.n_states)
    if added <= 0:
        return after.cost < before.cost
    return (before.cost - after.cost) / (max(after.cost, 1e-300) * added) >= lam


def _paths(search: _Search, n: int) -> list[tuple[float, SupportFit, dict]]:
    """For each threshold lambda the model of the table. The backward path of every forward endpoint k (the
    model after k greedy steps) is cut at lambda (its first model whose groups all have importance >= lambda);
    lambda takes the largest k for which every step j <= k still pays on the cut models: the signal added in
    step j survives the cut of path j, and that cut lowers the cost of the cut of path j - 1 by at least lambda
    per added parameter. Returns (lambda, fit, importance) per threshold; each backward path is computed once."""
    sequence = search.forward(n)
    backward = [search.backward(fit) for fit, _ in sequence]
    out = []
    for lam in search.opts.thresholds:
        cuts = [next((f, imp) for f, imp in path if min(imp.values(), default=np.inf) >= lam) for path in backward]
        k = 0
        while k + 1 < len(sequence):
            added = set(sequence[k + 1][0].support.used()) - set(sequence[k][0].support.used())
            if not (all(cuts[k + 1][0].support.blocks[i] for i in added)
                    and _step_pays(cuts[k][0], cuts[k + 1][0], lam)):
                break
            k += 1
        out.append((lam, *cuts[k]))
    return out


def _scored(name: str, fit: SupportFit, importance: dict, cases: Sequence[ScheduledCase],
            cv_errors: np.ndarray, n_eff: float) -> ScoredFit:
    errors = np.mean(case_errors(fit.model, cases), axis=1)
    d = fit.support.n_params(fit.n_states)
    cv = float(np.mean(cv_errors)) if len(cv_errors) else float("nan")
    scores = {c: criterion(c, float(np.mean(errors)), cv, d, n_eff) for c in CRITERIA}
    return ScoredFit(name, fit, errors, cv_errors, d, importance, scores)


def select_lpv(cases_by_input: dict[str, Sequence[ScheduledCase]], signals: Sequence[str],
               options: SelectionOptions | None = None) -> LpvSelection:
    """Select scheduling signals, blocks and state count (module docstring).

    cases_by_input: for each input candidate u (name), the cases (t, P (n_t, n_signals), u (n_t,), y (n_t, n_y))
    with the same ``signals`` columns in P (``lpv_library.library_cases``), every case from rest; at least two
    cases for the cross-validated criteria.

    Scoring: every distinct model of the table gets the in-sample criteria from its search fit; the
    contenders -- per input and state count the best by ``aic-eff``, and the ``n_contenders`` best overall --
    are polished to ``score_tol`` and cross-validated (leave one schedule out), the others keep
    cv_error = NaN (their ``cv`` criteria are inf). N_eff is taken from the residuals of the lowest-error model.
    Deterministic.
    """
    opts = options or SelectionOptions()
    found: list[tuple[str, SupportFit, dict]] = []
    table: list[dict] = []
    with single_threaded_blas():
        searches = {name: _Search(cases, len(signals), opts) for name, cases in cases_by_input.items()}
        for name, search in searches.items():
            for n in opts.states:
                index: dict[int, int] = {}
                for lam, fit, importance in _paths(search, n):
                    if id(fit) not in index:
                        index[id(fit)] = len(found)
                        found.append((name, fit, importance))
                    table.append({"candidate": index[id(fit)], "threshold": lam})
        provisional = [_scored(name, fit, imp, cases_by_input[name], np.array([]), 1.0)
                       for name, fit, imp in found]
        best_fit = min(provisional, key=lambda s: s.error)
        n_eff = effective_sample_count(residual_series(best_fit.fit.model, cases_by_input[best_fit.input]))
        aic = [criterion("aic-eff", s.error, s.cv_error, s.n_params, n_eff) for s in provisional]
        contenders = set(sorted(range(len(found)), key=lambda k: (aic[k], k))[: opts.n_contenders])
        for name in searches:
            for n in opts.states:
                group = [k for k, (nm, f, _) in enumerate(found) if nm == name and f.n_states == n]
                contenders.add(min(group, key=lambda k: (aic[k], k)))
        final = []
        for k, (name, fit, importance) in enumerate(found):
            if k in contenders:
                fit = searches[name].polish(fit)
                final.append(_scored(name, fit, importance, cases_by_input[name],
                                     searches[name].cross_validate(fit), n_eff))
            else:
                final.append(_scored(name, fit, importance, cases_by_input[name], np.array([]), n_eff))
    chosen = min(final, key=lambda s: (s.scores[opts.criterion], s.n_params, s.n_states))
    return LpvSelection(tuple(signals), tuple(cases_by_input), opts, n_eff, tuple(final), tuple(table), chosen)


def select_lpv_records(records: Sequence[SvgRecord], *, signals: Sequence[str] | None = None,
                       inputs: Sequence[str] = (PAPER_SIGNAL,), options: SelectionOptions | None = None,
                       decimate: int = 1, ref: Reference = PAPER_REFERENCE,
                       kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS) -> LpvSelection:
    """``select_lpv`` on measured SVG records (``lpv_library.SvgRecord``: residual loads, theta_SVG and, when
    measured, heave and pitch): the candidate signals default to every one the records provide
    (``available_signals``), the input to the paper's u = z_K(theta_SVG); every ``decimate``-th sample is
    fitted (the signals are computed on the full grid first)."""
    names = tuple(signals) if signals is not None else available_signals(records)
    by_input = {u: library_cases(records, names, u, ref=ref, kuessner=kuessner, decimate=decimate)
                for u in inputs}
    return select_lpv(by_input, names, options)
