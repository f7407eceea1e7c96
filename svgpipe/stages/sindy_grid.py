"""Stage ``sindy-grid``: the cross-validated STLSQ grid scored by AIC-hat (paper section III.A).

For every grid point (normalize_columns, threshold and alpha per equation) and every fold, STLSQ
with an unbiased refit is fitted on the fold's training cases (one Gram matrix per fold, the fast
path of :mod:`svgpipe.ident.sindy.stlsq`, equal to ``pysindy.STLSQ``), each distinct model is simulated
once in the coupled structural-aerodynamic ROM from zero initial condition on the fold's
evaluation cases, and scored with AIC-hat (Eq. 11; or ``criterion``). The hyperparameters chosen by
``parsimony`` (default ``one-se-feedback``: the lowest mean criterion over folds unless a point within one
standard error of it has fewer load-feedback terms, :mod:`svgpipe.ident.sindy.parsimony`) are refit on all cases
(``models/gust_min_aic.json``); the model using every candidate term is plain least squares
(``models/gust_overfit.json``).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Literal

import numpy as np
from pydantic import Field, model_validator

from svgpipe.errors import InputError
from svgpipe.ident.sindy.admissibility import pole_summary
from svgpipe.ident.sindy.conditioning import COND_WARN
from svgpipe.ident.sindy.criterion_registry import CriterionName
from svgpipe.ident.sindy.folds import stratified_case_folds
from svgpipe.ident.sindy.indicial_fit import reselect_with_fitted_indicial
from svgpipe.ident.sindy.library import TARGETS
from svgpipe.ident.sindy.selection import (
    AllDivergedError,
    SelectedModel,
    artifact_tables,
    divergence_summary,
    prediction_table,
    sindy_grid,
)
from svgpipe.ident.sindy.simulator import CoupledRomSimulator, EvalCase
from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES, IndicialFunction
from svgpipe.physics.rom_types import GustModel
from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.stages.common import eval_case, iter_cases, jsonable
from svgpipe.stages.settings import reference_of, reference_settings, structure_of


class GridAxis(Params):
    """A hyperparameter axis: ``{logspace: [start, stop, num]}`` (powers of ten) or ``{values: [...]}``."""

    logspace: tuple[float, float, int] | None = None
    values: list[float] | None = None

    @model_validator(mode="before")
    @classmethod
    def _list_shorthand(cls, value: Any) -> Any:
        return {"values": value} if isinstance(value, list | tuple) else value

    @model_validator(mode="after")
    def _one_of(self) -> GridAxis:
        if (self.logspace is None) == (self.values is None):
            raise ValueError("give exactly one of logspace: [start, stop, num] or values: [...]")
        if self.logspace is not None and self.logspace[2] < 1:
            raise ValueError("logspace needs num >= 1")
        if self.values is not None and (not self.values or min(self.values) < 0):
            raise ValueError("values must be a non-empty list of non-negative numbers")
        return self

    def array(self) -> np.ndarray:
        if self.logspace is not None:
            start, stop, num = self.logspace
            return np.logspace(start, stop, int(num))
        return np.asarray(self.values, dtype=float)


class SindyGridParams(Params):
    """Config section ``sindy-grid``."""

    threshold: GridAxis = Field(default_factory=lambda: GridAxis(logspace=(-4, 1, 26)))
    alpha: GridAxis = Field(default_factory=lambda: GridAxis(logspace=(-8, 0, 17)))
    normalize_columns: list[bool] = Field(default_factory=lambda: [False, True])
    per_equation: bool = True
    """also fit each equation with its own threshold (the grid spans threshold_CL x threshold_CM)"""
    per_equation_alpha: bool = True
    """also fit each equation with its own alpha (with per_equation; the grid adds one point per pair of the
    equations' (threshold, alpha) settings that differ in a fold's or the refit's support, see
    svgpipe.ident.sindy.grid)"""
    folds: int = Field(2, ge=1)
    eval_fraction: float = Field(0.13, gt=0, lt=1)
    k_split: float = 0.4
    max_iter: int = Field(20, ge=1)
    chunk_size: int = Field(64, ge=1)
    """distinct models per simulation work item (what the executor maps)"""
    holdout: list[str] = Field(default_factory=list)
    """gust case ids kept out of the folds and of the final refit: predicted only, to validate the models"""
    criterion: CriterionName = "bic-eff"
    """eq11: AIC-hat as printed (with aic_errors / aic_log_weight); aic-eff, aicc-eff, bic-eff: per state,
    the log term weighted by the effective number of independent samples of the residual (see
    svgpipe.ident.sindy.criteria)"""
    aic_errors: Literal["joint", "per-state"] = "joint"
    """joint: Eq. 11 as printed (state errors summed, then normalized); per-state: each state normalized
    by its own energy, so a small dC_M counts as much as dC_L (see svgpipe.ident.sindy.criteria)"""
    aic_log_weight: float = Field(2.0, gt=0)
    """AIC-hat = w ln(mean relative error) + 2 d; w = 2 is Eq. 11. A larger w (an effective number of
    independent samples) admits terms that cut the error by less than a factor e (a dense truth)"""
    per_sample: bool = True
    """fit the mean squared residual, so thresholds and alpha mean the same for a fold and for the
    refit on all cases (see svgpipe.ident.sindy.grid.sindy_grid)"""
    scoring: Literal["screened", "full"] = "screened"
    """screened: every model scored with the linear part of the ROM, only those that can still win simulated
    nonlinearly (same selection, same AIC-hat for them); full: every model simulated nonlinearly
    (see svgpipe.ident.sindy.scoring)"""

    parsimony: Literal["min", "one-se", "one-se-feedback"] = "one-se-feedback"
    """one-se-feedback (default): among the grid points within one standard error (paired over the evaluation cases)
    of the lowest mean criterion, the fewest load-feedback terms, then the lowest criterion (the minimum itself
    when it has none); min: the lowest mean criterion; one-se: the sparsest point within one SE
    (svgpipe.ident.sindy.parsimony; README "Parsimony under model-form error")"""

    refit_check: bool = True
    """a grid point whose refit on all cases leaves its folds' supports (drops a term every fold's model has, or
    adds one none has: not the model the criterion scored) gives way to the next point, as an inadmissible refit
    does (svgpipe.ident.sindy.refit_consistency); false: the paper's refit as it comes"""

    bags: int = Field(100, ge=0)
    """bagged refits over cases (case bootstrap, the selected hyperparameters; svgpipe.ident.sindy.bagging) for the
    min-AIC model's coefficient intervals, inclusion probabilities and prediction bands; 0: none"""
    uncertainty_level: float = Field(0.95, gt=0, lt=1)

    @model_validator(mode="after")
    def _eq11_options(self) -> SindyGridParams:
        if self.criterion != "eq11" and (self.aic_errors != "joint" or self.aic_log_weight != 2.0):
            raise ValueError(f"aic_errors and aic_log_weight are options of criterion eq11, not {self.criterion}")
        return self


def _model_file(model: SelectedModel, ctx: StageContext, metadata: dict[str, Any],
                wagner: IndicialFunction = WAGNER_JONES,
                kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS, uncertainty: dict | None = None) -> dict[str, Any]:
    settings = reference_settings(ctx.globals)
    gm = GustModelFile(
        model=GustModel(model.terms, model.coefficients * model.support),
        reference=settings.reference,
        cm_about=settings.elastic_axis,
        reference_given=tuple(sorted(settings.model_fields_set)),
        structure=structure_of(ctx.globals).structure,
        wagner=wagner,
        kuessner=kuessner,
        mode=structure_of(ctx.globals).mode,
        metadata=metadata,
        uncertainty=uncertainty,
    )
    return gust_model_to_dict(gm)


def admissibility_note(model: SelectedModel, simulator: CoupledRomSimulator, ctx: StageContext
                       ) -> tuple[dict[str, Any], CoupledRomSimulator]:
    """The selected model's poles against the bounds (:mod:`svgpipe.ident.sindy.admissibility`) and the condition of
    its equilibrated columns (:mod:`svgpipe.ident.sindy.conditioning`; a warning above COND_WARN); and the simulator
    without the check (the predictions show every model, the overfit one too)."""
    bounds = simulator.pole_bounds()
    growth, fastest = pole_summary(simulator.terms, model.coefficients * model.support, simulator.rom_kwargs,
                                   simulator.structure, simulator.ref)
    cond = model.metadata.get("column_condition", {})
    bad = {e: c for e, c in cond.items() if c > COND_WARN}
    if bad:
        ctx.warn("the selected model's library columns are nearly collinear: condition "
                 + ", ".join(f"{e} {c:.3g}" for e, c in bad.items())
                 + f" (> {COND_WARN:g}); its coefficients trade off against each other")
    scored = simulator.rom_kwargs.get("scored", ("dCL", "dCM"))  # lift-only data: dC_M is not identified
    empty = [f"{n}'" for n, row in zip(("dCL", "dCM"), model.support, strict=True) if n in scored and not np.any(row)]
    if empty:
        ctx.warn(f"the selected model has no term in {', '.join(empty)}: it predicts those loads as zero (relative "
                 "error 1 on every case), which no model of the grid beat in the coupled-ROM simulations; not a "
                 "model of the data. Check structure.mode against how the data's wing moved (free, prescribed, "
                 "clamped) and the steady loads")
    return {**(bounds.as_dict() if bounds is not None else {}), "growth_rate": float(growth[0]),
            "fastest_pole": float(fastest[0]), "column_condition": cond, "column_condition_warn": COND_WARN,
            "passed_over": model.metadata.get("passed_over", [])}, replace(
        simulator, rom_kwargs={k: v for k, v in simulator.rom_kwargs.items() if k != "admissibility_dt"})


def _uncertainty(outcome: Any, params: SindyGridParams, case_ids: list[str], seed: int) -> dict[str, Any] | None:
    """The min-AIC model's bagged refits over cases (:mod:`svgpipe.ident.sindy.bagging`), or None."""
    if not params.bags or outcome.case_data is None:
        return None
    # lazy: bagging imports scipy.stats (~0.9 s of CPU), which a run that stops before this stage never needs
    from svgpipe.ident.sindy.bagging import bagged_coefficients, uncertainty_block

    m = outcome.min_aic
    stl, refits = bagged_coefficients(outcome.case_data, outcome.case_rows, case_ids, m.hyperparameters, m.support,
                                      n_bags=params.bags, seed=seed, per_sample=params.per_sample)
    return uncertainty_block(m.coefficients * m.support, stl, refits, level=params.uncertainty_level,
                             n_cases=len(case_ids))


def _checked_cases(inputs: dict[str, Any], params: SindyGridParams, mode: str, ctx: StageContext
                   ) -> tuple[list[str], list[str], bool]:
    """The library's cases, those fitted (the hold-out ones left out) and whether the data is lift-only (dC_M
    identically zero: the dC_L equation alone is scored, with a warning). InputError for an unknown hold-out case,
    or lift-only data of a free wing."""
    all_ids = list(inputs["library"]["cases"])
    for cid in params.holdout:
        if cid not in all_ids:
            raise InputError(f"holdout case '{cid}' is not one of the library's cases ({', '.join(all_ids)})",
                             key="sindy-grid.holdout")
    lift_only = "dCM" in inputs["derivatives"] and not np.any(inputs["derivatives"]["dCM"].to_numpy(dtype=float))
    if lift_only and mode == "free":
        raise InputError("dC_M is identically zero (ingest.columns maps no CM: lift-only data): a free wing's "
                         "pitch equation (Eq. 1) is driven by C_M, so its gust model needs a CM column; with "
                         "structure.mode prescribed or clamped the dC_L equation is identified alone",
                         key="ingest.columns.CM")
    if lift_only:
        ctx.warn("lift-only data (no CM): the gust model's dC_L equation alone is identified and scored; its dC_M "
                 "equation is empty (dC_M is not modelled) and residuals, lti, lpv and control need a CM column")
    return all_ids, [c for c in all_ids if c not in params.holdout], lift_only


@stage(
    name="sindy-grid",
    inputs={
        "features": "library/features.parquet",
        "library": "library/library.json",
        "derivatives": "differentiate/derivatives.parquet",
        "cases": "ingest/cases.parquet",
    },
    outputs=(
        "grid.parquet",
        "scores.parquet",
        "predictions.parquet",
        "selection.json",
        "models:gust_min_aic.json",
        "models:gust_overfit.json",
    ),
    params=SindyGridParams,
    uses=("reference", "structure", "seed", "provenance"),
)
def sindy_grid_stage(inputs: dict[str, Any], params: SindyGridParams, ctx: StageContext) -> dict[str, Any]:
    """Cross-validated STLSQ grid scored by AIC-hat from coupled ROM simulations; min-AIC + overfit models."""
    ref = reference_of(ctx.globals)
    structure = structure_of(ctx.globals).structure
    mode = structure_of(ctx.globals).mode
    terms = list(inputs["library"]["terms"])
    all_ids, case_ids, lift_only = _checked_cases(inputs, params, mode, ctx)
    scored = ("dCL",) if lift_only else ("dCL", "dCM")
    cases = inputs["cases"].set_index("case_id").loc[case_ids]

    # the regression columns and targets of the library's formulation (derivative: the terms, dC'/dt;
    # integral: their running integrals, dC)
    columns = list(inputs["library"].get("columns", terms))
    targets = list(inputs["library"].get("targets", TARGETS))
    features = {cid: (rows[columns].to_numpy(dtype=float), rows[targets].to_numpy(dtype=float))
                for cid, rows in iter_cases(inputs["features"], case_ids)}
    measured = dict(iter_cases(inputs["derivatives"], all_ids))
    eval_cases = {cid: eval_case(cid, rows, mode, scored) for cid, rows in measured.items()}
    try:
        folds = stratified_case_folds(case_ids, cases["sign"].tolist(), cases["k"].tolist(), folds=params.folds,
                                      eval_fraction=params.eval_fraction, seed=int(ctx.globals.get("seed", 0)),
                                      k_split=params.k_split)
    except ValueError as exc:
        raise InputError(f"cannot build the cross-validation folds: {exc}", key="sindy-grid.folds") from None
    for i, fold in enumerate(folds):
        ctx.note(f"fold_{i}_eval", list(fold.eval))
    thresholds, alphas = params.threshold.array(), params.alpha.array()

    def run_grid(features: dict, simulator: CoupledRomSimulator) -> Any:
        try:
            return sindy_grid(features, folds, eval_cases, terms, thresholds, alphas, simulator,
                              normalize=tuple(params.normalize_columns), per_equation=params.per_equation,
                              per_equation_alpha=params.per_equation and params.per_equation_alpha,
                              max_iter=params.max_iter, map=lambda f, items, label="ROM simulations":
                              ctx.map(f, list(items), label=label),
                              chunk_size=params.chunk_size, per_sample=params.per_sample, parsimony=params.parsimony,
                              per_state=params.aic_errors == "per-state", log_weight=params.aic_log_weight,
                              criterion=params.criterion, screening=params.scoring == "screened",
                              refit_check=params.refit_check)
        except AllDivergedError as exc:
            raise InputError(str(exc), key="sindy-grid") from None

    dt = min(float(np.median(np.diff(eval_cases[c].t))) for c in case_ids)
    rom = {"mode": mode, "outputs": ("dCL", "dCM"), "admissibility_dt": dt,  # inadmissible poles: diverged
           **({"scored": scored} if lift_only else {})}
    simulator = CoupledRomSimulator(tuple(terms), structure, ref, rom)
    fit_fn = inputs["library"].get("indicial", {}).get("mode") == "fit"
    wagner, kuessner, outcome = WAGNER_JONES, KUESSNER_SEARS_SPARKS, None if fit_fn else run_grid(features, simulator)
    if fit_fn:
        signals = {c: {k: measured[c][k].to_numpy(dtype=float) for k in measured[c].columns if k != "case_id"}
                   for c in case_ids}
        refined = reselect_with_fitted_indicial(outcome, inputs["library"], signals, [eval_cases[c] for c in case_ids],
                                                terms, ref, structure, rom, run_grid, progress=ctx.progress)
        outcome, wagner, kuessner = refined.outcome, refined.fit.wagner, refined.fit.kuessner
        ctx.note("indicial_fit", refined.note)
        if not refined.fit.fitted:
            ctx.warn("library.indicial fit: the min-AIC model uses no Wagner or Kuessner term, nothing to fit")
        simulator = CoupledRomSimulator(tuple(terms), structure, ref, rom | {"wagner": wagner, "kuessner": kuessner})
    if lift_only:  # the predictions show both loads (dC_M: 0)
        simulator = CoupledRomSimulator(tuple(terms), structure, ref,
                                        {k: v for k, v in simulator.rom_kwargs.items() if k != "scored"})
    admissibility, simulator = admissibility_note(outcome.min_aic, simulator, ctx)  # then: every model shown
    uncertainty = _uncertainty(outcome, params, case_ids, int(ctx.globals.get("seed", 0)))
    ctx.note("grid_points", int(len(outcome.grid.points)))
    ctx.note("distinct_models_per_fold", n_distinct := [len(m) for m in outcome.grid.models])
    n_nonlinear = [int(c.sum()) for c in outcome.scores.complete or ()]
    ctx.note("models_simulated_nonlinearly_per_fold", n_nonlinear)
    n_div = int(outcome.table["diverged"].sum())
    ctx.note("inadmissible_models", n_inadm := int((outcome.table["inadmissible"] != "").sum()))
    why = divergence_summary(outcome.table, terms)
    if why:
        if params.scoring == "screened":
            why += "; a screened model's divergence is that of its linear part"
        ctx.warn(why)

    # -- predictions of both selected models on every case, and their per-case errors
    models = {"min_aic": outcome.min_aic, "overfit": outcome.overfit}
    shown = [EvalCase(cid, rows["t"].to_numpy(dtype=float), rows[["dCL", "dCM"]].to_numpy(dtype=float),
                      eval_cases[cid].forcing)
             for cid, rows in measured.items()]
    x_dot = {cid: rows[["dCL_dot", "dCM_dot"]].to_numpy(dtype=float) for cid, rows in measured.items()}
    predictions, per_case = prediction_table(models, shown, x_dot, simulator, params.holdout)
    table, summary = artifact_tables(outcome)
    hyper = outcome.min_aic.hyperparameters
    provenance = ctx.globals.get("provenance", {})
    common = {"data_hashes": provenance.get("inputs", {}), "config_hash": provenance.get("config_hash"),
              "svgpipe_version": provenance.get("svgpipe_version"), "cases": case_ids,
              "held_out": list(params.holdout), "lift_only": lift_only,
              "folds": [{"train": list(f.train), "eval": list(f.eval)} for f in folds]}
    best = summary[summary["selected"]].iloc[0]
    meta_min = {**common, **outcome.min_aic.metadata, "name": "gust_min_aic",
                "hyperparameters": hyper, "aic_hat": float(best["mean_aic_hat"]), "d": outcome.min_aic.d,
                "per_case_nrmse": per_case["min_aic"], "selected_by": f"parsimony {params.parsimony} over folds",
                "admissibility": admissibility}
    meta_over = {**common, **outcome.overfit.metadata, "name": "gust_overfit",
                 "hyperparameters": outcome.overfit.hyperparameters, "d": outcome.overfit.d,
                 "aic_hat": None, "per_case_nrmse": per_case["overfit"], "selected_by": "all candidate terms"}
    grid_axes = {"thresholds": thresholds.tolist(), "alphas": alphas.tolist(),
                 "normalize_columns": list(params.normalize_columns), "per_equation": params.per_equation,
                 "per_equation_alpha": params.per_equation and params.per_equation_alpha}
    selection = {
        "terms": terms, "grid": grid_axes, "folds": common["folds"],
        "grid_points": int(len(outcome.grid.points)), "distinct_models_per_fold": n_distinct,
        "scoring": params.scoring,
        "models_simulated_nonlinearly_per_fold": n_nonlinear,
        "diverged": n_div,
        "inadmissible": n_inadm,
        "min_aic": outcome.min_aic.to_dict() | {"aic_hat": float(best["mean_aic_hat"])},
        "overfit": outcome.overfit.to_dict(),
        "per_case_nrmse": per_case,
    }
    return {
        "grid.parquet": table,
        "scores.parquet": summary,
        "predictions.parquet": predictions,
        "selection.json": jsonable(selection),
        "models:gust_min_aic.json": jsonable(_model_file(outcome.min_aic, ctx, meta_min, wagner, kuessner,
                                                         uncertainty)),
        "models:gust_overfit.json": jsonable(_model_file(outcome.overfit, ctx, meta_over, wagner, kuessner)),
    }
