"""Stage ``library``: the Eq. 13 inputs and the candidate library Theta for every gust case.

Theta = [X, U] by default (X = dC_L, dC_M; U the eight Eq. 13 inputs, z_W and z_K the exact
Wagner and Kuessner filters of the measured signals); optionally polynomial terms up to degree 2.
Columns that are identically zero or negligible over the data (e.g. every motion term of a clamped
wing) are dropped with a warning naming them. Targets: dC_L/dt and dC_M/dt (1/s).
"""

from __future__ import annotations

from typing import Any, Literal

import pandas as pd
from pydantic import Field, field_validator

from svgpipe.errors import InputError
from svgpipe.ident.library import TARGETS, eq13_inputs, feature_matrix, library_terms, negligible_columns
from svgpipe.physics.terms import BASE_INPUTS, STATES, parse_term
from svgpipe.pipeline.registry import Params, StageContext, stage
from svgpipe.stages.common import iter_cases
from svgpipe.stages.settings import reference_of


class LibraryParams(Params):
    """Config section ``library``."""

    inputs: list[str] = Field(default_factory=lambda: list(BASE_INPUTS))
    """which Eq. 13 inputs enter the library (default all eight)"""
    include_states: bool = True
    degree: Literal[1, 2] = 1
    cross_terms: bool = True
    bias: bool = False
    kinds: list[Literal["gust", "svg"]] = Field(default_factory=lambda: ["gust"])
    """which case kinds are identified from (the wing-gust system: gust cases)"""
    negligible_rtol: float = 1e-10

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
    inputs={"derivatives": "differentiate/derivatives.parquet", "cases": "ingest/cases.parquet"},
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
    terms = [t for t in library_terms(params.include_states, params.degree, params.cross_terms, params.bias)
             if t == "1" or _keep(t, allowed)]
    frames = []
    for cid, rows in ctx.progress(iter_cases(inputs["derivatives"], wanted), total=len(wanted), label="cases"):
        t = rows["t"].to_numpy(dtype=float)
        signals = {k: rows[k].to_numpy(dtype=float) for k in rows.columns if k not in ("case_id",)}
        signals.update(eq13_inputs(t - t[0], signals, ref))
        theta = feature_matrix(terms, signals)
        frame = pd.DataFrame(theta, columns=terms)
        frame.insert(0, "t", t)
        frame.insert(0, "case_id", cid)
        for target in TARGETS:
            frame[target] = signals[target]
        frames.append(frame)
    features = pd.concat(frames, ignore_index=True)
    dropped = negligible_columns(features[terms].to_numpy(), terms, rtol=params.negligible_rtol)
    if dropped:
        ctx.warn(f"dropped library columns that are zero or negligible over the data: {', '.join(dropped)}")
        features = features.drop(columns=dropped)
        terms = [t for t in terms if t not in dropped]
    ctx.note("terms", terms)
    return {
        "features.parquet": features,
        "library.json": {"terms": terms, "dropped": dropped, "targets": list(TARGETS), "cases": wanted,
                         "degree": params.degree, "filters": {"wagner": "R.T. Jones 2-term",
                                                              "kuessner": "Sears-Sparks 2-term"}},
    }


__all__ = ["LibraryParams", "library"]
