"""The cross-validated STLSQ grid scored by AIC-hat (Eq. 11), and the model selection.

Flow: :func:`case_lsq` (QR factor of [Theta | Y] per case) -> :func:`fold_lsq` (combined over a fold's
training cases: one Gram and one factor per fold, computed once) ->
:func:`stlsq_grid` (STLSQ at every grid point and fold, distinct supports deduplicated) ->
:func:`score_supports` (each distinct model of each fold simulated ONCE on the fold's evaluation cases,
in chunks mapped through an executor) -> :func:`grid_table` / :func:`summary_table` ->
:func:`select_min_aic` (lowest mean AIC-hat over folds, refit on all cases) and :func:`overfit_model`.
:func:`sindy_grid` runs the whole chain.

How per-equation thresholds enter the grid (the design choice)
---------------------------------------------------------------
A grid point is ``(normalize, alpha, threshold_CL, threshold_CM)``. With ``per_equation=False`` the two
thresholds are equal (exactly ``pysindy.STLSQ(threshold, alpha, normalize_columns)``); with
``per_equation=True`` (the default) the grid is the full product ``thresholds x thresholds`` for every
``(normalize, alpha)``, so it *contains* the shared-threshold grid as its diagonal and AIC-hat chooses
among both. This product is cheap: pysindy's STLSQ treats each equation independently (an equation whose
support is fixed is at a fixed point; see :mod:`svgpipe.ident.stlsq`), so equation i's support depends
only on ``(normalize, alpha, threshold_i)`` and STLSQ runs only ``len(thresholds) x len(alphas)`` times per
``normalize`` and fold, exactly as for the shared grid. Only the number of distinct models (pairs of
per-equation supports) grows, and with the unbiased refit a model is a function of its support alone, so
each distinct pair is simulated once; the product adds tens of models, not thousands. The AIC-hat must be
computed per pair (the coupled ROM couples the equations through the structure), which is why the
equations are not selected separately.

Ties in mean AIC-hat (equal supports in every fold give equal models) are broken deterministically:
smaller mean d, then larger threshold_CL, larger threshold_CM, larger alpha, normalize True before False.

Units: thresholds apply to the coefficients in the units of the library columns (``normalize=False``) or
of the 2-norm-normalized columns (``normalize=True``, pysindy's convention); alpha is the ridge weight
in the same units as ``Theta^T Theta`` (or the normalized Gram).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from svgpipe.ident.aic import aic_from_errors, delta_aic, relative_errors
from svgpipe.ident.cv import Fold
from svgpipe.ident.stlsq import LsqData, least_squares_gram, stlsq_batch, stlsq_gram

EQUATIONS = ("CL", "CM")
"""Equation labels in the order of the model's targets (dC_L/dt, dC_M/dt)."""


class AllDivergedError(ValueError):
    """Every grid point has an infinite mean AIC-hat (all models diverged in some fold)."""


# ----------------------------------------------------------------------------- least-squares data
def case_lsq(features: Mapping[str, tuple[ArrayLike, ArrayLike]]) -> dict[str, LsqData]:
    """``{case_id: LsqData}`` (QR factor of ``[Theta | Y]``) from
    ``{case_id: (Theta (n_t, p), Y (n_t, 2))}``."""
    return {cid: LsqData.from_arrays(th, y) for cid, (th, y) in features.items()}


def fold_lsq(data: Mapping[str, LsqData], case_ids: Iterable[str]) -> LsqData:
    """The least-squares data of the concatenated cases ``case_ids`` (in the given order); its ``.gram``
    is the fold's Gram ``(Theta^T Theta, Theta^T Y)``."""
    ids = list(case_ids)
    if not ids:
        raise ValueError("a fold needs at least one training case")
    return LsqData.combine([data[c] for c in ids])


# ---------------------------------------------------------------------------------------- the grid
@dataclass(frozen=True)
class GridModel:
    """One distinct model of a fold: support and unbiased coefficients (2, n_terms); d non-zeros."""

    support: NDArray[np.bool_]
    coefficients: NDArray[np.float64]

    @property
    def d(self) -> int:
        return int(self.support.sum())


@dataclass(frozen=True)
class GridResult:
    """STLSQ over the grid and the folds.

    ``points``: DataFrame (normalize, alpha, threshold_CL, threshold_CM), one row per grid point;
    ``model_index[f, k]``: index into ``models[f]`` of grid point k's model in fold f;
    ``converged[f, k]``: both equations' supports settled within max_iter.
    """

    terms: tuple[str, ...]
    points: pd.DataFrame
    model_index: NDArray[np.int64]
    models: tuple[tuple[GridModel, ...], ...]
    converged: NDArray[np.bool_]

    @property
    def n_folds(self) -> int:
        return len(self.models)

    @property
    def n_models(self) -> int:
        """Number of distinct models over all folds (= number of ROM simulations needed per eval case)."""
        return sum(len(m) for m in self.models)


def grid_points(
    thresholds: ArrayLike,
    alphas: ArrayLike,
    *,
    normalize: Sequence[bool] = (False, True),
    per_equation: bool = True,
) -> pd.DataFrame:
    """The grid points in a deterministic order: normalize, threshold_CL, threshold_CM, alpha (fastest)."""
    thr = np.asarray(thresholds, dtype=float).ravel()
    al = np.asarray(alphas, dtype=float).ravel()
    if thr.size == 0 or al.size == 0 or len(normalize) == 0:
        raise ValueError("the grid needs at least one threshold, one alpha and one normalize value")
    rows = []
    for norm in normalize:
        for i1, t1 in enumerate(thr):
            for i2, t2 in enumerate(thr) if per_equation else [(i1, t1)]:
                for ia, a in enumerate(al):
                    rows.append((bool(norm), float(a), float(t1), float(t2), i1, i2, ia))
    return pd.DataFrame(rows, columns=["normalize", "alpha", "threshold_CL", "threshold_CM",
                                       "_i_CL", "_i_CM", "_i_alpha"])


def stlsq_grid(
    folds: Sequence[LsqData | tuple[ArrayLike, ArrayLike]],
    terms: Sequence[str],
    thresholds: ArrayLike,
    alphas: ArrayLike,
    *,
    normalize: Sequence[bool] = (False, True),
    per_equation: bool = True,
    max_iter: int = 20,
) -> GridResult:
    """STLSQ (unbiased refit) at every grid point for every fold, from each fold's training Gram.

    ``folds``: per fold the :class:`LsqData` of its training cases (:func:`fold_lsq`; the refit then has
    least-squares accuracy) or just its Gram ``(G, b)``, ``b`` (n_terms, 2). Distinct supports are
    deduplicated per fold; their coefficients are the refit on that fold's training data.
    """
    terms = tuple(terms)
    thr = np.asarray(thresholds, dtype=float).ravel()
    al = np.asarray(alphas, dtype=float).ravel()
    pts = grid_points(thr, al, normalize=normalize, per_equation=per_equation)
    n_thr, n_al, p = thr.size, al.size, len(terms)
    # STLSQ items per normalize: all (threshold, alpha) pairs, threshold-major
    tt = np.repeat(thr, n_al)
    aa = np.tile(al, n_thr)
    model_index = np.empty((len(folds), len(pts)), dtype=np.int64)
    converged = np.empty((len(folds), len(pts)), dtype=bool)
    all_models: list[tuple[GridModel, ...]] = []
    norm_col = pts["normalize"].to_numpy()
    i_cl, i_cm, i_al = (pts[c].to_numpy() for c in ("_i_CL", "_i_CM", "_i_alpha"))
    for f, data in enumerate(folds):
        lsq = data if isinstance(data, LsqData) else None
        g, b = data.gram if isinstance(data, LsqData) else data
        if np.shape(g) != (p, p) or np.shape(b) != (p, len(EQUATIONS)):
            raise ValueError(f"fold {f}: Gram shapes {np.shape(g)}, {np.shape(b)} do not match {p} terms x 2")
        eq_ids: list[dict[bytes, int]] = [{}, {}]
        eq_coef: list[list[NDArray]] = [[], []]
        eq_sup: list[list[NDArray]] = [[], []]
        pair_ids: dict[tuple[int, int], int] = {}
        models: list[GridModel] = []
        for norm in dict.fromkeys(bool(n) for n in normalize):
            res = stlsq_batch(g, b, tt, aa, normalize_columns=norm, max_iter=max_iter, lsq=lsq)
            sid = np.empty((len(EQUATIONS), n_thr * n_al), dtype=np.int64)
            for e in range(len(EQUATIONS)):
                for k in range(n_thr * n_al):
                    key = res.support[k, e].tobytes()
                    if key not in eq_ids[e]:
                        eq_ids[e][key] = len(eq_sup[e])
                        eq_sup[e].append(res.support[k, e].copy())
                        eq_coef[e].append(res.coefficients[k, e].copy())
                    sid[e, k] = eq_ids[e][key]
            conv = res.converged.reshape(n_thr, n_al, len(EQUATIONS))
            sel = np.flatnonzero(norm_col == norm)
            s_cl = sid[0].reshape(n_thr, n_al)[i_cl[sel], i_al[sel]]
            s_cm = sid[1].reshape(n_thr, n_al)[i_cm[sel], i_al[sel]]
            converged[f, sel] = conv[i_cl[sel], i_al[sel], 0] & conv[i_cm[sel], i_al[sel], 1]
            for k, pair in zip(sel, zip(s_cl.tolist(), s_cm.tolist(), strict=True), strict=True):
                if pair not in pair_ids:
                    pair_ids[pair] = len(models)
                    models.append(GridModel(
                        support=np.stack([eq_sup[0][pair[0]], eq_sup[1][pair[1]]]),
                        coefficients=np.stack([eq_coef[0][pair[0]], eq_coef[1][pair[1]]]),
                    ))
                model_index[f, k] = pair_ids[pair]
        all_models.append(tuple(models))
    return GridResult(terms=terms, points=pts[["normalize", "alpha", "threshold_CL", "threshold_CM"]].copy(),
                      model_index=model_index, models=tuple(all_models), converged=converged)


# ------------------------------------------------------------------------------------------ scoring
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
    picklable to run on a process pool or a dask cluster (a frozen dataclass of arrays, say).
    """

    def __call__(self, coefficients: NDArray, cases: Sequence[EvalCase]) -> tuple[list[NDArray], NDArray]: ...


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

    def __call__(self, coefficients: NDArray, cases: Sequence[EvalCase]) -> tuple[list[NDArray], NDArray]:
        from svgpipe.physics.rom import coupled_rom  # the physics core; imported where used

        kwargs = {"outputs": ("dCL", "dCM"), **dict(self.rom_kwargs)}
        res = coupled_rom(self.terms, np.asarray(coefficients, dtype=float), [c.forcing for c in cases],
                          structure=self.structure, ref=self.ref, **kwargs)
        xhat = []
        for i, c in enumerate(cases):
            n_t = len(c.t)
            xhat.append(np.stack([res.dCL[:, i, :n_t], res.dCM[:, i, :n_t]], axis=-1))
        return xhat, np.asarray(res.diverged, dtype=bool)


@dataclass(frozen=True)
class ScoreTask:
    """A chunk of one fold's distinct models to simulate and score (a picklable work item)."""

    fold: int
    start: int
    coefficients: NDArray[np.float64]
    d: NDArray[np.int64]
    cases: tuple[EvalCase, ...]
    simulator: Any
    per_state: bool = False
    log_weight: float = 2.0


@dataclass(frozen=True)
class ChunkScores:
    fold: int
    start: int
    aic_hat: NDArray[np.float64]
    diverged: NDArray[np.bool_]
    errors: NDArray[np.float64]


def score_task(task: ScoreTask) -> ChunkScores:
    """Simulate one chunk of models on the fold's evaluation cases and compute AIC-hat (Eq. 11)."""
    xhat, diverged = task.simulator(task.coefficients, task.cases)
    n_models = task.coefficients.shape[0]
    diverged = np.asarray(diverged, dtype=bool).reshape(n_models, len(task.cases))
    errors = np.empty((n_models, len(task.cases)))
    aic = np.empty(n_models)
    ts = [c.t for c in task.cases]
    xs = [c.x for c in task.cases]
    for m in range(n_models):
        errors[m] = relative_errors(ts, xs, [xh[m] for xh in xhat], per_state=task.per_state)
        errors[m, diverged[m]] = np.inf
        aic[m] = aic_from_errors(errors[m], int(task.d[m]), task.log_weight)
    return ChunkScores(task.fold, task.start, aic, diverged.any(axis=1) | np.isposinf(aic), errors)


@dataclass(frozen=True)
class ModelScores:
    """Per fold: AIC-hat, diverged flag and per-eval-case relative errors of each distinct model."""

    eval_ids: tuple[tuple[str, ...], ...]
    aic_hat: tuple[NDArray[np.float64], ...]
    diverged: tuple[NDArray[np.bool_], ...]
    errors: tuple[NDArray[np.float64], ...]


def score_supports(
    grid: GridResult,
    eval_cases: Sequence[Sequence[EvalCase]],
    simulator: Simulator,
    *,
    map: Callable[..., Iterable[ChunkScores]] = map,  # noqa: A002 - the executor's map
    chunk_size: int = 256,
    per_state: bool = False,
    log_weight: float = 2.0,
) -> ModelScores:
    """Simulate each distinct model of each fold once on that fold's evaluation cases; AIC-hat per model.

    ``eval_cases[f]``: fold f's evaluation cases. Work items (chunks of at most ``chunk_size`` models of
    one fold) go through ``map(score_task, items)`` (builtin map, or the stage context's executor map),
    results in item order. A model whose simulation diverges (or is not finite) gets AIC-hat = +inf.
    ``per_state``: normalize each state's error by its own energy; ``log_weight``: the factor of the log
    term (2 in Eq. 11); see :mod:`svgpipe.ident.aic`.
    """
    if len(eval_cases) != grid.n_folds:
        raise ValueError(f"{len(eval_cases)} evaluation sets for {grid.n_folds} folds")
    tasks = []
    for f, models in enumerate(grid.models):
        cases = tuple(eval_cases[f])
        if not cases:
            raise ValueError(f"fold {f} has no evaluation case")
        for start in range(0, len(models), chunk_size):
            chunk = models[start:start + chunk_size]
            tasks.append(ScoreTask(f, start, np.stack([m.coefficients for m in chunk]),
                                   np.array([m.d for m in chunk], dtype=np.int64), cases, simulator,
                                   per_state, log_weight))
    results = list(map(score_task, tasks))
    aic = [np.empty(len(m)) for m in grid.models]
    div = [np.empty(len(m), dtype=bool) for m in grid.models]
    err = [np.empty((len(m), len(eval_cases[f]))) for f, m in enumerate(grid.models)]
    for r in results:
        sl = slice(r.start, r.start + len(r.aic_hat))
        aic[r.fold][sl], div[r.fold][sl], err[r.fold][sl] = r.aic_hat, r.diverged, r.errors
    return ModelScores(eval_ids=tuple(tuple(c.case_id for c in ec) for ec in eval_cases),
                       aic_hat=tuple(aic), diverged=tuple(div), errors=tuple(err))


# ------------------------------------------------------------------------------------------- tables
def support_string(terms: Sequence[str], mask: ArrayLike) -> str:
    """Term names of a support joined by ``" + "``; ``"0"`` for an empty support."""
    names = [t for t, m in zip(terms, np.asarray(mask, dtype=bool), strict=True) if m]
    return " + ".join(names) if names else "0"


def grid_table(grid: GridResult, scores: ModelScores) -> pd.DataFrame:
    """The tidy grid table: one row per (grid point, fold).

    Columns: normalize, threshold_CL, threshold_CM, alpha, fold, support_CL, support_CM, d, aic_hat,
    delta_aic (AIC-hat minus the fold's minimum; evaluation sets differ between folds), diverged,
    converged, and ``eval_error:<case_id>`` (int |x - x_hat|^2 dt / int |x|^2 dt; NaN for a case not in
    that fold's evaluation set).
    """
    all_eval = [cid for ids in scores.eval_ids for cid in ids]
    all_eval = list(dict.fromkeys(all_eval))
    frames = []
    for f, models in enumerate(grid.models):
        idx = grid.model_index[f]
        sup_cl = [support_string(grid.terms, m.support[0]) for m in models]
        sup_cm = [support_string(grid.terms, m.support[1]) for m in models]
        d = np.array([m.d for m in models], dtype=np.int64)
        aic = scores.aic_hat[f]
        df = grid.points[["normalize", "threshold_CL", "threshold_CM", "alpha"]].copy()
        df["fold"] = f
        df["support_CL"] = np.asarray(sup_cl, dtype=object)[idx]
        df["support_CM"] = np.asarray(sup_cm, dtype=object)[idx]
        df["d"] = d[idx]
        df["aic_hat"] = aic[idx]
        df["delta_aic"] = delta_aic(aic)[idx]
        df["diverged"] = scores.diverged[f][idx]
        df["converged"] = grid.converged[f]
        for cid in all_eval:
            if cid in scores.eval_ids[f]:
                df[f"eval_error:{cid}"] = scores.errors[f][idx, scores.eval_ids[f].index(cid)]
            else:
                df[f"eval_error:{cid}"] = np.nan
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def summary_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per grid point: mean AIC-hat over folds (+inf if any fold diverged), mean d, any diverged, and
    delta_mean_aic; in the grid's point order."""
    keys = ["normalize", "threshold_CL", "threshold_CM", "alpha"]
    grp = table.groupby(keys, sort=False)
    out = grp.agg(mean_aic_hat=("aic_hat", "mean"), mean_d=("d", "mean"), diverged=("diverged", "any"),
                  n_folds=("fold", "nunique")).reset_index()
    out.loc[out["diverged"], "mean_aic_hat"] = np.inf
    out["delta_mean_aic"] = delta_aic(out["mean_aic_hat"].to_numpy())
    return out


# ---------------------------------------------------------------------------------------- selection
@dataclass(frozen=True)
class SelectedModel:
    """A selected gust-load model: coefficients (2, n_terms) of d[dC_L, dC_M]/dt over ``terms``."""

    terms: tuple[str, ...]
    coefficients: NDArray[np.float64]
    support: NDArray[np.bool_]
    hyperparameters: dict[str, Any]
    metadata: dict[str, Any]

    @property
    def d(self) -> int:
        return int(self.support.sum())

    def to_dict(self) -> dict[str, Any]:
        """JSON-able: non-zero coefficients per equation ``{"CL": {term: value}, "CM": {...}}`` + metadata."""
        eqs = {e: {t: float(c) for t, c, s in zip(self.terms, self.coefficients[i], self.support[i],
                                                  strict=True) if s}
               for i, e in enumerate(EQUATIONS)}
        return {"states": ["dCL", "dCM"], "terms": list(self.terms), "equations": eqs, "d": self.d,
                "hyperparameters": dict(self.hyperparameters), "metadata": dict(self.metadata)}


def best_point(summary: pd.DataFrame) -> pd.Series:
    """The row of ``summary`` with the lowest mean AIC-hat (ties: see the module docstring)."""
    finite = np.isfinite(summary["mean_aic_hat"].to_numpy())
    if not finite.any():
        raise AllDivergedError("every grid point diverged in at least one fold: no model to select")
    s = summary[finite]
    order = np.lexsort((~s["normalize"].to_numpy(), -s["alpha"].to_numpy(), -s["threshold_CM"].to_numpy(),
                        -s["threshold_CL"].to_numpy(), s["mean_d"].to_numpy(), s["mean_aic_hat"].to_numpy()))
    return s.iloc[order[0]]


def select_min_aic(
    summary: pd.DataFrame, terms: Sequence[str], all_cases: LsqData, *, max_iter: int = 20
) -> SelectedModel:
    """The min-mean-AIC-hat hyperparameters, refit with STLSQ on ALL cases (``all_cases``)."""
    row = best_point(summary)
    g, b = all_cases.gram
    res = stlsq_gram(g, b, [row["threshold_CL"], row["threshold_CM"]], float(row["alpha"]),
                     normalize_columns=bool(row["normalize"]), max_iter=max_iter, lsq=all_cases)
    hyper = {"normalize_columns": bool(row["normalize"]), "alpha": float(row["alpha"]),
             "threshold_CL": float(row["threshold_CL"]), "threshold_CM": float(row["threshold_CM"]),
             "max_iter": max_iter, "unbias": True}
    meta = {"selection": "lowest mean AIC-hat over the cross-validation folds (Eq. 11)",
            "refit": "STLSQ with these hyperparameters refit on all cases (not a fold's model)",
            "mean_aic_hat": float(row["mean_aic_hat"]), "mean_d_over_folds": float(row["mean_d"]),
            "converged": bool(res.converged.all())}
    return SelectedModel(tuple(terms), res.coefficients, res.support, hyper, meta)


def overfit_model(terms: Sequence[str], all_cases: LsqData) -> SelectedModel:
    """The model using every candidate term: plain least squares on all cases (the paper's Eq. 16)."""
    g, b = all_cases.gram
    coef = least_squares_gram(g, b, lsq=all_cases)
    return SelectedModel(tuple(terms), coef, np.ones_like(coef, dtype=bool), {"method": "least squares"},
                         {"selection": "every candidate term (overfit reference, plain least squares)",
                          "refit": "least squares on all cases"})


# ------------------------------------------------------------------------------------------- driver
@dataclass(frozen=True)
class GridOutcome:
    table: pd.DataFrame
    summary: pd.DataFrame
    min_aic: SelectedModel
    overfit: SelectedModel
    grid: GridResult
    scores: ModelScores


def sindy_grid(
    features: Mapping[str, tuple[ArrayLike, ArrayLike]],
    folds: Sequence[Fold],
    eval_cases: Mapping[str, EvalCase],
    terms: Sequence[str],
    thresholds: ArrayLike,
    alphas: ArrayLike,
    simulator: Simulator,
    *,
    normalize: Sequence[bool] = (False, True),
    per_equation: bool = True,
    max_iter: int = 20,
    map: Callable[..., Iterable[ChunkScores]] = map,  # noqa: A002
    chunk_size: int = 256,
    per_sample: bool = True,
    per_state: bool = False,
    log_weight: float = 2.0,
) -> GridOutcome:
    """The whole sindy-grid computation.

    ``features``: ``{case_id: (Theta (n_t, n_terms), Y (n_t, 2) = [dC_L/dt, dC_M/dt])}`` for every case;
    ``eval_cases``: ``{case_id: EvalCase}`` for (at least) every case in some fold's evaluation set.
    The min-AIC model is refit on all cases of ``features`` (in sorted case-id order).

    ``per_sample`` (default): each fold's least-squares data is scaled by 1/sqrt(n_samples), i.e. STLSQ
    minimises the MEAN squared residual. Raw coefficients are unchanged, but the hyperparameters stop
    depending on how much data a fit sees: a normalized threshold applies to RMS-normalized columns
    (pysindy's 2-norm normalization divided by sqrt(n)) and alpha weighs against the per-sample Gram.
    Without it, the refit on ALL cases (more samples than any fold's training set, so larger 2-norms)
    keeps terms that the same normalized threshold removed in every fold. Every fit is still exactly
    ``pysindy.STLSQ`` on the data scaled by 1/sqrt(n_samples).
    """
    data = case_lsq(features)

    def fold_data_of(ids: Sequence[str]) -> LsqData:
        lsq = fold_lsq(data, ids)
        if not per_sample:
            return lsq
        n = sum(np.asarray(features[c][0]).shape[0] for c in ids)
        return LsqData(lsq.factor / np.sqrt(n), lsq.n_terms)

    fold_data = [fold_data_of(fold.train) for fold in folds]
    grid = stlsq_grid(fold_data, terms, thresholds, alphas, normalize=normalize, per_equation=per_equation,
                      max_iter=max_iter)
    scores = score_supports(grid, [[eval_cases[c] for c in fold.eval] for fold in folds], simulator,
                            map=map, chunk_size=chunk_size, per_state=per_state,
                            log_weight=log_weight)
    table = grid_table(grid, scores)
    summary = summary_table(table)
    all_cases = fold_data_of(sorted(features))
    return GridOutcome(table, summary, select_min_aic(summary, terms, all_cases, max_iter=max_iter),
                       overfit_model(terms, all_cases), grid, scores)


__all__ = [
    "EQUATIONS", "AllDivergedError", "ChunkScores", "CoupledRomSimulator", "EvalCase", "GridModel",
    "GridOutcome", "GridResult", "ModelScores", "ScoreTask", "SelectedModel", "Simulator", "best_point",
    "case_lsq", "fold_lsq", "grid_points", "grid_table", "overfit_model", "score_supports",
    "score_task", "select_min_aic", "sindy_grid", "stlsq_grid", "summary_table", "support_string",
]
