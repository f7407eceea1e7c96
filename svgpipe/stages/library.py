"""Stage ``library``: the Eq. 13 inputs and the candidate library Theta for every gust case.

Theta = [X, U] by default (X = dC_L, dC_M; U the eight Eq. 13 inputs, z_W and z_K the exact
Wagner and Kuessner filters of the measured signals); optionally polynomial terms up to degree 2.
Columns that are identically zero or negligible over the data (e.g. every motion term of a clamped
wing) are dropped with a warning naming them.

``formulation``: ``derivative`` (the paper's: columns Theta under the term names, targets dC_L/dt and
dC_M/dt in 1/s) or ``integral`` (the derivative-free form of :mod:`svgpipe.ident.sindy.integral_form`: columns
``int:<term>`` holding each term's running integral from the case's start, targets dC_L, dC_M; the same
coefficients). ``library.json`` names the regression columns (``columns``, parallel to ``terms``) and the
``targets``, so that ``sindy-grid`` reads either form.

``indicial: fit`` (``wagner_terms``, ``kuessner_terms``): the features here use the classical functions;
``library.json`` asks ``sindy-grid`` to fit the functions (:mod:`svgpipe.ident.sindy.indicial_fit`) and to
select again with them.
"""

from __future__ import annotations

from typing import Any, Literal

import pandas as pd
from pydantic import Field, field_validator

from svgpipe.errors import InputError
from svgpipe.ident.sindy.integral_form import integral_column_name
from svgpipe.ident.sindy.library import case_features, library_terms, negligible_columns, targets_of
from svgpipe.physics.terms import BASE_INPUTS, DEFAULT_INPUTS, STATES, parse_term
from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.stages.common import iter_cases
from svgpipe.stages.settings import reference_of


class LibraryParams(Params):
    """Config section ``library``."""

    inputs: list[str] = Field(default_factory=lambda: list(DEFAULT_INPUTS))
    """which Eq. 13 inputs enter the library (default the paper's eight; the apparent-mass h_dddot_b, theta_dddot
    only where named here, docs/PHYSICS.md "Apparent mass")"""
    include_states: bool = True
    degree: Literal[1, 2] = 1
    cross_terms: bool = True
    bias: bool = False
    kinds: list[Literal["gust", "svg"]] = Field(default_factory=lambda: ["gust"])
    """which case kinds are identified from (the wing-gust system: gust cases)"""
    negligible_rtol: float = 1e-10
    formulation: Literal["integral", "derivative"] = "integral"
    """``integral`` (default since issue 26, README "The default"): dC(t) on the running integrals of Theta (no
    derivative of the loads; see svgpipe.ident.sindy.integral_form); ``derivative``: the paper's regression of
    dC'(t) on Theta"""
    indicial: Literal["fixed", "fit"] = "fixed"
    """``fixed``: Jones' Wagner and Sears-Sparks' Kuessner functions (the paper's); ``fit``: sindy-grid
    fits their amplitudes and rates to the data around the selected support and selects again with the
    fitted functions (svgpipe.ident.sindy.indicial_fit)"""
    wagner_terms: int = Field(3, ge=1, le=4)
    """exponential terms of a fitted Wagner function (3, as many as the Kuessner function: a 2-term one misses a
    3-term truth's pitch lift slope by 5-10 %, README "Fitted indicial functions")"""
    kuessner_terms: int = Field(3, ge=1, le=4)
    """exponential terms of a fitted Kuessner function"""
    wagner_phi0: float | None = Field(0.5, ge=0, lt=1)
    """phi(0+) of a fitted Wagner function: held at this value (0.5, the theory's) or fitted (null)"""
    kuessner_psi0: float | None = Field(0.0, ge=0, lt=1)
    """psi(0) of a fitted Kuessner function: held at this value (0, the theory's) or fitted (null)"""

    @field_validator("inputs")
    @classmethod
    def _known(cls, value: list[str]) -> list[str]:
        for name in value:
            if name not in BASE_INPUTS:
                raise ValueError(f"unknown input '{name}'; the Eq. 13 inputs are {', '.join(BASE_INPUTS)}")
        return value


def _keep(term: str, allowed: set[str]) -> bool:
    return all(name in allowed for name, _ in parse_term(term).factors)


@stage(
    name="library",
    inputs={"derivatives": "differentiate/derivatives.parquet", "cases": "ingest/cases.parquet",
            "differentiation": "differentiate/differentiate.json"},
    outputs=("features.parquet", "library.json"),
    params=LibraryParams,
    uses=("reference",),
)
def library(inputs: dict[str, Any], params: LibraryParams, ctx: StageContext) -> dict[str, Any]:
    """Eq. 13 inputs (exact Wagner/Kuessner filters) and the candidate library Theta per gust case."""
    ref = reference_of(ctx.globals)
    cases = inputs["cases"]
    wanted = sorted(str(c) for c in cases.loc[cases["kind"].isin(params.kinds), "case_id"])
    if not wanted:
        raise InputError(f"no cases of kind {', '.join(params.kinds)} to build a library from", key="library.kinds")
    allowed = set(params.inputs) | (set(STATES) if params.include_states else set())
    terms = [t for t in library_terms(params.include_states, params.degree, params.cross_terms, params.bias,
                                   all_signals=True)
             if t == "1" or _keep(t, allowed)]
    auto = (inputs.get("differentiation") or {}).get("auto")
    if auto is not None and auto.get("formulation") != params.formulation:
        ctx.warn(f"differentiate.method auto chose its method for the {auto.get('formulation')} formulation, "
                 f"but library.formulation is {params.formulation}: set differentiate.auto.formulation to match")
    targets = targets_of(params.formulation)
    columns = [integral_column_name(t) if params.formulation == "integral" else t for t in terms]
    frames = []
    for cid, rows in ctx.progress(iter_cases(inputs["derivatives"], wanted), total=len(wanted), label="cases"):
        t = rows["t"].to_numpy(dtype=float)
        signals = {k: rows[k].to_numpy(dtype=float) for k in rows.columns if k not in ("case_id",)}
        theta, y = case_features(t - t[0], signals, ref, terms, formulation=params.formulation)
        frame = pd.DataFrame(theta, columns=columns)
        frame.insert(0, "t", t)
        frame.insert(0, "case_id", cid)
        for j, target in enumerate(targets):
            frame[target] = y[:, j]
        frames.append(frame)
    features = pd.concat(frames, ignore_index=True)
    dropped = negligible_columns(features[columns].to_numpy(), terms, rtol=params.negligible_rtol)
    if dropped:
        ctx.warn(f"dropped library columns that are zero or negligible over the data: {', '.join(dropped)}")
        features = features.drop(columns=[c for c, t in zip(columns, terms, strict=True) if t in dropped])
        columns = [c for c, t in zip(columns, terms, strict=True) if t not in dropped]
        terms = [t for t in terms if t not in dropped]
    ctx.note("terms", terms)
    ctx.note("formulation", params.formulation)
    return {
        "features.parquet": features,
        "library.json": {"terms": terms, "dropped": dropped, "targets": list(targets), "cases": wanted,
                         "formulation": params.formulation, "columns": columns,
                         "degree": params.degree, "filters": {"wagner": "R.T. Jones 2-term",
                                                              "kuessner": "Sears-Sparks 2-term"},
                         "indicial": {"mode": params.indicial, "wagner_terms": params.wagner_terms,
                                      "kuessner_terms": params.kuessner_terms,
                                      "wagner_phi0": params.wagner_phi0, "kuessner_psi0": params.kuessner_psi0}},
    }


__all__ = ["LibraryParams", "library"]
