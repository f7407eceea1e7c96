"""Stage ``differentiate``: time derivatives of the loads, the motion and the gust, per case.

Writes ``derivatives.parquet`` with ``case_id, t, dCL, dCM, dCL_dot, dCM_dot, h, h_dot, h_ddot, theta,
theta_dot, theta_ddot, u_g, u_g_dot, theta_svg, theta_svg_dot`` (SI units, radians, per s). ``u_g_dot``
from ingest is kept where it is exact (Eq. 4 reconstruction); where ingest left it NaN (gust read from a
column) it is computed with the configured method. Numerics: :mod:`svgpipe.ident.signals.derivatives`.

Config section ``differentiate``: ``method`` (``savitzky-golay`` default with ``window`` (11) and
``order`` (3); ``finite-difference``; ``spectral`` with ``cutoff`` in Hz; ``pysindy:<Name>`` or
``derivative:<Name>`` with ``kwargs``; ``auto``). Second derivatives h'', theta'' come from the same local
fit / spectral filter (or the library's d=2), not from differencing a noisy first derivative.

``method: auto`` chooses the method by the model-selection criterion itself
(:mod:`svgpipe.ident.signals.differentiation_choice`): every candidate (``auto.candidates``, default
:func:`~svgpipe.ident.signals.differentiation_choice.default_candidates`, pruned by a noise estimate of the
signals the library differentiates) builds the library in ``auto.formulation``, fits a small
cross-validated STLSQ grid (``auto.threshold`` x ``auto.alpha``, both normalizations, per-equation
thresholds) and simulates its models in the coupled ROM; the candidate with the lowest mean ``auto.criterion``
wins. ``auto.formulation`` and ``auto.criterion`` should be those of ``library`` and ``sindy-grid`` (the
library stage warns when the formulation differs); ``auto.exclude`` keeps cases (e.g. the sindy-grid
holdout) out of the choice. The choice, every candidate's score, the pruned ones and the noise estimate
are in ``differentiate.json`` (``auto``) and the manifest notes.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import Field, model_validator

from svgpipe.errors import InputError
from svgpipe.ident.signals.derivatives import DerivativeMethod, parse_method, time_derivative
from svgpipe.ident.signals.differentiation_choice import (
    CandidateScore,
    DerivativeChoice,
    choose_derivative_method,
    default_candidates,
)
from svgpipe.ident.signals.series import uniform_dt
from svgpipe.ident.sindy.criterion_registry import CriterionName
from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.stages.settings import reference_of, structure_of

__all__ = ["DERIVATIVE_COLUMNS", "AutoParams", "DifferentiateParams", "MethodParams", "differentiate",
           "differentiate_case"]

DERIVATIVE_COLUMNS = (
    "case_id",
    "t",
    "dCL",
    "dCM",
    "dCL_dot",
    "dCM_dot",
    "h",
    "h_dot",
    "h_ddot",
    "theta",
    "theta_dot",
    "theta_ddot",
    "u_g",
    "u_g_dot",
    "theta_svg",
    "theta_svg_dot",
)
_FIRST = {
    "dCL": "dCL_dot",
    "dCM": "dCM_dot",
    "h": "h_dot",
    "theta": "theta_dot",
    "theta_svg": "theta_svg_dot",
}
_SECOND = {"h": "h_ddot", "theta": "theta_ddot"}


class MethodParams(Params):
    """A differentiation method as written in the config: ``method`` and its parameters."""

    method: str = "savitzky-golay"
    window: int | None = None
    order: int | None = None
    cutoff: float | None = Field(None, gt=0)
    kwargs: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _check(self) -> MethodParams:
        if self.method != "auto":
            self.derivative_method()
        elif self.window is not None or self.order is not None or self.cutoff is not None or self.kwargs:
            raise ValueError("method auto takes its settings under auto:, not window/order/cutoff/kwargs")
        return self

    def derivative_method(self) -> DerivativeMethod:
        """The validated method (raises ValueError naming what does not fit)."""
        kw: dict[str, Any] = {}
        if self.window is not None:
            kw["window"] = self.window
        if self.order is not None:
            kw["order"] = self.order
        if self.cutoff is not None:
            kw["cutoff"] = self.cutoff
        if ":" in self.method:
            if kw:
                raise ValueError(f"{self.method}: give its parameters under kwargs, not {sorted(kw)}")
            kw = dict(self.kwargs)
        elif self.kwargs:
            raise ValueError(f"kwargs is for pysindy:/derivative: methods, not {self.method!r}")
        return parse_method(self.method, kw)


class AutoParams(Params):
    """``differentiate.auto``: how ``method: auto`` scores its candidates (see the module docstring)."""

    candidates: list[MethodParams] | None = None
    """default: finite differences, Savitzky-Golay 7/11/21/41, spectral at 1/4 and 1/16 Nyquist, pysindy's
    SmoothedFiniteDifference"""
    prune_by_noise: bool = True
    formulation: Literal["integral", "derivative"] = "integral"
    """the library's (its default is integral): the candidates are scored on the form the library will fit"""
    criterion: CriterionName = "bic-eff"
    threshold: list[float] = Field(default_factory=lambda: np.logspace(-4, 1, 11).tolist())
    alpha: list[float] = Field(default_factory=lambda: [1e-5])
    folds: int = Field(2, ge=1)
    eval_fraction: float = Field(0.13, gt=0, lt=1)
    k_split: float = 0.4
    exclude: list[str] = Field(default_factory=list)
    """gust cases kept out of the choice (give the sindy-grid holdout here)"""

    @model_validator(mode="after")
    def _check(self) -> AutoParams:
        for c in self.candidates or []:
            if c.method == "auto":
                raise ValueError("auto is not a candidate of itself")
        if not self.threshold or not self.alpha or min(self.threshold + self.alpha) < 0:
            raise ValueError("auto.threshold and auto.alpha must be non-empty lists of non-negative numbers")
        return self


class DifferentiateParams(MethodParams):
    """Config section ``differentiate``."""

    auto: AutoParams = Field(default_factory=AutoParams)


def differentiate_case(frame: pd.DataFrame, method: DerivativeMethod) -> pd.DataFrame:
    """Derivatives of one case's deltas (columns of :data:`DERIVATIVE_COLUMNS`)."""
    t = frame["t"].to_numpy(dtype=float)
    out: dict[str, Any] = {"case_id": frame["case_id"].to_numpy(), "t": t}
    sigs = list(_FIRST)
    X = np.column_stack([frame[s].to_numpy(dtype=float) for s in sigs])
    D1 = time_derivative(X, t, method, order=1)
    sec = list(_SECOND)
    D2 = time_derivative(np.column_stack([frame[s].to_numpy(dtype=float) for s in sec]), t, method, order=2)
    for j, s in enumerate(sigs):
        out[s] = X[:, j]
        out[_FIRST[s]] = D1[:, j]
    for j, s in enumerate(sec):
        out[_SECOND[s]] = D2[:, j]
    ug = frame["u_g"].to_numpy(dtype=float)
    out["u_g"] = ug
    ugd = frame["u_g_dot"].to_numpy(dtype=float) if "u_g_dot" in frame else np.full(len(t), np.nan)
    out["u_g_dot"] = ugd if np.all(np.isfinite(ugd)) else time_derivative(ug, t, method, order=1)
    return pd.DataFrame({c: out[c] for c in DERIVATIVE_COLUMNS})


def _noise_signals(formulation: str) -> tuple[str, ...]:
    """The signals the library differentiates: motion only (integral form), loads too (derivative form)."""
    return ("h", "theta") if formulation == "integral" else ("dCL", "dCM", "h", "theta")


def _choose(deltas: pd.DataFrame, params: AutoParams, ctx: StageContext, inputs: dict[str, Any]
            ) -> DerivativeChoice:
    """``method: auto``: score the candidates on the gust cases (module docstring)."""
    # domain code of the other stages' kind, imported here so that a plain run does not load it
    from svgpipe.ident.sindy.folds import stratified_case_folds
    from svgpipe.ident.sindy.library import case_features, library_terms, negligible_columns
    from svgpipe.ident.sindy.selection import AllDivergedError, best_point, sindy_grid
    from svgpipe.ident.sindy.simulator import CoupledRomSimulator
    from svgpipe.stages.common import eval_case, iter_cases

    if "cases" not in inputs:
        raise InputError("method auto needs the case table (ingest/cases.parquet)", key="differentiate.method")
    cases = inputs["cases"].set_index("case_id")
    gust = sorted(str(c) for c in cases.index[cases["kind"] == "gust"] if str(c) not in params.exclude)
    frames = dict(iter_cases(deltas))
    gust = [c for c in gust if c in frames]
    if len(gust) < 2:
        raise InputError(f"method auto needs at least 2 gust cases to cross-validate, found {len(gust)}",
                         key="differentiate.method")
    dt = uniform_dt(frames[gust[0]]["t"].to_numpy(dtype=float))
    if dt is None:
        raise InputError("method auto needs a uniform time step (resample at ingest)", key="differentiate.method")
    ref = reference_of(ctx.globals)
    structure = structure_of(ctx.globals)
    terms = list(library_terms())  # the default library
    try:
        folds = stratified_case_folds(gust, cases.loc[gust, "sign"].tolist(), cases.loc[gust, "k"].tolist(),
                                      folds=params.folds, eval_fraction=params.eval_fraction,
                                      seed=int(ctx.globals.get("seed", 0)), k_split=params.k_split)
    except ValueError as exc:
        raise InputError(f"method auto cannot build its folds: {exc}", key="differentiate.auto") from None

    def score(method: DerivativeMethod) -> CandidateScore:
        try:
            derivs = {cid: differentiate_case(frames[cid], method) for cid in gust}
        except ValueError as exc:
            return CandidateScore(method, float("inf"), error=str(exc))
        feats = {}
        for cid, d in derivs.items():
            t = d["t"].to_numpy(dtype=float)
            sig = {k: d[k].to_numpy(dtype=float) for k in d.columns if k != "case_id"}
            feats[cid] = case_features(t - t[0], sig, ref, terms, formulation=params.formulation)
        dropped = set(negligible_columns(np.vstack([f[0] for f in feats.values()]), terms))
        keep = [j for j, name in enumerate(terms) if name not in dropped]
        used = tuple(terms[j] for j in keep)
        feats = {cid: (th[:, keep], y) for cid, (th, y) in feats.items()}
        evals = {cid: eval_case(cid, d, structure.mode) for cid, d in derivs.items()}
        # admissibility_dt: candidates with an inadmissible pole (ident.sindy.admissibility) are scored as diverged,
        # as in sindy-grid; a method whose every model is inadmissible scores +inf and is passed over
        sim = CoupledRomSimulator(used, structure.structure, ref, {"mode": structure.mode,
                                                                   "outputs": ("dCL", "dCM"),
                                                                   "admissibility_dt": dt})
        try:
            out = sindy_grid(feats, folds, evals, used, params.threshold, params.alpha, sim,
                             criterion=params.criterion)
        except AllDivergedError as exc:
            return CandidateScore(method, float("inf"), error=str(exc))
        row = best_point(out.summary)
        hyper = {k: (bool(row[k]) if k == "normalize" else float(row[k]))
                 for k in ("normalize", "alpha_CL", "alpha_CM", "threshold_CL", "threshold_CM")}
        return CandidateScore(method, float(row["mean_aic_hat"]), float(row["mean_d"]), hyper)

    candidates = ([c.derivative_method() for c in params.candidates] if params.candidates is not None
                  else default_candidates(dt))
    noise = {name: [frames[c][name].to_numpy(dtype=float) for c in gust] for name in _noise_signals(params.formulation)}
    labels = [m.describe(1) for m in candidates]
    try:
        choice = choose_derivative_method(candidates, score, noise, dt, prune_by_noise=params.prune_by_noise)
    except ValueError as exc:
        raise InputError(f"method auto: {exc} (candidates: {', '.join(labels)})",
                         key="differentiate.auto") from None
    for s in choice.scores:
        if not np.isfinite(s.score):
            ctx.warn(f"differentiate.method auto: {s.method.describe(1)} passed over: {s.error or 'no usable model'}")
    return choice


def _motion_check(table: pd.DataFrame, ctx: StageContext) -> dict[str, Any]:
    """Whether each case's motion follows the structure's Eq. 1 under its loads (mode free only; a warning when
    not: :mod:`svgpipe.ident.signals.motion_check`); the record of ``differentiate.json``."""
    from svgpipe.ident.signals.motion_check import (
        COLUMNS,
        DEPART_LIMIT,
        RHO_LIMIT,
        departure_warning,
        motion_fits,
        motion_warning,
    )

    fits = motion_fits(((str(cid), g["t"].to_numpy(dtype=float), {k: g[k].to_numpy(dtype=float) for k in COLUMNS})
                        for cid, g in table.groupby("case_id", sort=False)),
                       structure_of(ctx.globals).structure, reference_of(ctx.globals))
    warning, rough = motion_warning(fits), departure_warning(fits)
    for text in (warning, rough):
        if text is not None:
            ctx.warn(text)
    return {"limit": RHO_LIMIT, "follows": warning is None, "depart_limit": DEPART_LIMIT,
            "departs": [f.case_id for f in fits if f.departs], "cases": {f.case_id: f.to_dict() for f in fits}}


@stage(
    name="differentiate",
    inputs={"deltas": "steady/deltas.parquet", "cases": "ingest/cases.parquet"},
    outputs=("derivatives.parquet", "differentiate.json"),
    params=DifferentiateParams,
    uses=("reference", "structure", "seed"),
)
def differentiate(inputs: dict[str, Any], params: DifferentiateParams, ctx: StageContext) -> dict[str, Any]:
    """Time derivatives of loads, motion and gust per case with the configured (or data-chosen) method."""
    deltas: pd.DataFrame = inputs["deltas"]
    choice = _choose(deltas, params.auto, ctx, inputs) if params.method == "auto" else None
    method = choice.chosen if choice is not None else params.derivative_method()
    parts = []
    computed_ug: list[str] = []
    for cid, g in deltas.groupby("case_id", sort=False):
        try:
            part = differentiate_case(g, method)
        except ValueError as exc:
            raise InputError(f"case {cid!r}: {exc}", key="differentiate.method") from None
        if "u_g_dot" not in g or not np.all(np.isfinite(g["u_g_dot"].to_numpy(dtype=float))):
            computed_ug.append(str(cid))
        parts.append(part)
    table = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=list(DERIVATIVE_COLUMNS))
    record: dict[str, Any] = {
        "method": method.name,
        "params": dict(method.kwargs),
        "first_derivative": method.describe(1),
        "second_derivative": method.describe(2),
        "u_g_dot": {
            "exact_from_ingest": sorted(set(map(str, deltas["case_id"].unique())) - set(computed_ug)),
            "computed": computed_ug,
        },
    }
    if structure_of(ctx.globals).mode == "free" and len(table):
        record["motion_check"] = _motion_check(table, ctx)
    ctx.note("derivative_method", record["first_derivative"])
    ctx.note("second_derivative", record["second_derivative"])
    if choice is not None:
        record["auto"] = choice.to_dict() | {"formulation": params.auto.formulation,
                                             "criterion": params.auto.criterion}
        ctx.note("derivative_choice", {s["describe"]: s["score"] for s in record["auto"]["candidates"]})
        if choice.pruned:
            ctx.note("derivative_pruned", choice.pruned)
    return {"derivatives.parquet": table, "differentiate.json": record}
