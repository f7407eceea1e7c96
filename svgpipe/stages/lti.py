"""Stage ``lti``: the LTI diagnosis of the SVG residual loads (paper Fig. 9) and static-nonlinearity checks.

For each gust model's residuals an LTI model y = G u (u = z_K(theta_SVG) in rad, y = residual
[dC_L, dC_M]) is fitted by OKID/ERA over all SVG cases, with per-case NRMSE, amplitude ratio and
phase lag. Hammerstein (static input nonlinearity, then LTI) and Wiener (LTI, then static output
nonlinearity) fits say whether a static nonlinearity explains what the LTI model misses.
"""

from __future__ import annotations

from typing import Any, Literal

import pandas as pd
from pydantic import Field

from svgpipe.ident.lti import fit_lti, simulate_lti
from svgpipe.ident.static_nl import static_nonlinearity_checks, summary_table
from svgpipe.models.names import GUST_MODELS
from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.stages.common import jsonable, residual_cases


class LtiParams(Params):
    """Config section ``lti``."""

    order: int | Literal["sv", "aic"] = "aic"
    max_order: int = Field(4, ge=1, le=10)
    n_markov: int = Field(200, ge=10)
    decimate: int = Field(5, ge=1)
    """every k-th sample for OKID/ERA (the Markov parameters then span n_markov * k * dt) and for the
    Hammerstein/Wiener fits"""
    static_nl_states: int = Field(2, ge=1, le=6)
    """states of the linear part of the Hammerstein and Wiener checks"""


@stage(
    name="lti",
    inputs={"residuals": "residuals/residuals.parquet"},
    outputs=("lti.json", "predictions.parquet"),
    params=LtiParams,
)
def lti(inputs: dict[str, Any], params: LtiParams, ctx: StageContext) -> dict[str, Any]:
    """OKID/ERA LTI fit of the residual loads per gust model, plus Hammerstein/Wiener checks."""
    result: dict[str, Any] = {}
    frames = []
    for name in ctx.progress(GUST_MODELS, label="gust models"):
        cases = residual_cases(inputs["residuals"], name)
        data = [(t, p, y) for _, t, p, y in cases]
        k = params.decimate
        fit = fit_lti(data, params.order, max_order=params.max_order, n_markov=params.n_markov,
                      decimate=params.decimate)
        per_case = {}
        for (cid, t, p, y), mism in zip(cases, fit.mismatch, strict=True):
            yhat = simulate_lti(fit.A, fit.B, fit.C, fit.D, t, p)
            per_case[cid] = {"nrmse_dCL": mism.nrmse[0], "nrmse_dCM": mism.nrmse[1],
                             "amplitude_ratio_dCL": mism.amplitude_ratio[0],
                             "amplitude_ratio_dCM": mism.amplitude_ratio[1],
                             "phase_lag_s_dCL": mism.lag_s[0], "phase_lag_s_dCM": mism.lag_s[1]}
            for source, values in (("measured", y), ("lti", yhat)):
                frames.append(pd.DataFrame({"case_id": cid, "gust_model": name, "t": t, "source": source,
                                            "dCL": values[:, 0], "dCM": values[:, 1]}))
        result[name] = {
            "order": fit.order, "A": fit.A, "B": fit.B, "C": fit.C, "D": fit.D, "aic": fit.aic,
            "poles": [[z.real, z.imag] for z in fit.poles], "hankel_sv": fit.hankel_sv[:12],
            "cases": per_case,
            "static_nl": summary_table(static_nonlinearity_checks(
                [(t[::k], u[::k], y[::k]) for t, u, y in data], n_states=params.static_nl_states)),
        }
        worst = max(max(c["nrmse_dCL"], c["nrmse_dCM"]) for c in per_case.values())
        ctx.note(f"{name}_lti_worst_nrmse", float(worst))
    return {"lti.json": jsonable(result), "predictions.parquet": pd.concat(frames, ignore_index=True)}
