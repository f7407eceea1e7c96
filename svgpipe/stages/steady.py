"""Stage ``steady``: subtract the steady loads C_L^0, C_M^0 and write the deltas dCL, dCM.

Config section ``steady`` (``source`` picks one of three ways to get C_L^0, C_M^0):

- ``source: values`` with ``values: {CL: 0.476, CM: -0.0171}``: the same values for every case;
- ``source: steady-case``: the mean over the last ``last_fraction`` (default 0.25) of the samples of
  the ``kind: steady`` case (``case: <id>`` when there are several), for every case;
- ``source: window`` with ``window: [t0, t1]`` (s): per case, the mean over that flow-time window;
  or ``window: auto`` (default): per case, the mean over the samples before its gust front
  (t < gust_t0); a case without a gust then needs an explicit window.

The deltas table drops ``kind: steady`` cases. ``steady.json`` records the values used per case.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import Field, model_validator

from svgpipe.errors import InputError
from svgpipe.pipeline.registry import Params, StageContext, stage

__all__ = ["SteadyParams", "steady", "steady_values"]


class SteadyParams(Params):
    """Config section ``steady``."""

    source: Literal["values", "steady-case", "window"] = "window"
    values: dict[Literal["CL", "CM"], float] | None = None
    case: str | None = None
    last_fraction: float = Field(0.25, gt=0.0, le=1.0)
    window: tuple[float, float] | Literal["auto"] = "auto"
    min_samples: int = Field(2, ge=1)

    @model_validator(mode="after")
    def _check(self) -> SteadyParams:
        if self.source == "values":
            if self.values is None or set(self.values) != {"CL", "CM"}:
                raise ValueError("source: values needs values: {CL: <C_L^0>, CM: <C_M^0>}")
        elif self.values is not None:
            raise ValueError(f"values is only used with source: values (source is {self.source!r})")
        if self.source != "steady-case" and self.case is not None:
            raise ValueError("case is only used with source: steady-case")
        if isinstance(self.window, tuple) and not self.window[0] < self.window[1]:
            raise ValueError(f"window [t0, t1] needs t0 < t1, got {list(self.window)}")
        return self


def _mean(
    t: np.ndarray, cl: np.ndarray, cm: np.ndarray, sel: np.ndarray, what: str, min_samples: int
) -> dict[str, Any]:
    n = int(sel.sum())
    if n < min_samples:
        raise InputError(
            f"{what}: only {n} samples to average the steady loads over (need {min_samples})",
            key="steady.window",
        )
    return {
        "CL0": float(np.mean(cl[sel])),
        "CM0": float(np.mean(cm[sel])),
        "n": n,
        "t_range": [float(t[sel][0]), float(t[sel][-1])],
    }


def steady_values(
    timeseries: pd.DataFrame, cases: pd.DataFrame, params: SteadyParams
) -> dict[str, dict[str, Any]]:
    """C_L^0, C_M^0 per case id (see module doc), each with how it was obtained."""
    groups = {cid: g for cid, g in timeseries.groupby("case_id", sort=False)}
    out: dict[str, dict[str, Any]] = {}
    if params.source == "values":
        assert params.values is not None
        v = {"CL0": float(params.values["CL"]), "CM0": float(params.values["CM"]), "from": "values"}
        return {cid: dict(v) for cid in groups}
    if params.source == "steady-case":
        steady_ids = cases.loc[cases["kind"] == "steady", "case_id"].tolist()
        if params.case is not None:
            if params.case not in steady_ids:
                raise InputError(
                    f"{params.case!r} is not a kind: steady case (steady cases: {steady_ids})",
                    key="steady.case",
                )
            cid = params.case
        elif len(steady_ids) == 1:
            cid = steady_ids[0]
        else:
            raise InputError(
                f"source: steady-case needs exactly one kind: steady case, found {steady_ids}; "
                "name one with steady.case",
                key="steady.source",
            )
        g = groups[cid]
        t = g["t"].to_numpy()
        n = len(t)
        sel = np.zeros(n, dtype=bool)
        sel[n - max(1, int(round(params.last_fraction * n))) :] = True
        v = _mean(t, g["CL"].to_numpy(), g["CM"].to_numpy(), sel, f"steady case {cid!r}", params.min_samples)
        v["from"] = f"steady case {cid} (last {params.last_fraction:g} of its samples)"
        return {c: dict(v) for c in groups}
    t0_of = dict(zip(cases["case_id"], cases["gust_t0"], strict=True))
    amp_of = dict(zip(cases["case_id"], cases["gust_amplitude"], strict=True))
    kind_of = dict(zip(cases["case_id"], cases["kind"], strict=True))
    for cid, g in groups.items():
        if kind_of.get(cid) == "steady":
            continue  # dropped from the deltas; it has no gust front to window on
        t = g["t"].to_numpy()
        if params.window == "auto":
            t0 = t0_of.get(cid, np.nan)
            if not amp_of.get(cid, 0.0) or not np.isfinite(t0):
                raise InputError(
                    f"case {cid!r} has no gust front for window: auto; give steady.window [t0, t1] "
                    "or use source: values / steady-case",
                    key="steady.window",
                )
            sel = t < t0
            what = f"case {cid!r}, window before the gust front t < {t0:g} s"
            how = f"pre-gust window t < {t0:g} s"
        else:
            lo, hi = params.window
            sel = (t >= lo) & (t <= hi)
            what = f"case {cid!r}, window [{lo:g}, {hi:g}] s"
            how = f"window [{lo:g}, {hi:g}] s"
        v = _mean(t, g["CL"].to_numpy(), g["CM"].to_numpy(), sel, what, params.min_samples)
        v["from"] = how
        out[cid] = v
    return out


@stage(
    name="steady",
    inputs={"timeseries": "ingest/timeseries.parquet", "cases": "ingest/cases.parquet"},
    outputs=("deltas.parquet", "steady.json"),
    params=SteadyParams,
)
def steady(inputs: dict[str, Any], params: SteadyParams, ctx: StageContext) -> dict[str, Any]:
    """Subtract the steady loads: dCL = CL - C_L^0, dCM = CM - C_M^0 (kind: steady cases dropped)."""
    ts: pd.DataFrame = inputs["timeseries"]
    cases: pd.DataFrame = inputs["cases"]
    values = steady_values(ts, cases, params)
    steady_ids = set(cases.loc[cases["kind"] == "steady", "case_id"])
    deltas = ts[~ts["case_id"].isin(steady_ids)].reset_index(drop=True)
    cl0 = deltas["case_id"].map({c: v["CL0"] for c, v in values.items()}).to_numpy(dtype=float)
    cm0 = deltas["case_id"].map({c: v["CM0"] for c, v in values.items()}).to_numpy(dtype=float)
    deltas.insert(deltas.columns.get_loc("CM") + 1, "dCL", deltas["CL"].to_numpy() - cl0)
    deltas.insert(deltas.columns.get_loc("dCL") + 1, "dCM", deltas["CM"].to_numpy() - cm0)
    used = {c: v for c, v in values.items() if c not in steady_ids}
    ctx.note("steady_source", params.source)
    ctx.note("steady_values", {c: [v["CL0"], v["CM0"]] for c, v in used.items()})
    return {
        "deltas.parquet": deltas,
        "steady.json": {"source": params.source, "cases": used, "dropped_steady_cases": sorted(steady_ids)},
    }
