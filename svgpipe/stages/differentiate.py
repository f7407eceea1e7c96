"""Stage ``differentiate``: time derivatives of the loads, the motion and the gust, per case.

Writes ``derivatives.parquet`` with ``case_id, t, dCL, dCM, dCL_dot, dCM_dot, h, h_dot, h_ddot, theta,
theta_dot, theta_ddot, u_g, u_g_dot, theta_svg, theta_svg_dot`` (SI units, radians, per s). ``u_g_dot``
from ingest is kept where it is exact (Eq. 4 reconstruction); where ingest left it NaN (gust read from a
column) it is computed with the configured method. Numerics: :mod:`svgpipe.ident.derivatives`.

Config section ``differentiate``: ``method`` (``savitzky-golay`` default with ``window`` (11) and
``order`` (3); ``finite-difference``; ``spectral`` with ``cutoff`` in Hz; ``pysindy:<Name>`` or
``derivative:<Name>`` with ``kwargs``). Second derivatives h'', theta'' come from the same local fit /
spectral filter (or the library's d=2), not from differencing a noisy first derivative.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from pydantic import Field, model_validator

from svgpipe.errors import InputError
from svgpipe.ident.derivatives import DerivativeMethod, parse_method, time_derivative
from svgpipe.pipeline.registry import Params, StageContext, stage

__all__ = ["DERIVATIVE_COLUMNS", "DifferentiateParams", "differentiate", "differentiate_case"]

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


class DifferentiateParams(Params):
    """Config section ``differentiate``."""

    method: str = "savitzky-golay"
    window: int | None = None
    order: int | None = None
    cutoff: float | None = Field(None, gt=0)
    kwargs: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _check(self) -> DifferentiateParams:
        self.derivative_method()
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


@stage(
    name="differentiate",
    inputs={"deltas": "steady/deltas.parquet"},
    outputs=("derivatives.parquet", "differentiate.json"),
    params=DifferentiateParams,
)
def differentiate(inputs: dict[str, Any], params: DifferentiateParams, ctx: StageContext) -> dict[str, Any]:
    """Time derivatives of loads, motion and gust per case with the configured method."""
    deltas: pd.DataFrame = inputs["deltas"]
    method = params.derivative_method()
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
    record = {
        "method": method.name,
        "params": dict(method.kwargs),
        "first_derivative": method.describe(1),
        "second_derivative": method.describe(2),
        "u_g_dot": {
            "exact_from_ingest": sorted(set(map(str, deltas["case_id"].unique())) - set(computed_ug)),
            "computed": computed_ug,
        },
    }
    ctx.note("derivative_method", record["first_derivative"])
    ctx.note("second_derivative", record["second_derivative"])
    return {"derivatives.parquet": table, "differentiate.json": record}
