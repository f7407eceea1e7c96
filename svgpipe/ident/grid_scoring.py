"""Scoring the distinct models of the STLSQ grid: coupled-ROM simulations of each fold's evaluation cases and
AIC-hat (Eq. 11, :mod:`svgpipe.ident.aic`).

Work items (:class:`ScoreTask`, picklable chunks of one fold's models) are mapped through an executor; a model
whose simulation diverges gets AIC-hat = +inf. Loads dC_L, dC_M are dimensionless, t in s.

Full scoring simulates every distinct model nonlinearly. Screened scoring (the default with
:class:`CoupledRomSimulator`) gives the SAME selection for a fraction of the cost, by branch and bound:

1. screen: every model's AIC-hat from the exact response of the LINEAR part of the coupled ROM
   (:func:`svgpipe.physics.rom_linear.linear_rom_response`): cheap, and close to the nonlinear value when
   the wing stays in the linear range, but not a bound;
2. lower bounds: the error integrals of Eq. 11 only grow with time, so the error over a prefix of a case
   (the rest of the case counted as error-free) bounds a model's AIC-hat from below. Before the first
   non-zero input the ROM is exactly at rest for every model, which bounds every model's AIC-hat for free
   (``2 d`` plus the log of the measured signal's energy before the gust);
3. seeds: the few grid points with the best screening score are simulated nonlinearly: the best of them is
   an upper bound UB on the minimum mean AIC-hat;
4. contenders: every model of a grid point whose mean lower bound is <= UB is simulated nonlinearly, and
   leaves its batch (:data:`svgpipe.physics.rom_stepping.BlockCallback`) as soon as its running error
   makes every grid point it belongs to worse than UB. Repeat 4 while UB improves.

A grid point that is not fully simulated then has a mean lower bound above the minimum found, so it cannot be
(or tie with) the selected point: the min-AIC selection is exactly that of the full scoring, and every fully
simulated model has exactly its full-scoring AIC-hat (the ROM's results do not depend on which models share a
batch). Screened-only models keep ``max(screening AIC-hat, lower bound)``, flagged by ``complete = False``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from svgpipe.ident.aic import aic_from_errors, relative_errors
from svgpipe.ident.grid import GridResult

N_SEED_POINTS = 3
"""Grid points (best screening scores) simulated nonlinearly first, for the upper bound UB."""
AIC_TOL = 1e-6
"""Margin (AIC-hat units) by which a lower bound must exceed UB before a model is left unsimulated: covers
the round-off between the running bound and :func:`svgpipe.ident.aic.relative_errors` (~1e-13)."""


@dataclass(frozen=True)
class EvalCase:
    """One evaluation case: ``x`` (n_t, 2) the measured [dC_L, dC_M] at times ``t`` (s); ``forcing`` what
    the simulator needs to drive the ROM (a :class:`svgpipe.physics.rom.CaseForcing` for the coupled ROM)."""

    case_id: str
    t: NDArray[np.float64]
    x: NDArray[np.float64]
    forcing: Any = None


class Simulator(Protocol):
    """Simulates many models on many cases from zero initial condition.

    Called as ``simulator(coefficients (n_models, 2, n_terms), cases)``; returns ``(xhat, diverged)``,
    ``xhat[i]`` an array (n_models, n_t_i, 2) for case i, ``diverged`` (n_models, n_cases) bool. Must be
    picklable to run on a process pool or a dask cluster (a frozen dataclass of arrays, say). Screened scoring
    needs three more methods, as :class:`CoupledRomSimulator` has them: ``linear(coefficients, cases)`` (the
    same result for the linear part), ``at_rest(coefficients, cases)`` ((n_models, n_cases) leading samples
    that are exactly zero) and ``bounded(coefficients, cases, on_block)`` (``(xhat, diverged, stopped_at)``,
    models dropped by ``on_block`` NaN from ``stopped_at`` on).
    """

    def __call__(self, coefficients: NDArray, cases: Sequence[EvalCase]) -> tuple[list[NDArray], NDArray]: ...


def supports_screening(simulator: Any) -> bool:
    """Whether ``simulator`` has what screened scoring needs (see :class:`Simulator`)."""
    return all(callable(getattr(simulator, a, None)) for a in ("linear", "at_rest", "bounded"))


def _per_case(res: Any, cases: Sequence[EvalCase]) -> list[NDArray]:
    return [np.stack([res.dCL[:, i, :len(c.t)], res.dCM[:, i, :len(c.t)]], axis=-1) for i, c in enumerate(cases)]


@dataclass(frozen=True)
class CoupledRomSimulator:
    """:class:`Simulator` through the batched coupled structural-aerodynamic ROM (``coupled_rom``).

    ``structure``, ``ref`` and ``rom_kwargs`` (``wagner``, ``kuessner``, ``mode``, ``nonlinear_structure``,
    ...) are passed through; only the dCL, dCM outputs are requested unless ``rom_kwargs`` says otherwise.
    """

    terms: tuple[str, ...]
    structure: Any
    ref: Any
    rom_kwargs: Mapping[str, Any] = field(default_factory=dict)

    def _run(self, coefficients: NDArray, cases: Sequence[EvalCase], on_block: Any = None) -> Any:
        from svgpipe.physics.rom import coupled_rom  # the physics core; imported where used

        kwargs = {"outputs": ("dCL", "dCM"), **dict(self.rom_kwargs)}
        return coupled_rom(self.terms, np.asarray(coefficients, dtype=float), [c.forcing for c in cases],
                           structure=self.structure, ref=self.ref, on_block=on_block, **kwargs)

    def __call__(self, coefficients: NDArray, cases: Sequence[EvalCase]) -> tuple[list[NDArray], NDArray]:
        res = self._run(coefficients, cases)
        return _per_case(res, cases), np.asarray(res.diverged, dtype=bool)

    def bounded(self, coefficients: NDArray, cases: Sequence[EvalCase], on_block: Any
                ) -> tuple[list[NDArray], NDArray, NDArray]:
        res = self._run(coefficients, cases, on_block)
        return _per_case(res, cases), np.asarray(res.diverged, dtype=bool), np.asarray(res.stopped_at)

    def linear(self, coefficients: NDArray, cases: Sequence[EvalCase]) -> tuple[list[NDArray], NDArray]:
        from svgpipe.physics.rom_linear import linear_rom_response

        kw = {k: v for k, v in self.rom_kwargs.items() if k in ("wagner", "kuessner", "mode", "divergence_bound")}
        res = linear_rom_response(self.terms, np.asarray(coefficients, dtype=float), [c.forcing for c in cases],
                                  structure=self.structure, ref=self.ref, **kw)
        return _per_case(res, cases), np.asarray(res.diverged, dtype=bool)

    def at_rest(self, coefficients: NDArray, cases: Sequence[EvalCase]) -> NDArray[np.int64]:
        from svgpipe.physics.rom import samples_at_rest

        return samples_at_rest(self.terms, np.asarray(coefficients, dtype=float), [c.forcing for c in cases],
                               mode=self.rom_kwargs.get("mode", "free"))


@dataclass(frozen=True)
class ScoreTask:
    """A chunk of one fold's distinct models to simulate and score (a picklable work item).

    ``kind``: "full" (nonlinear), "linear" (the screen) or "bounded" (nonlinear, a model stops as soon as its
    mean relative error exceeds ``error_bounds[i]``, and every model after ``horizon`` samples); ``models``:
    indices into the fold's models (default ``start, start + 1, ...``).
    """

    fold: int
    start: int
    coefficients: NDArray[np.float64]
    d: NDArray[np.int64]
    cases: tuple[EvalCase, ...]
    simulator: Any
    per_state: bool = False
    log_weight: float = 2.0
    kind: str = "full"
    error_bounds: NDArray[np.float64] | None = None
    models: NDArray[np.int64] | None = None
    horizon: int | None = None


@dataclass(frozen=True)
class ChunkScores:
    """AIC-hat, diverged flag and per-case errors of a task's models; ``complete`` False where the model was
    stopped early (its aic_hat and errors are then lower bounds)."""

    fold: int
    start: int
    aic_hat: NDArray[np.float64]
    diverged: NDArray[np.bool_]
    errors: NDArray[np.float64]
    complete: NDArray[np.bool_] | None = None
    models: NDArray[np.int64] | None = None


class _RunningError:
    """The ``on_block`` callback of a bounded task: running Eq.-11 error integrals over the samples simulated
    so far (trapezoidal, as :func:`~svgpipe.ident.aic.relative_errors`), a model leaves when its mean
    relative error exceeds its bound or one of its cases diverged (AIC-hat = inf either way)."""

    def __init__(self, cases: Sequence[EvalCase], bounds: NDArray, per_state: bool, horizon: int | None) -> None:
        self.cases, self.bounds, self.per_state = cases, np.asarray(bounds, dtype=float), per_state
        self.horizon = horizon
        self.num = np.zeros((len(bounds), len(cases), 2))
        self.last = np.zeros((len(bounds), len(cases), 2))
        self.den = [np.trapezoid(c.x**2, c.t, axis=0) for c in cases]  # per state

    def __call__(self, n0: int, n1: int, models: NDArray, block: dict[str, NDArray]) -> NDArray[np.bool_]:
        keep = np.ones(len(models), dtype=bool)
        for i, case in enumerate(self.cases):
            n = min(n1, len(case.t))
            if n <= n0:
                continue
            xh = np.stack([block["dCL"][:, i, :n - n0], block["dCM"][:, i, :n - n0]], axis=-1)
            keep &= np.isfinite(xh).all(axis=(1, 2))  # NaN inside the case: diverged
            sq = (case.x[None, n0:n] - xh) ** 2  # (m, L, 2)
            if n0 > 0:
                prev, cur = np.concatenate([self.last[models, i][:, None], sq[:, :-1]], axis=1), sq
            else:
                prev, cur = sq[:, :-1], sq[:, 1:]
            dt = np.diff(case.t[max(n0 - 1, 0):n])
            self.num[models, i] += np.einsum("l,mls->ms", dt, prev + cur) / 2.0
            self.last[models, i] = sq[:, -1]
        num = self.num[models]  # (m, c, 2)
        if self.per_state:
            err = np.stack([(num[:, i] / d).mean(axis=1) for i, d in enumerate(self.den)], axis=1)
        else:
            err = np.stack([num[:, i].sum(axis=1) / d.sum() for i, d in enumerate(self.den)], axis=1)
        with np.errstate(invalid="ignore"):
            keep &= ~(np.nan_to_num(err, nan=np.inf).mean(axis=1) * (1.0 - 1e-9) > self.bounds[models])
        return keep & (self.horizon is None or n1 < self.horizon)


def _screen_errors(task: ScoreTask, xhat: list[NDArray], diverged: NDArray) -> NDArray:
    """The errors of :func:`~svgpipe.ident.aic.relative_errors` for every model of a chunk at once (the same
    trapezoidal integrals, vectorized over the models; an adapter for the screen, whose values are only
    shown). Validates the measurements through relative_errors itself."""
    relative_errors([c.t for c in task.cases], [c.x for c in task.cases], [c.x for c in task.cases],
                    per_state=task.per_state)
    out = np.empty(diverged.shape)
    for i, (c, xh) in enumerate(zip(task.cases, xhat, strict=True)):
        sq = (c.x[None] - xh) ** 2  # (m, n_t, 2)
        if task.per_state:
            out[:, i] = np.mean(np.trapezoid(sq, c.t, axis=1) / np.trapezoid(c.x**2, c.t, axis=0), axis=1)
        else:
            out[:, i] = np.trapezoid(np.sum(sq, axis=2), c.t, axis=1) / np.trapezoid(np.sum(c.x**2, axis=1), c.t)
        out[~np.isfinite(xh).all(axis=(1, 2)), i] = np.inf
    out[diverged] = np.inf
    return out


def score_task(task: ScoreTask) -> ChunkScores:
    """Simulate one chunk of models on the fold's evaluation cases and compute AIC-hat (Eq. 11)."""
    from threadpoolctl import threadpool_limits  # tiny matrices: threaded BLAS only oversubscribes the cores

    n_models = task.coefficients.shape[0]
    stopped = None
    with threadpool_limits(limits=1, user_api="blas"):
        if task.kind == "linear":
            xhat, diverged = task.simulator.linear(task.coefficients, task.cases)
        elif task.kind == "bounded":
            bounds = np.full(n_models, np.inf) if task.error_bounds is None else task.error_bounds
            xhat, diverged, stopped = task.simulator.bounded(
                task.coefficients, task.cases, _RunningError(task.cases, bounds, task.per_state, task.horizon))
        else:
            xhat, diverged = task.simulator(task.coefficients, task.cases)
    diverged = np.asarray(diverged, dtype=bool).reshape(n_models, len(task.cases))
    complete = np.ones(n_models, dtype=bool)
    if task.kind == "linear":  # the screen: errors of all models at once
        errors = _screen_errors(task, xhat, diverged)
    else:
        errors = np.empty((n_models, len(task.cases)))
        n_t = max(len(c.t) for c in task.cases)
        for m in range(n_models):
            xh_m = [xh[m] for xh in xhat]
            if stopped is not None and stopped[m] < n_t and not diverged[m].any():
                # stopped early: the samples not simulated count as error-free (x_hat := x), so the errors
                # and the AIC-hat are lower bounds of the full ones
                complete[m] = False
                xh_m = [np.where(np.isnan(xh), c.x, xh) for xh, c in zip(xh_m, task.cases, strict=True)]
            errors[m] = relative_errors([c.t for c in task.cases], [c.x for c in task.cases], xh_m,
                                        per_state=task.per_state)
            errors[m, diverged[m]] = np.inf
    aic = np.array([aic_from_errors(errors[m], int(task.d[m]), task.log_weight) for m in range(n_models)])
    return ChunkScores(task.fold, task.start, aic, diverged.any(axis=1) | np.isposinf(aic), errors, complete,
                       task.models)


@dataclass(frozen=True)
class ModelScores:
    """Per fold: AIC-hat, diverged flag and per-eval-case relative errors of each distinct model.

    ``complete[f][m]``: the model was simulated nonlinearly (its AIC-hat is the full scoring's); False for a
    screened-only model, whose AIC-hat is max(linear-part AIC-hat, lower bound) and whose errors and diverged
    flag are the linear part's. ``aic_hat_linear``: the screening scores (None without screening).
    """

    eval_ids: tuple[tuple[str, ...], ...]
    aic_hat: tuple[NDArray[np.float64], ...]
    diverged: tuple[NDArray[np.bool_], ...]
    errors: tuple[NDArray[np.float64], ...]
    complete: tuple[NDArray[np.bool_], ...] | None = None
    aic_hat_linear: tuple[NDArray[np.float64], ...] | None = None


def _mapped(map_fn: Callable[..., Iterable[Any]], func: Callable, items: list, label: str) -> list:
    """``map_fn(func, items)``, with ``label=`` when the map takes one (the stage context's map)."""
    try:
        takes_label = "label" in inspect.signature(map_fn).parameters
    except (TypeError, ValueError):  # builtins
        takes_label = False
    return list(map_fn(func, items, label=label) if takes_label else map_fn(func, items))


def _tasks(fold: int, models: Sequence[Any], which: NDArray[np.int64], cases: tuple[EvalCase, ...], simulator: Any,
           chunk: int, per_state: bool, log_weight: float, kind: str, bounds: NDArray | None = None,
           horizon: int | None = None) -> list[ScoreTask]:
    out = []
    for s0 in range(0, len(which), chunk):
        idx = which[s0:s0 + chunk]
        out.append(ScoreTask(fold, int(idx[0]), np.stack([models[i].coefficients for i in idx]),
                             np.array([models[i].d for i in idx], dtype=np.int64), cases, simulator, per_state,
                             log_weight, kind, None if bounds is None else bounds[idx], idx, horizon))
    return out


def _store(results: Iterable[ChunkScores], aic: list, div: list, err: list, done: list | None = None) -> None:
    for r in results:
        idx = r.models if r.models is not None else np.arange(r.start, r.start + len(r.aic_hat))
        aic[r.fold][idx], div[r.fold][idx], err[r.fold][idx] = r.aic_hat, r.diverged, r.errors
        if done is not None:
            done[r.fold][idx] = True if r.complete is None else r.complete


def score_supports(
    grid: GridResult,
    eval_cases: Sequence[Sequence[EvalCase]],
    simulator: Simulator,
    *,
    map: Callable[..., Iterable[ChunkScores]] = map,  # noqa: A002 - the executor's map
    chunk_size: int = 256,
    per_state: bool = False,
    log_weight: float = 2.0,
    screening: bool | None = None,
) -> ModelScores:
    """Simulate each distinct model of each fold once on that fold's evaluation cases; AIC-hat per model.

    ``eval_cases[f]``: fold f's evaluation cases. Work items (chunks of at most ``chunk_size`` models of
    one fold) go through ``map(score_task, items)`` (builtin map, or the stage context's executor map, which
    is also given a ``label``), results in item order. A model whose simulation diverges (or is not finite)
    gets AIC-hat = +inf. ``per_state``: normalize each state's error by its own energy; ``log_weight``: the
    factor of the log term (2 in Eq. 11); see :mod:`svgpipe.ident.aic`. ``screening``: True = screened
    scoring (module docstring; the simulator must support it), False = every model simulated nonlinearly,
    None = screened if the simulator supports it. Both select the same grid point.
    """
    if len(eval_cases) != grid.n_folds:
        raise ValueError(f"{len(eval_cases)} evaluation sets for {grid.n_folds} folds")
    for f, cases in enumerate(eval_cases):
        if not cases:
            raise ValueError(f"fold {f} has no evaluation case")
    screen = supports_screening(simulator) if screening is None else screening
    if screen and not supports_screening(simulator):
        raise ValueError(f"{type(simulator).__name__} cannot screen (needs linear, at_rest and bounded)")
    ids = tuple(tuple(c.case_id for c in ec) for ec in eval_cases)
    aic = [np.empty(len(m)) for m in grid.models]
    div = [np.empty(len(m), dtype=bool) for m in grid.models]
    err = [np.empty((len(m), len(eval_cases[f]))) for f, m in enumerate(grid.models)]
    common = (simulator, chunk_size, per_state, log_weight)
    if not screen:
        tasks = [t for f, m in enumerate(grid.models)
                 for t in _tasks(f, m, np.arange(len(m)), tuple(eval_cases[f]), simulator, chunk_size, per_state,
                                 log_weight, "full")]
        _store(_mapped(map, score_task, tasks, "ROM simulations"), aic, div, err)
        return ModelScores(ids, tuple(aic), tuple(div), tuple(err), tuple(np.ones(len(m), dtype=bool)
                                                                         for m in grid.models))
    return _screened(grid, [tuple(c) for c in eval_cases], map, common, ids)


def _rest_bounds(models: Sequence[Any], cases: tuple[EvalCase, ...], simulator: Any, per_state: bool,
                 log_weight: float) -> NDArray[np.float64]:
    """Lower bound of each model's AIC-hat from the samples at which the ROM is provably at rest (x_hat = 0
    there, counted error-free elsewhere); -inf where there are none."""
    coef = np.stack([m.coefficients for m in models])
    n0 = np.asarray(simulator.at_rest(coef, cases), dtype=np.int64)
    out = np.empty(len(models))
    ts, xs = [c.t for c in cases], [c.x for c in cases]
    for row in np.unique(n0, axis=0):
        prefix = [np.where((np.arange(len(c.t)) < k)[:, None], 0.0, c.x) for c, k in zip(cases, row, strict=True)]
        e = relative_errors(ts, xs, prefix, per_state=per_state)
        for m in np.flatnonzero(np.all(n0 == row, axis=1)):
            out[m] = aic_from_errors(e, int(models[m].d), log_weight)
    return out


def _point_means(grid: GridResult, values: Sequence[NDArray]) -> NDArray[np.float64]:  # per grid point
    return np.mean([v[grid.model_index[f]] for f, v in enumerate(values)], axis=0)


def _error_bounds(grid: GridResult, f: int, lb: Sequence[NDArray], ub: float, log_weight: float) -> NDArray:
    """Per model of fold f: the mean relative error above which none of its grid points can reach ub (given
    the other folds' lower bounds), the inverse of AIC-hat = w ln(error) + 2 d with a margin of AIC_TOL."""
    n_f = grid.n_folds
    if not np.isfinite(ub):
        return np.full(len(grid.models[f]), np.inf)
    others = np.sum([lb[g][grid.model_index[g]] for g in range(n_f) if g != f], axis=0)
    with np.errstate(invalid="ignore"):
        room = np.where(np.isposinf(others), -np.inf, n_f * ub - others)
    thr = np.full(len(grid.models[f]), -np.inf)
    np.maximum.at(thr, grid.model_index[f], room)
    d = np.array([m.d for m in grid.models[f]], dtype=float)
    with np.errstate(over="ignore"):
        return np.exp((thr + n_f * AIC_TOL - 2.0 * d) / log_weight)


def _batch_order(grid: GridResult, f: int, which: NDArray[np.int64], score: NDArray) -> NDArray[np.int64]:
    """``which`` sorted so that a chunk's models share their nonlinear library terms (less work per step), and
    by screening score (the likely survivors together: the other chunks end early)."""
    from svgpipe.physics.terms import parse_term

    cols = [j for j, t in enumerate(grid.terms) if (p := parse_term(t)).factors and not p.is_linear]
    keys = [grid.models[f][i].support[:, cols].any(axis=0).tobytes() if cols else b"" for i in which]
    return which[np.array(sorted(range(len(which)), key=lambda k: (keys[k], score[which[k]], which[k])),
                          dtype=np.int64)]


def _screened(grid: GridResult, eval_cases: list[tuple[EvalCase, ...]], map_fn: Callable[..., Iterable[Any]],
              common: tuple[Any, int, bool, float], ids: tuple[tuple[str, ...], ...]) -> ModelScores:
    """Screened scoring by branch and bound (module docstring, steps 1-4)."""
    simulator, chunk, per_state, w = common
    sizes = [len(m) for m in grid.models]
    lin = ([np.empty(n) for n in sizes], [np.empty(n, dtype=bool) for n in sizes],
           [np.empty((n, len(eval_cases[f]))) for f, n in enumerate(sizes)])
    tasks = [t for f, m in enumerate(grid.models)
             for t in _tasks(f, m, np.arange(len(m)), eval_cases[f], simulator, 4 * chunk, per_state, w, "linear")]
    _store(_mapped(map_fn, score_task, tasks, "ROM screening (linear part)"), *lin)
    lb = [_rest_bounds(m, eval_cases[f], simulator, per_state, w) for f, m in enumerate(grid.models)]
    aic, div = [np.full(n, np.nan) for n in sizes], [np.zeros(n, dtype=bool) for n in sizes]
    err = [np.full((n, len(eval_cases[f])), np.nan) for f, n in enumerate(sizes)]
    done = [np.zeros(n, dtype=bool) for n in sizes]
    lin_pt = _point_means(grid, lin[0])
    seeds = [k for k in np.argsort(lin_pt, kind="stable")[:N_SEED_POINTS] if np.isfinite(lin_pt[k])]
    need = [np.zeros(n, dtype=bool) for n in sizes]
    for f in range(grid.n_folds):
        need[f][grid.model_index[f, seeds]] = True
    ub = np.inf
    for rnd in range(8):
        if rnd:
            pt_lb = _point_means(grid, lb)
            cand = pt_lb <= ub + AIC_TOL
            need = [np.zeros(n, dtype=bool) for n in sizes]
            for f in range(grid.n_folds):
                need[f][grid.model_index[f, cand]] = True
                need[f] &= ~done[f]
        if not any(n.any() for n in need):
            break
        # a model without any finite lower bound yet (no samples at rest) first runs a short horizon only: the
        # bounds of the other folds' models are what lets a grid point be given up
        short = rnd == 1 and any(np.isneginf(lb[f][need[f]]).any() for f in range(grid.n_folds))
        tasks = []
        for f, m in enumerate(grid.models):
            bounds = _error_bounds(grid, f, lb, ub, w) if rnd else None
            which = np.flatnonzero(need[f] & np.isneginf(lb[f])) if short else np.flatnonzero(need[f])
            horizon = max(len(c.t) for c in eval_cases[f]) // 8 if short else None
            tasks += _tasks(f, m, _batch_order(grid, f, which, lin[0][f]), eval_cases[f], simulator, chunk,
                            per_state, w, "bounded", bounds, horizon)
        label = "ROM simulations (nonlinear: " + ("best screened points)" if rnd == 0 else "contenders)")
        results = _mapped(map_fn, score_task, tasks, label)
        _store(results, aic, div, err, done)
        for f in range(grid.n_folds):
            lb[f] = np.where(done[f], aic[f], np.fmax(lb[f], np.nan_to_num(aic[f], nan=-np.inf)))
        full_pt = np.all([d[grid.model_index[f]] for f, d in enumerate(done)], axis=0)
        if full_pt.any():
            ub = float(np.min(_point_means(grid, aic)[full_pt]))
    else:  # pragma: no cover - the bound argument ends the loop after the contenders' round
        raise RuntimeError("screened scoring did not converge")
    final = [np.where(done[f], aic[f], np.fmax(lin[0][f], lb[f])) for f in range(grid.n_folds)]
    return ModelScores(ids, tuple(final),
                       tuple(np.where(done[f], div[f], lin[1][f]) for f in range(grid.n_folds)),
                       tuple(np.where(done[f][:, None], err[f], lin[2][f]) for f in range(grid.n_folds)),
                       tuple(done), tuple(lin[0]))
