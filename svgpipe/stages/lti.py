"""Stage ``lti``: the LTI diagnosis of the SVG residual loads (paper Fig. 9) and static-nonlinearity checks.

For each gust model's residuals an LTI model y = G u (u = z_K(theta_SVG) in rad, y = residual
[dC_L, dC_M]) is fitted by OKID/ERA over all SVG cases, with per-case NRMSE, amplitude ratio and
phase lag. It is a diagnosis: when no realisation gives a stable real continuous model the stage warns,
records what it tried and leaves the entry without a model; the run goes on. Hammerstein (static input
nonlinearity, then LTI) and Wiener (LTI, then static output
nonlinearity) fits say whether a static nonlinearity explains what the LTI model misses.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import Field

from svgpipe.ident.lpv.static_nl import static_nonlinearity_checks, summary_table
from svgpipe.ident.lti.fit import diagnose_lti, simulate_lti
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


def _gust_model_work(item: tuple[str, list[tuple[str, Any, Any, Any]], LtiParams]) -> dict[str, Any]:
    """The LTI diagnosis and the Hammerstein/Wiener checks of one gust model's residual cases (a top-level
    function: the work item ``ctx.map`` ships to a worker). The checks' failure comes back as its message."""
    _, cases, params = item
    data = [(t, p, y) for _, t, p, y in cases]
    k = params.decimate
    diag = diagnose_lti(data, params.order, max_order=params.max_order, n_markov=params.n_markov, decimate=k)
    fit = diag.fit
    yhats = [] if fit is None else [simulate_lti(fit.A, fit.B, fit.C, fit.D, t, p) for _, t, p, _ in cases]
    try:
        static_nl: Any = summary_table(static_nonlinearity_checks(
            [(t[::k], u[::k], y[::k]) for t, u, y in data], n_states=params.static_nl_states))
        failed = None
    except (ValueError, np.linalg.LinAlgError) as exc:
        static_nl, failed = None, str(exc)
    return {"diag": diag, "yhats": yhats, "static_nl": static_nl, "static_nl_error": failed}


@stage(
    name="lti",
    inputs={"residuals": "residuals/residuals.parquet"},
    outputs=("lti.json", "predictions.parquet"),
    params=LtiParams,
)
def lti(inputs: dict[str, Any], params: LtiParams, ctx: StageContext) -> dict[str, Any]:
    """OKID/ERA LTI fit of the residual loads per gust model, plus Hammerstein/Wiener checks (one work item per
    gust model through the executor)."""
    result: dict[str, Any] = {}
    frames = []
    items = [(name, residual_cases(inputs["residuals"], name), params) for name in GUST_MODELS]
    done = ctx.map(_gust_model_work, items, label="gust models")
    for (name, cases, _), work in zip(items, done, strict=True):
        diag = work["diag"]
        ctx.note(f"{name}_lti_attempts", list(diag.attempts))
        entry: dict[str, Any] = {"attempts": list(diag.attempts)}
        fit = diag.fit
        if fit is None:
            ctx.warn(f"LTI diagnosis of the '{name}' residuals: no order gave a stable real continuous model "
                     f"({len(diag.attempts)} realisations tried, see the manifest notes); the diagnosis is empty "
                     "and the run goes on")
        else:
            per_case = {}
            for (cid, t, _p, y), mism, yhat in zip(cases, fit.mismatch, work["yhats"], strict=True):
                per_case[cid] = {"nrmse_dCL": mism.nrmse[0], "nrmse_dCM": mism.nrmse[1],
                                 "amplitude_ratio_dCL": mism.amplitude_ratio[0],
                                 "amplitude_ratio_dCM": mism.amplitude_ratio[1],
                                 "phase_lag_s_dCL": mism.lag_s[0], "phase_lag_s_dCM": mism.lag_s[1]}
                for source, values in (("measured", y), ("lti", yhat)):
                    frames.append(pd.DataFrame({"case_id": cid, "gust_model": name, "t": t, "source": source,
                                                "dCL": values[:, 0], "dCM": values[:, 1]}))
            entry |= {"order": fit.order, "A": fit.A, "B": fit.B, "C": fit.C, "D": fit.D, "aic": fit.aic,
                      "poles": [[z.real, z.imag] for z in fit.poles], "hankel_sv": fit.hankel_sv[:12],
                      "cases": per_case}
            worst = max(max(c["nrmse_dCL"], c["nrmse_dCM"]) for c in per_case.values())
            ctx.note(f"{name}_lti_worst_nrmse", float(worst))
        if work["static_nl_error"] is None:
            entry["static_nl"] = work["static_nl"]
        else:
            ctx.warn(f"Hammerstein/Wiener checks of the '{name}' residuals failed ({work['static_nl_error']}); "
                     "left out")
        result[name] = entry
    columns = ["case_id", "gust_model", "t", "source", "dCL", "dCM"]
    predictions = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame({c: [] for c in columns})
    return {"lti.json": jsonable(result), "predictions.parquet": predictions}
