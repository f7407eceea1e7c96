"""Screened scoring of the STLSQ grid: the selection of the full scoring for a fraction of its simulations.

Branch and bound over the grid points (a point's score is the mean over folds of its models' scores):

1. screen: every model scored with the exact response of the LINEAR part of the coupled ROM
   (:func:`svgpipe.physics.rom_linear.linear_rom_response`): cheap, close to the nonlinear score while the
   wing stays in the linear range, but not a bound;
2. lower bounds: the error integrals only grow with time, so a model's error over a prefix of each case (the
   rest counted as error-free) bounds its score from below. Before the first non-zero input the ROM is exactly
   at rest for every model: a bound for free (the measured signal's energy there);
3. reference (effective-sample criteria only): a fold's effective sample count per state comes from the model
   with the smallest error in that state; every model that could have it is simulated until it no longer can;
4. seeds: the best screened grid points are simulated nonlinearly; the best of them is an upper bound UB on
   the minimum score;
5. contenders: every model of a grid point whose mean lower bound is <= UB is simulated nonlinearly, and leaves
   its batch as soon as its running score makes every grid point it belongs to worse than UB (models without
   any finite bound first run a short horizon). Repeated while UB improves.

A grid point not fully simulated then has a mean lower bound above the minimum found: it cannot be, or tie with,
the selected point. Every model simulated to the end has exactly its full-scoring score (the ROM's results do
not depend on which models share a batch); screened-only models keep ``max(screening score, lower bound)``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from svgpipe.ident.sindy.criteria import aic_from_errors, criterion_scores, relative_errors, state_energies
from svgpipe.ident.sindy.criterion_registry import per_fold
from svgpipe.ident.sindy.grid import GridResult
from svgpipe.ident.sindy.scoring import (
    SAFETY,
    ChunkScores,
    ModelScores,
    make_tasks,
    mapped,
    merge_best,
    reference_samples,
    score_task,
)
from svgpipe.ident.sindy.simulator import EvalCase

N_SEED_POINTS = 3
"""Grid points (best screening scores) simulated nonlinearly first, for the upper bound UB."""
TOL = 1e-6
"""Margin (score units) by which a lower bound must exceed UB before a model is left unsimulated: covers the
round-off between running bounds and the final scores (~1e-13)."""


class _Fold:
    """Per-model arrays of one fold: screening results, lower bounds, nonlinear results."""

    def __init__(self, n: int, n_cases: int, s: int = 2) -> None:
        """``s``: the scored states (dC_L, dC_M; dC_L alone for lift-only data)."""
        self.lin_aic, self.lin_div, self.lin_err = np.empty(n), np.empty(n, dtype=bool), np.empty((n, n_cases))
        self.lin_stats, self.stats = np.full((n, 3, s), np.nan), np.full((n, 3, s), np.nan)
        self.aic, self.div, self.err = np.full(n, np.nan), np.zeros(n, dtype=bool), np.full((n, n_cases), np.nan)
        self.done, self.lb = np.zeros(n, dtype=bool), np.full(n, -np.inf)
        self.eps_lb = np.zeros((n, s))  # lower bounds of the per-state errors (effective-sample criteria)
        self.best = (np.full(s, np.inf), np.full(s, np.inf), np.full(s, -1))

    def store(self, r: ChunkScores, linear: bool) -> None:
        idx = r.models
        if linear:
            self.lin_aic[idx], self.lin_div[idx], self.lin_err[idx] = r.aic_hat, r.diverged, r.errors
            if r.stats is not None:
                self.lin_stats[idx] = r.stats
            return
        self.aic[idx], self.div[idx], self.err[idx] = r.aic_hat, r.diverged, r.errors
        self.done[idx] |= r.complete
        if r.stats is not None:
            self.stats[idx] = r.stats
            self.eps_lb[idx] = np.fmax(self.eps_lb[idx], np.nan_to_num(r.stats[:, 0], nan=0.0))
            merge_best(self.best, r)


def screened_scores(grid: GridResult, eval_cases: list[tuple[EvalCase, ...]], simulator: Any,
                    map_fn: Callable[..., Iterable[Any]], chunk: int, options: Mapping[str, Any]) -> ModelScores:
    """Screened scoring (module docstring); ``options``: per_state, log_weight, criterion of the tasks."""
    criterion = options["criterion"]
    folds = [_Fold(len(m), len(eval_cases[f]), eval_cases[f][0].x.shape[1]) for f, m in enumerate(grid.models)]
    tasks = [t for f, m in enumerate(grid.models)
             for t in make_tasks(f, m, np.arange(len(m)), eval_cases[f], simulator, 4 * chunk, options, kind="linear")]
    for r in mapped(map_fn, score_task, tasks, "ROM screening (linear part)"):
        folds[r.fold].store(r, linear=True)
    rest = [_rest_bounds(m, eval_cases[f], simulator, options) for f, m in enumerate(grid.models)]
    reference = None
    if per_fold(criterion):
        for fd, (_, eps) in zip(folds, rest, strict=True):
            fd.eps_lb = eps.copy()
        reference = _reference(grid, folds, eval_cases, simulator, map_fn, chunk, options)
    for f, fd in enumerate(folds):
        fd.lb = rest[f][0] if reference is None else _eff_scores(grid, f, fd.eps_lb, fd.lin_stats, reference[f],
                                                                  criterion)
        if reference is not None:
            fd.lin_aic = _eff_scores(grid, f, fd.lin_stats[:, 0], fd.lin_stats, reference[f], criterion)
            _rescore(grid, f, fd, reference[f], criterion)
    _contenders(grid, folds, eval_cases, simulator, map_fn, chunk, options, reference)
    final = [np.where(fd.done, fd.aic, np.fmax(fd.lin_aic, fd.lb)) for fd in folds]
    return ModelScores(tuple(tuple(c.case_id for c in ec) for ec in eval_cases), tuple(final),
                       tuple(np.where(fd.done, fd.div, fd.lin_div) for fd in folds),
                       tuple(np.where(fd.done[:, None], fd.err, fd.lin_err) for fd in folds),
                       None if reference is None else tuple(np.where(fd.done[:, None, None], fd.stats, fd.lin_stats)
                                                            for fd in folds),
                       None if reference is None else tuple(reference), tuple(fd.done for fd in folds),
                       tuple(fd.lin_aic for fd in folds))


def _eff_scores(grid: GridResult, f: int, eps: NDArray, like: NDArray, reference: NDArray, criterion: str
                ) -> NDArray:
    """An effective-sample criterion's scores of fold f's models for per-state errors ``eps`` (n, 2)."""
    stats = like.copy()
    stats[:, 0], stats[:, 1] = eps, np.nan
    d_state = np.array([m.support.sum(axis=1) for m in grid.models[f]])
    return criterion_scores(criterion, stats, d_state, reference)


def _rescore(grid: GridResult, f: int, fd: _Fold, reference: NDArray, criterion: str) -> None:
    """Effective-sample criteria: the scores of the simulated models from their statistics (NaN elsewhere)."""
    simulated = ~np.isnan(fd.stats[:, 0]).any(axis=1)
    fd.aic = np.where(simulated, _eff_scores(grid, f, fd.stats[:, 0], fd.lin_stats, reference, criterion), np.nan)


def _rest_bounds(models: Sequence[Any], cases: tuple[EvalCase, ...], simulator: Any, options: Mapping[str, Any]
                 ) -> tuple[NDArray, NDArray]:
    """Per model: the Eq.-11 lower bound and the per-state error lower bounds (n, 2) from the samples at which
    the ROM is provably at rest (x_hat = 0 there; the rest of each case counted as error-free); +inf for a
    model the simulator finds inadmissible (:mod:`svgpipe.ident.sindy.admissibility`), which is never simulated."""
    coefs = np.stack([m.coefficients for m in models])
    n0 = np.asarray(simulator.at_rest(coefs, cases), dtype=np.int64)
    aic, eps = np.empty(len(models)), np.zeros((len(models), cases[0].x.shape[1]))
    ts, xs = [c.t for c in cases], [c.x for c in cases]
    den = state_energies(ts, xs)
    for row in np.unique(n0, axis=0):
        prefix = [np.where((np.arange(len(c.t)) < k)[:, None], 0.0, c.x) for c, k in zip(cases, row, strict=True)]
        e = relative_errors(ts, xs, prefix, per_state=options["per_state"])
        e_state = np.mean([np.trapezoid((x - p) ** 2, t, axis=0) for x, p, t in zip(xs, prefix, ts, strict=True)]
                          / den, axis=0) * (1.0 - SAFETY)
        for m in np.flatnonzero(np.all(n0 == row, axis=1)):
            aic[m] = aic_from_errors(e, int(models[m].d), options["log_weight"])
            eps[m] = e_state
    if callable(getattr(simulator, "inadmissible", None)):  # never simulated: scored as diverged
        bad = np.asarray(simulator.inadmissible(coefs)) != 0
        aic[bad], eps[bad] = np.inf, np.inf
    return aic, eps


def _run(grid: GridResult, folds: list[_Fold], which: list[NDArray], eval_cases: list[tuple[EvalCase, ...]],
         simulator: Any, map_fn: Callable[..., Iterable[Any]], chunk: int, options: Mapping[str, Any], label: str,
         per_fold: Callable[[int], dict[str, Any]]) -> None:
    """Bounded nonlinear simulations of the models ``which[f]`` of each fold; results stored in ``folds``."""
    tasks = []
    for f, models in enumerate(grid.models):
        fd = folds[f]
        score = np.where(np.isnan(fd.lin_aic), np.nansum(fd.lin_stats[:, 0], axis=1), fd.lin_aic)
        order = _batch_order(grid, f, which[f], np.nan_to_num(score, nan=np.inf))
        tasks += make_tasks(f, models, order, eval_cases[f], simulator, 4 * chunk, options, kind="bounded",
                            **per_fold(f))
    for r in mapped(map_fn, score_task, tasks, label):
        folds[r.fold].store(r, linear=False)


def _reference(grid: GridResult, folds: list[_Fold], eval_cases: list[tuple[EvalCase, ...]], simulator: Any,
               map_fn: Callable[..., Iterable[Any]], chunk: int, options: Mapping[str, Any]) -> list[NDArray]:
    """Each fold's effective samples per state, exactly as the full scoring finds them (step 3)."""
    which = []
    for fd in folds:  # seeds: the three models with the smallest screened error in each state
        e = np.where(np.isfinite(fd.lin_stats[:, 0]), fd.lin_stats[:, 0], np.inf)
        which.append(np.unique(np.concatenate([np.argsort(e[:, s], kind="stable")[:3] for s in range(e.shape[1])])))
    _run(grid, folds, which, eval_cases, simulator, map_fn, chunk, options, "ROM simulations (nonlinear: seeds)",
         lambda f: {})
    for _ in range(8):
        which = [np.flatnonzero(~fd.done & np.any(fd.eps_lb <= fd.best[0] * (1.0 + SAFETY), axis=1)) for fd in folds]
        if not any(len(w) for w in which):
            return [reference_samples(fd.best) for fd in folds]
        _run(grid, folds, which, eval_cases, simulator, map_fn, chunk, options,
             "ROM simulations (nonlinear: reference)", lambda f: {"eps_bounds": folds[f].best[0].copy()})
    raise RuntimeError("screened scoring: the reference search did not converge")  # pragma: no cover


def _contenders(grid: GridResult, folds: list[_Fold], eval_cases: list[tuple[EvalCase, ...]], simulator: Any,
                map_fn: Callable[..., Iterable[Any]], chunk: int, options: Mapping[str, Any],
                reference: list[NDArray] | None) -> None:
    """Steps 4-5: seeds, then the contenders of UB until none is left."""
    criterion = options["criterion"]
    lin_pt = _point_means(grid, [fd.lin_aic for fd in folds])
    seeds = [k for k in np.argsort(lin_pt, kind="stable")[:N_SEED_POINTS] if np.isfinite(lin_pt[k])]
    need = [np.zeros(len(fd.done), dtype=bool) for fd in folds]
    for f in range(grid.n_folds):
        need[f][grid.model_index[f, seeds]] = True
    for rnd in range(8):
        full_pt = np.all([fd.done[grid.model_index[f]] for f, fd in enumerate(folds)], axis=0)
        ub = float(np.min(_point_means(grid, [fd.aic for fd in folds])[full_pt])) if full_pt.any() else np.inf
        if rnd:
            cand = _point_means(grid, [fd.lb for fd in folds]) <= ub + TOL
            need = [np.zeros(len(fd.done), dtype=bool) for fd in folds]
            for f in range(grid.n_folds):
                need[f][grid.model_index[f, cand]] = True
        need = [n & ~fd.done for n, fd in zip(need, folds, strict=True)]
        if not any(n.any() for n in need):
            if rnd == 0:
                continue  # the seeds were simulated already (the reference search)
            return
        # models without any finite lower bound first run a short horizon: the other folds' bounds are what
        # lets a grid point be given up
        short = rnd == 1 and any(np.isneginf(fd.lb[n]).any() for fd, n in zip(folds, need, strict=True))
        which = [np.flatnonzero(n & np.isneginf(fd.lb)) if short else np.flatnonzero(n)
                 for fd, n in zip(folds, need, strict=True)]

        def per_fold(f: int, rnd: int = rnd, short: bool = short, ub: float = ub) -> dict[str, Any]:
            kw: dict[str, Any] = {"reference": None if reference is None else reference[f]}
            if rnd:
                kw["bounds"] = _score_bounds(grid, f, [fd.lb for fd in folds], ub)
            if short:
                kw["horizon"] = max(len(c.t) for c in eval_cases[f]) // 8
            return kw

        label = "ROM simulations (nonlinear: " + ("best screened points)" if rnd == 0 else "contenders)")
        _run(grid, folds, which, eval_cases, simulator, map_fn, chunk, options, label, per_fold)
        for f, fd in enumerate(folds):
            if reference is not None:  # effective-sample criteria: scores from the statistics
                _rescore(grid, f, fd, reference[f], criterion)
            fd.lb = np.where(fd.done, fd.aic, np.fmax(fd.lb, np.nan_to_num(fd.aic, nan=-np.inf)))
    raise RuntimeError("screened scoring did not converge")  # pragma: no cover


def _point_means(grid: GridResult, values: Sequence[NDArray]) -> NDArray[np.float64]:  # per grid point
    return np.mean([v[grid.model_index[f]] for f, v in enumerate(values)], axis=0)


def _score_bounds(grid: GridResult, f: int, lb: Sequence[NDArray], ub: float) -> NDArray:
    """Per model of fold f: the score above which none of its grid points can reach ub given the other folds'
    lower bounds (+ n_folds TOL)."""
    n_f = grid.n_folds
    if not np.isfinite(ub):
        return np.full(len(grid.models[f]), np.inf)
    others = np.sum([lb[g][grid.model_index[g]] for g in range(n_f) if g != f], axis=0)
    with np.errstate(invalid="ignore"):
        room = np.where(np.isposinf(others), -np.inf, n_f * ub - others)
    thr = np.full(len(grid.models[f]), -np.inf)
    np.maximum.at(thr, grid.model_index[f], room)
    return thr + n_f * TOL


def _batch_order(grid: GridResult, f: int, which: NDArray[np.int64], score: NDArray) -> NDArray[np.int64]:
    """``which`` sorted so that a chunk's models share their nonlinear library terms (less work per step), and
    by screening score (the likely survivors together: the other chunks end early)."""
    from svgpipe.physics.terms import parse_term

    cols = [j for j, t in enumerate(grid.terms) if (p := parse_term(t)).factors and not p.is_linear]
    keys = [grid.models[f][i].support[:, cols].any(axis=0).tobytes() if cols else b"" for i in which]
    return which[np.array(sorted(range(len(which)), key=lambda k: (keys[k], score[which[k]], which[k])),
                          dtype=np.int64)]


def complete_models(grid: GridResult, scores: ModelScores, which: Sequence[NDArray], eval_cases: Sequence[Sequence[
        EvalCase]], simulator: Any, map_fn: Callable[..., Iterable[Any]], chunk: int, options: Mapping[str, Any]
                    ) -> ModelScores:
    """``scores`` with the models ``which[f]`` of each fold that the screen left unsimulated simulated nonlinearly to
    the end: their scores, errors and statistics become exactly the full scoring's (the fold's effective-sample
    reference is unchanged: the screen simulated every model that could have a smaller error in a state). The
    one-SE rules need this for the points sparser than the minimum (:mod:`svgpipe.ident.sindy.parsimony`)."""
    done = scores.complete
    need = [np.asarray(w, dtype=np.int64)[~done[f][np.asarray(w, dtype=np.int64)]] for f, w in enumerate(which)]
    if not any(len(n) for n in need):
        return scores
    tasks = [t for f, m in enumerate(grid.models) if len(need[f])
             for t in make_tasks(f, m, need[f], tuple(eval_cases[f]), simulator, chunk, options)]
    aic, div, err = ([a.copy() for a in arr] for arr in (scores.aic_hat, scores.diverged, scores.errors))
    stats = None if scores.stats is None else [s.copy() for s in scores.stats]
    complete = [c.copy() for c in done]
    for r in mapped(map_fn, score_task, tasks, "ROM simulations (nonlinear: points sparser than the minimum)"):
        idx = r.models
        aic[r.fold][idx], div[r.fold][idx], err[r.fold][idx] = r.aic_hat, r.diverged, r.errors
        complete[r.fold][idx] = True
        if stats is not None and r.stats is not None:
            stats[r.fold][idx] = r.stats
            d_state = np.array([grid.models[r.fold][i].support.sum(axis=1) for i in idx])
            aic[r.fold][idx] = criterion_scores(options["criterion"], r.stats, d_state, scores.reference[r.fold])
    return ModelScores(scores.eval_ids, tuple(aic), tuple(div), tuple(err), None if stats is None else tuple(stats),
                       scores.reference, tuple(complete), scores.aic_hat_linear)
