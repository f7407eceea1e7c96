"""Model selection over the scored STLSQ grid (paper section III.A): the tidy tables, the minimum-AIC-hat
model refit on ALL cases, the overfit model, and :func:`sindy_grid`, which runs the whole chain.

Ties in mean AIC-hat (equal supports in every fold give equal models) are broken deterministically:
smaller mean d, then larger threshold_CL, larger threshold_CM, larger alpha_CL, larger alpha_CM, normalize True
before False.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray

from svgpipe.ident.sindy.admissibility import REASONS
from svgpipe.ident.sindy.conditioning import column_conditions
from svgpipe.ident.sindy.criteria import delta_aic
from svgpipe.ident.sindy.folds import Fold
from svgpipe.ident.sindy.grid import (
    EQUATIONS,
    POINT_KEYS,
    GridResult,
    case_lsq,
    equation_alphas,
    fold_lsq,
    stlsq_grid,
)
from svgpipe.ident.sindy.parsimony import (
    PARSIMONY_RULES,
    feedback_counts,
    log_weights,
    one_se_order,
    sparser_than_minimum,
)
from svgpipe.ident.sindy.refit_consistency import MAX_PASSES, refit_departures
from svgpipe.ident.sindy.scores import complete_scores, score_supports
from svgpipe.ident.sindy.scoring import ChunkScores, ModelScores
from svgpipe.ident.sindy.simulator import EvalCase, Simulator
from svgpipe.ident.sindy.stlsq import LsqData, least_squares_gram, stlsq_gram


class AllDivergedError(ValueError):
    """Every grid point has an infinite mean AIC-hat (all models diverged in some fold)."""


def support_string(terms: Sequence[str], mask: ArrayLike) -> str:
    """Term names of a support joined by ``" + "``; ``"0"`` for an empty support."""
    names = [t for t, m in zip(terms, np.asarray(mask, dtype=bool), strict=True) if m]
    return " + ".join(names) if names else "0"


def grid_table(grid: GridResult, scores: ModelScores, reasons: Sequence[NDArray] | None = None) -> pd.DataFrame:
    """The tidy grid table: one row per (grid point, fold).

    Columns: normalize, threshold_CL, threshold_CM, alpha_CL, alpha_CM, fold, support_CL, support_CM, d, aic_hat,
    delta_aic (AIC-hat minus the fold's minimum; evaluation sets differ between folds), diverged,
    converged, scoring ("nonlinear": simulated in the coupled ROM; "screened": a model that cannot win,
    shown with its linear-part AIC-hat, raised to its lower bound where that is higher, see
    :mod:`svgpipe.ident.sindy.scoring`), inadmissible (``reasons[f]``, indices into
    :data:`svgpipe.ident.sindy.admissibility.REASONS`: "" or why the model's linear ROM was not admitted; such a
    model is diverged), and ``eval_error:<case_id>`` (int |x - x_hat|^2 dt / int |x|^2 dt;
    NaN for a case not in that fold's evaluation set).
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
        df = grid.points[["normalize", "threshold_CL", "threshold_CM", "alpha_CL", "alpha_CM"]].copy()
        df["fold"] = f
        df["support_CL"] = np.asarray(sup_cl, dtype=object)[idx]
        df["support_CM"] = np.asarray(sup_cm, dtype=object)[idx]
        df["d"] = d[idx]
        df["aic_hat"] = aic[idx]
        df["delta_aic"] = delta_aic(aic)[idx]
        df["diverged"] = scores.diverged[f][idx]
        df["converged"] = grid.converged[f]
        complete = np.ones(len(models), dtype=bool) if scores.complete is None else scores.complete[f]
        df["scoring"] = np.where(complete, "nonlinear", "screened")[idx]
        why = np.zeros(len(models), dtype=np.int64) if reasons is None else np.asarray(reasons[f])
        df["inadmissible"] = np.asarray(REASONS, dtype=object)[why][idx]
        for cid in all_eval:
            if cid in scores.eval_ids[f]:
                df[f"eval_error:{cid}"] = scores.errors[f][idx, scores.eval_ids[f].index(cid)]
            else:
                df[f"eval_error:{cid}"] = np.nan
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def summary_table(table: pd.DataFrame) -> pd.DataFrame:
    """Per grid point: mean AIC-hat over folds (+inf if any fold diverged), mean d, any diverged, scoring
    ("nonlinear" when every fold's model was simulated nonlinearly, else "screened"), delta_mean_aic and
    reason ("" for a scored point; "rhp-pole" / "fast-pole" when a fold's model was inadmissible, see
    :mod:`svgpipe.ident.sindy.admissibility`; "diverged" when one diverged in the coupled ROM); in the grid's point
    order."""
    keys = list(POINT_KEYS)
    table = table.assign(_nl=table["scoring"] == "nonlinear") if "scoring" in table else table.assign(_nl=True)
    grp = table.groupby(keys, sort=False)
    out = grp.agg(mean_aic_hat=("aic_hat", "mean"), mean_d=("d", "mean"), diverged=("diverged", "any"),
                  n_folds=("fold", "nunique"), _nl=("_nl", "all")).reset_index()
    out["scoring"] = np.where(out.pop("_nl").to_numpy(dtype=bool), "nonlinear", "screened")
    out.loc[out["diverged"], "mean_aic_hat"] = np.inf
    out["delta_mean_aic"] = delta_aic(out["mean_aic_hat"].to_numpy())
    why = (table["inadmissible"] if "inadmissible" in table else pd.Series("", index=table.index)).astype(str)
    first = why.where(why != "").groupby([table[k] for k in keys], sort=False).first()
    reason = first.reindex(pd.MultiIndex.from_frame(out[keys])).fillna("").to_numpy(dtype=object)
    out["reason"] = np.where(reason != "", reason, np.where(out["diverged"], "diverged", ""))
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


def ranked_points(summary: pd.DataFrame) -> pd.DataFrame:
    """The usable rows of ``summary`` (finite or -inf mean AIC-hat), best first (ties: module docstring)."""
    aic = summary["mean_aic_hat"].to_numpy()
    usable = ~(np.isnan(aic) | np.isposinf(aic))  # -inf: the simulations match the data exactly, the best there is
    if not usable.any():
        why = summary["reason"].astype(str).value_counts().sort_index() if "reason" in summary else None
        counts = "" if why is None else " (" + ", ".join(f"{r or 'scored'} {n}" for r, n in why.items()) + ")"
        raise AllDivergedError(f"every grid point diverged or was not admitted in at least one fold{counts}: "
                               "no model to select")
    s = summary[usable]
    order = np.lexsort((~s["normalize"].to_numpy(), -s["alpha_CM"].to_numpy(), -s["alpha_CL"].to_numpy(),
                        -s["threshold_CM"].to_numpy(),
                        -s["threshold_CL"].to_numpy(), s["mean_d"].to_numpy(), s["mean_aic_hat"].to_numpy()))
    return s.iloc[order]


def best_point(summary: pd.DataFrame) -> pd.Series:
    """The row of ``summary`` with the lowest mean AIC-hat (ties: see the module docstring)."""
    return ranked_points(summary).iloc[0]


def select_min_aic(
    summary: pd.DataFrame, terms: Sequence[str], all_cases: LsqData, *, max_iter: int = 20,
    inadmissible: Callable[[NDArray], NDArray] | None = None,
    ranked: pd.DataFrame | None = None, rule: Mapping[str, Any] | None = None,
    fold_supports: Callable[[int], Sequence[NDArray]] | None = None,
) -> SelectedModel:
    """The min-mean-AIC-hat hyperparameters, refit with STLSQ on ALL cases (``all_cases``).

    ``ranked``: the usable points in the order to try (default :func:`ranked_points`; the one-standard-error
    rule's order, :mod:`svgpipe.ident.sindy.parsimony`, with its note ``rule``).

    ``inadmissible(coefficients (n, 2, n_terms)) -> reason indices`` (the simulator's): a refit whose linear
    ROM is inadmissible (:mod:`svgpipe.ident.sindy.admissibility`) although the folds' models were not gives way to
    the next grid point; the points passed over are in the metadata (``passed_over``).

    ``fold_supports(point) -> the folds' supports`` (each (2, n_terms) bool; ``point`` the summary's index): a refit
    that leaves its folds' supports (:mod:`svgpipe.ident.sindy.refit_consistency`: a term every fold's model has
    dropped, or one none has added) is not the model the criterion scored and gives way to the next point too
    (reason ``refit-support``); when none of the first :data:`~svgpipe.ident.sindy.refit_consistency.MAX_PASSES`
    admissible points' refits is consistent, the first admissible one is kept (``refit_support`` in the metadata
    says so)."""
    passed: list[dict[str, Any]] = []
    first: tuple[Any, Any, dict[str, Any], dict[str, Any]] | None = None
    for point, row in (ranked_points(summary) if ranked is None else ranked).iterrows():
        g, b = all_cases.gram
        res = stlsq_gram(g, b, [row["threshold_CL"], row["threshold_CM"]], [row["alpha_CL"], row["alpha_CM"]],
                         normalize_columns=bool(row["normalize"]), max_iter=max_iter, lsq=all_cases)
        why = 0 if inadmissible is None else int(inadmissible((res.coefficients * res.support)[None])[0])
        hyper = {"normalize_columns": bool(row["normalize"]), "alpha_CL": float(row["alpha_CL"]),
                 "alpha_CM": float(row["alpha_CM"]), "threshold_CL": float(row["threshold_CL"]),
                 "threshold_CM": float(row["threshold_CM"]), "max_iter": max_iter, "unbias": True}
        if why:
            passed.append(hyper | {"reason": REASONS[why]})
            continue
        departs = {} if fold_supports is None else refit_departures(res.support, fold_supports(point), terms)
        if departs and sum(p.get("reason") == "refit-support" for p in passed) >= MAX_PASSES:
            break
        if departs:
            if first is None:
                first = (row, res, hyper, departs)
            passed.append(hyper | {"reason": "refit-support", "refit_vs_folds": departs})
            continue
        return _selected(row, res, hyper, terms, all_cases, rule, passed)
    if first is not None:  # no consistent refit among the points tried: the best-ranked admissible one
        row, res, hyper, departs = first
        kept = passed[:next(i for i, p in enumerate(passed) if p.get("reason") == "refit-support")]
        model = _selected(row, res, hyper, terms, all_cases, rule, kept)
        model.metadata["refit_support"] = {"consistent": False, "refit_vs_folds": departs,
                                           "note": f"none of the first {MAX_PASSES} admissible grid points' refits "
                                                   "on all cases had its folds' support: the best-ranked one is kept"}
        return model
    raise AllDivergedError("the refit on all cases is inadmissible at every usable grid point: no model to select")


def _selected(row: pd.Series, res: Any, hyper: dict[str, Any], terms: Sequence[str], all_cases: LsqData,
              rule: Mapping[str, Any] | None, passed: list[dict[str, Any]]) -> SelectedModel:
    """The :class:`SelectedModel` of a grid point's refit on all cases (``res``: its STLSQ result)."""
    how = {"one-se": "the sparsest grid point within one standard error (paired over the evaluation cases) of "
                     "the lowest mean criterion over the cross-validation folds",
           "one-se-feedback": "among the grid points within one standard error (paired over the evaluation "
                              "cases) of the lowest mean criterion over the folds, the fewest load-feedback "
                              "terms, then the lowest criterion"}.get((rule or {}).get("rule", ""),
                                                                     "lowest mean AIC-hat over the "
                                                                     "cross-validation folds (Eq. 11)")
    meta = {"selection": how,
            "refit": "STLSQ with these hyperparameters refit on all cases (not a fold's model)",
            "mean_aic_hat": float(row["mean_aic_hat"]), "mean_d_over_folds": float(row["mean_d"]),
            "converged": bool(res.converged.all()),
            "column_condition": dict(zip(EQUATIONS, column_conditions(all_cases, res.support), strict=True))}
    if passed:
        meta["passed_over"] = passed
    if rule:
        meta["parsimony"] = dict(rule)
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
    case_data: Mapping[str, LsqData] | None = None
    """per case the least-squares factor (the grid's; bagging reuses it) and its sample count"""
    case_rows: Mapping[str, int] | None = None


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
    per_equation_alpha: bool = False,
    max_iter: int = 20,
    map: Callable[..., Iterable[ChunkScores]] = map,  # noqa: A002
    chunk_size: int = 256,
    per_sample: bool = True,
    per_state: bool = False,
    log_weight: float = 2.0,
    criterion: str = "eq11",
    screening: bool | None = None,
    parsimony: str = "min",
    refit_check: bool = True,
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

    ``screening``: screened scoring (only the models that can win are simulated nonlinearly; the same
    selection) or full scoring, see :func:`~svgpipe.ident.sindy.scores.score_supports`.
    ``per_equation_alpha``: also the points with one alpha per equation (:func:`~svgpipe.ident.sindy.grid.stlsq_grid`;
    the refit on all cases is part of a setting's class).
    ``parsimony``: ``min`` (the lowest mean criterion) or ``one-se`` (:mod:`svgpipe.ident.sindy.parsimony`).
    ``refit_check``: a point whose refit on all cases leaves its folds' supports gives way to the next
    (:func:`select_min_aic`, :mod:`svgpipe.ident.sindy.refit_consistency`); False: the paper's refit as it comes.
    """
    if parsimony not in PARSIMONY_RULES:
        raise ValueError(f"unknown parsimony rule {parsimony!r}; use one of {', '.join(PARSIMONY_RULES)}")
    data = case_lsq(features)

    def fold_data_of(ids: Sequence[str]) -> LsqData:
        lsq = fold_lsq(data, ids)
        if not per_sample:
            return lsq
        n = sum(np.asarray(features[c][0]).shape[0] for c in ids)
        return LsqData(lsq.factor / np.sqrt(n), lsq.n_terms)

    fold_data = [fold_data_of(fold.train) for fold in folds]
    all_cases = fold_data_of(sorted(features))
    grid = stlsq_grid(fold_data, terms, thresholds, alphas, normalize=normalize, per_equation=per_equation,
                      per_equation_alpha=per_equation_alpha, refit=all_cases, max_iter=max_iter)
    evals = [[eval_cases[c] for c in fold.eval] for fold in folds]
    opts = {"map": map, "chunk_size": chunk_size, "per_state": per_state, "log_weight": log_weight,
            "criterion": criterion}
    scores = score_supports(grid, evals, simulator, screening=screening, **opts)
    check = getattr(simulator, "inadmissible", None)
    reasons = None if check is None else [check(np.stack([m.coefficients for m in ms])) if ms else
                                          np.zeros(0, dtype=np.int64) for ms in grid.models]
    table = grid_table(grid, scores, reasons)
    summary = summary_table(table)
    if parsimony != "min" and scores.complete is not None and not all(c.all() for c in scores.complete):
        # the one-SE rules may pick any point sparser than the minimum: the screen's skipped ones are simulated
        sparser = np.flatnonzero(sparser_than_minimum(summary, table, ranked_points(summary).iloc[:1], terms,
                                                      parsimony))
        scores = complete_scores(grid, scores, [grid.model_index[f, sparser] for f in range(grid.n_folds)], evals,
                                 simulator, **opts)
        table = grid_table(grid, scores, reasons)
        summary = summary_table(table)
    ranked, rule = None, None
    if parsimony in ("one-se", "one-se-feedback"):
        ranked = ranked_points(summary)
        floors = None if scores.stats is None else [float(np.mean(s[0, 2])) if len(s) else 0.0
                                                    for s in scores.stats]
        sparsity = feedback_counts(table, ranked, terms) if parsimony == "one-se-feedback" else None
        ranked, rule = one_se_order(ranked, table, log_weights(criterion, log_weight, scores.reference), floors,
                                    sparsity, parsimony)
    def fold_supports(point: int) -> list[NDArray]:
        return [grid.models[f][grid.model_index[f, point]].support for f in range(grid.n_folds)]

    return GridOutcome(table, summary, select_min_aic(summary, terms, all_cases, max_iter=max_iter,
                                                      inadmissible=check, ranked=ranked, rule=rule,
                                                      fold_supports=fold_supports if refit_check else None),
                       overfit_model(terms, all_cases), grid, scores, data,
                       {c: int(np.asarray(features[c][0]).shape[0]) for c in features})


# ------------------------------------------------------------------------------ the stage's tables
def artifact_tables(outcome: GridOutcome) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(grid table, per-point summary) in the report's vocabulary: ``threshold`` and ``alpha`` where the two
    equations share one (NaN otherwise), the support as text, ``delta_aic`` and ``d`` over folds, and the ``selected``
    point (the min-AIC model's hyperparameters)."""
    table = outcome.table.copy()
    same = table["threshold_CL"] == table["threshold_CM"]
    table["threshold"] = np.where(same, table["threshold_CL"], np.nan)
    table["alpha"] = np.where(table["alpha_CL"] == table["alpha_CM"], table["alpha_CL"], np.nan)
    table["support"] = "dCL: " + table["support_CL"] + " | dCM: " + table["support_CM"]
    summary = outcome.summary.drop(columns=[c for c in outcome.summary.columns if c.startswith("_")])
    summary["threshold"] = np.where(summary["threshold_CL"] == summary["threshold_CM"],
                                    summary["threshold_CL"], np.nan)
    summary["alpha"] = np.where(summary["alpha_CL"] == summary["alpha_CM"], summary["alpha_CL"], np.nan)
    summary = summary.rename(columns={"delta_mean_aic": "delta_aic", "mean_d": "d"})
    hyper = outcome.min_aic.hyperparameters
    a_cl, a_cm = equation_alphas(hyper)
    summary["selected"] = ((summary["normalize"] == hyper["normalize_columns"])
                           & (summary["alpha_CL"] == a_cl) & (summary["alpha_CM"] == a_cm)
                           & (summary["threshold_CL"] == hyper["threshold_CL"])
                           & (summary["threshold_CM"] == hyper["threshold_CM"]))
    return table, summary


def prediction_table(models: Mapping[str, SelectedModel], cases: Sequence[EvalCase],
                     x_dot: Mapping[str, NDArray[np.float64]], simulator: Simulator,
                     held_out: Sequence[str] = ()) -> tuple[pd.DataFrame, dict[str, dict[str, Any]]]:
    """Every selected model simulated (``simulator``, from zero initial condition) on every case, beside the
    measurement; and each model's per-case NRMSE of dC_L, dC_M.

    ``cases``: the measured [dC_L, dC_M] on t (s); ``x_dot[case_id]``: their measured time derivatives
    (n_t, 2), 1/s. The table is long: ``case_id, model ("measured" or a key of models), t, dCL, dCM, dCL_dot,
    dCM_dot, held_out`` (simulated derivatives by ``np.gradient``)."""
    from svgpipe.ident.metrics import nrmse

    coef = np.stack([m.coefficients * m.support for m in models.values()])
    xhat, _ = simulator(coef, cases)
    rows, per_case = [], {name: {} for name in models}
    for j, case in enumerate(cases):
        t, cid = case.t, case.case_id
        xd = x_dot[cid]
        rows.append(pd.DataFrame({"case_id": cid, "model": "measured", "t": t, "dCL": case.x[:, 0],
                                  "dCM": case.x[:, 1], "dCL_dot": xd[:, 0], "dCM_dot": xd[:, 1]}))
        for i, name in enumerate(models):
            cl, cm = xhat[j][i, :, 0], xhat[j][i, :, 1]
            rows.append(pd.DataFrame({"case_id": cid, "model": name, "t": t, "dCL": cl, "dCM": cm,
                                      "dCL_dot": np.gradient(cl, t), "dCM_dot": np.gradient(cm, t)}))
            per_case[name][cid] = {"dCL": nrmse(case.x[:, 0], cl), "dCM": nrmse(case.x[:, 1], cm),
                                   "held_out": cid in held_out}
    predictions = pd.concat(rows, ignore_index=True)
    predictions["held_out"] = predictions["case_id"].isin(list(held_out))
    return predictions, per_case



def divergence_summary(table: pd.DataFrame, terms: Sequence[str]) -> str | None:
    """Why models of the grid table diverged, in words (None when none did): how many diverged in the coupled ROM
    and which feedback terms of the state (``dCL``, ``dCM`` and terms built on them) were in their supports
    (models with neither diverged through the coupling with the structure, an aeroelastic instability of the
    coupled ROM); and, named apart, how many were not admitted (``inadmissible``: never simulated, their linear
    ROM has an inadmissible pole, :mod:`svgpipe.ident.sindy.admissibility`). Both are scored +inf."""
    reasons = (table["inadmissible"].astype(str) if "inadmissible" in table
               else pd.Series("", index=table.index))
    refused = reasons[table["diverged"] & (reasons != "")].value_counts().sort_index()
    diverged = table[table["diverged"] & (reasons == "")]
    if diverged.empty and not len(refused):
        return None
    parts_out = []
    if not diverged.empty:
        supports = (diverged["support_CL"] + " + " + diverged["support_CM"]).str.split(" + ", regex=False)
        feedback = [t for t in terms if "dCL" in t or "dCM" in t]
        counts = {t: int(supports.map(lambda s, t=t: t in s).sum()) for t in feedback}
        with_feedback = int(supports.map(lambda s: any(t in s for t in feedback)).sum())
        parts = [f"{t} in {n}" for t, n in counts.items() if n]
        why = (f"{with_feedback} have state-feedback terms in their support ({', '.join(parts)})" if with_feedback
               else "none has a state-feedback term")
        rest = len(diverged) - with_feedback
        if rest:
            why += f"; {rest} diverged through the coupling with the structure"
        parts_out.append(f"{len(diverged)} of {len(table)} (grid point, fold) models diverged in the coupled ROM: "
                         f"{why}")
    if len(refused):
        parts_out.append(f"{int(refused.sum())} of {len(table)} (grid point, fold) models were not admitted (not "
                         "simulated: their linear ROM has an inadmissible pole: "
                         + ", ".join(f"{r} {n}" for r, n in refused.items()) + ")")
    return "; ".join(parts_out) + " (AIC-hat = +inf, kept in the grid table)"
