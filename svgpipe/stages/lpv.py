"""Stage ``lpv``: the LPV model of Eq. 18 on the SVG residual loads, its frozen-p analysis and validation.

x' = (A0 + p A1) x + (B0 + p B1) u,  y = (C0 + p C1) x + (D0 + p D1) u,  u = p = z_K(theta_SVG) (rad),
y = residual [dC_L, dC_M]. Fitted by output-error least squares started from the LTI fit, for each
gust model's residuals; a sweep over 1..4 hidden states is scored by an AIC of Eq. 11's form. The
validation is the paper's: the coupled ROM (Eq. 1 + gust model + LPV) driven only by the SVG
schedule, from zero initial condition, against the measured TOTAL dC_L, dC_M -- on the held-out
cases (``holdout``) that the fit never saw. The best LTI model gets the same validation.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import Field

from svgpipe.errors import InputError
from svgpipe.ident.aic import nrmse
from svgpipe.ident.lpv_fit import fit_lpv, sweep_states, sweep_table
from svgpipe.models.gust_file import gust_model_from_dict
from svgpipe.models.lpv_file import LpvModelFile, Scheduling, lpv_model_to_dict
from svgpipe.models.names import GUST_MODELS
from svgpipe.physics.lpv import LpvModel, frozen_poles_zeros, simulate_lpv
from svgpipe.physics.rom import coupled_rom
from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.stages.common import case_forcing, iter_cases, jsonable, residual_cases
from svgpipe.stages.settings import reference_of, structure_of


class LpvParams(Params):
    """Config section ``lpv``."""

    states: int | Literal["auto"] = 2
    """hidden states of the exported model; ``auto`` takes the minimum-AIC size of the sweep"""
    sweep: list[int] = Field(default_factory=lambda: [1, 2, 3, 4])
    holdout: list[str] = Field(default_factory=list)
    """SVG case ids kept out of the fit and used only for validation"""
    sweep_models: list[Literal["min_aic", "overfit"]] = Field(default_factory=lambda: ["min_aic"])
    """the gust models whose residuals get the state sweep (the other gets the chosen size only)"""
    decimate: int = Field(4, ge=1)
    """fit on every k-th sample (the LPV time constants span tens of ms; validation uses every sample)"""
    max_nfev: int = Field(400, ge=10)
    n_p_grid: int = Field(41, ge=3)
    """frozen-p analysis: number of p values over the observed range"""


def _check_holdout(params: LpvParams, case_ids: list[str]) -> None:
    for cid in params.holdout:
        if cid not in case_ids:
            raise InputError(f"holdout case '{cid}' is not an SVG case (SVG cases: {', '.join(case_ids)})",
                             key="lpv.holdout")
    if len(set(case_ids) - set(params.holdout)) == 0:
        raise InputError("every SVG case is held out: nothing left to fit", key="lpv.holdout")


def _validate(model: LpvModel, gust: Any, measured: pd.DataFrame, case: tuple, ref: Any, mode: str) -> np.ndarray:
    """Total [dC_L, dC_M] of the coupled ROM: structure + gust model + this SVG model, SVG schedule only."""
    _, t, p, _ = case
    y, _ = simulate_lpv(model, t, p, p)
    forcing = case_forcing(measured, mode=mode, extra_loads=y)  # with the measured motion in mode prescribed
    sim = coupled_rom(gust.model.terms, gust.model.coefficients[None], [forcing], structure=gust.structure,
                      ref=ref, wagner=gust.wagner, kuessner=gust.kuessner, mode=mode)
    return np.column_stack([sim.dCL[0, 0, : len(t)], sim.dCM[0, 0, : len(t)]])


@stage(
    name="lpv",
    inputs={
        "residuals": "residuals/residuals.parquet",
        "derivatives": "differentiate/derivatives.parquet",
        "lti": "lti/lti.json",
        "min_aic": "sindy-grid/models:gust_min_aic.json",
        "overfit": "sindy-grid/models:gust_overfit.json",
    },
    outputs=("sweep.parquet", "predictions.parquet", "frozen.parquet", "lpv.json",
             "models:svg_lpv_min_aic.json", "models:svg_lpv_overfit.json"),
    params=LpvParams,
    uses=("reference", "structure", "provenance"),
)
def lpv(inputs: dict[str, Any], params: LpvParams, ctx: StageContext) -> dict[str, Any]:
    """Output-error LPV fit (Eq. 18) per gust model, state sweep, frozen-p poles/zeros, coupled validation."""
    ref = reference_of(ctx.globals)
    mode = structure_of(ctx.globals).mode
    provenance = ctx.globals.get("provenance", {})
    sweeps, preds, frozen, models, summary = [], [], [], {}, {}
    for name in ctx.progress(GUST_MODELS, label="gust models"):
        gust = gust_model_from_dict(inputs[name])
        cases = residual_cases(inputs["residuals"], name)
        ids = [c[0] for c in cases]
        _check_holdout(params, ids)
        train = [c for c in cases if c[0] not in params.holdout]
        k = params.decimate
        data = [(t[::k], p[::k], p[::k], y[::k]) for _, t, p, y in train]
        sizes = params.sweep if name in params.sweep_models else (
            [int(params.states)] if params.states != "auto" else params.sweep)
        fits = sweep_states(data, sizes, max_nfev=params.max_nfev)
        for row in sweep_table(fits):
            sweeps.append({"gust_model": name, **row})
        n_states = min(fits, key=lambda f: f.aic).n_states if params.states == "auto" else int(params.states)
        fit = next((f for f in fits if f.n_states == n_states), None) or fit_lpv(data, n_states,
                                                                                  max_nfev=params.max_nfev)
        lti_fit = inputs["lti"].get(name) or {}
        lti_model = (LpvModel.from_lti(*(np.array(lti_fit[k], dtype=float) for k in ("A", "B", "C", "D")))
                     if "A" in lti_fit else None)  # the ERA diagnosis may be empty: it is not needed here
        lti_oe = fit_lpv(data, n_states, scheduled=False, max_nfev=params.max_nfev)
        measured = dict(iter_cases(inputs["derivatives"], ids))
        errors: dict[str, dict[str, Any]] = {}
        for case in cases:
            cid, t = case[0], case[1]
            rows = measured[cid]
            total = rows[["dCL", "dCM"]].to_numpy(float)
            out = {"measured": total,
                   "rom_lpv": _validate(fit.model, gust, rows, case, ref, mode),
                   "rom_lti": _validate(lti_oe.model, gust, rows, case, ref, mode)}
            if lti_model is not None:
                out["rom_lti_era"] = _validate(lti_model, gust, rows, case, ref, mode)
            for source, values in out.items():
                preds.append(pd.DataFrame({"case_id": cid, "gust_model": name, "t": t, "source": source,
                                           "dCL": values[:, 0], "dCM": values[:, 1],
                                           "theta_svg": rows["theta_svg"].to_numpy(float),
                                           "held_out": cid in params.holdout}))
            errors[cid] = {f"{src}_{k}": nrmse(total[:, i], out[src][:, i])
                           for src in out if src != "measured" for i, k in enumerate(("dCL", "dCM"))}
            errors[cid]["held_out"] = cid in params.holdout
        p_all = np.concatenate([c[2] for c in cases])
        p_grid = np.linspace(float(p_all.min()), float(p_all.max()), params.n_p_grid)
        for pz in frozen_poles_zeros(fit.model, p_grid):
            for kind, values in (("pole", pz.poles), ("zero_dCL", pz.zeros[0]), ("zero_dCM", pz.zeros[1])):
                for z in values:
                    frozen.append({"gust_model": name, "p": pz.p, "kind": kind, "re": z.real, "im": z.imag})
        rhp = [pz.p for pz in frozen_poles_zeros(fit.model, p_grid) if pz.rhp_zero(0)]
        metrics = {"n_states": n_states, "aic": fit.aic, "train_nrmse": fit.nrmse, "frozen_stable": fit.stable,
                   "p_range": list(fit.p_range), "validation": errors,
                   "rhp_zero_dCL_from_p": min(rhp) if rhp else None, "n_function_evals": fit.n_function_evals}
        if not fit.stable:
            ctx.warn(f"LPV model on '{name}' residuals: frozen A(p) is not stable over p in {fit.p_range}")
        models[name] = lpv_model_to_dict(LpvModelFile(
            model=fit.model, scheduling=Scheduling("kuessner(theta_svg)", "rad", gust.kuessner), reference=ref,
            gust_model=f"gust_{name}.json", metrics=metrics,
            provenance={"data_hashes": provenance.get("inputs", {}), "config_hash": provenance.get("config_hash"),
                        "svgpipe_version": provenance.get("svgpipe_version"),
                        "trained_on": [c[0] for c in train], "held_out": list(params.holdout)}))
        summary[name] = metrics
    return {
        "sweep.parquet": pd.DataFrame(sweeps),
        "predictions.parquet": pd.concat(preds, ignore_index=True),
        "frozen.parquet": pd.DataFrame(frozen),
        "lpv.json": jsonable(summary),
        "models:svg_lpv_min_aic.json": jsonable(models["min_aic"]),
        "models:svg_lpv_overfit.json": jsonable(models["overfit"]),
    }
