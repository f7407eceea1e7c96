"""Stage ``library``: every Eq. 13 column against its closed form, the degree-2 products, the options.

The expected values are written out here from the indicial functions typed in from the literature
(``stage_inputs``: Jones' Wagner and Sears-Sparks' Kuessner approximations), for signals with closed-form
Duhamel integrals: steps and ramps starting at rest at the case's first sample. The library filters are exact
for inputs linear between samples, so those columns must match to round-off (atol 1e-12 on O(1) values).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import pytest
from stage_inputs import (
    BASE_INPUT_NAMES,
    SEARS_SPARKS_TERMS,
    U_INF,
    WAGNER_JONES_TERMS,
    B,
    cases_table,
    derivatives_table,
    indicial,
    indicial_integral,
    indicial_rate,
)

from svgpipe.errors import InputError
from svgpipe.pipeline.store import encode
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.library import LibraryParams, library

DT = 1e-3
T0 = 5.0  # the cases start at t = 5 s: the filters must start from rest at each case's first sample
TAU = np.arange(0.0, 0.4 + DT / 2, DT)  # time since the first sample
R_THETA, R_H, R_G = 0.3, 2.0, 0.05  # ramp rates: rad/s, m/s^2, 1/s (u_g / u_inf per s)
STEP_UG = 3.0  # m/s
Q_THETA = 4.0  # rad/s^2, the constant pitch acceleration of case "pitch"
ATOL = 1e-12


def _signals() -> dict[str, dict[str, Any]]:
    """Three gust cases and one SVG case, each with signals whose Eq. 13 inputs have closed forms.

    ramp:  theta = R_THETA tau, h' = R_H tau, u_g = u_inf R_G tau (theta'' = 0: theta' steps to R_THETA);
    step:  u_g = STEP_UG from tau = 0 (a gust step), no motion;
    pitch: theta'' = Q_THETA, theta' = Q_THETA tau, theta = Q_THETA tau^2 / 2 (quadratic theta);
    svg:   an SVG case (kind svg) with a gust step, to check ``kinds``.
    The states and targets are arbitrary smooth signals: the stage passes them through.
    """
    t = T0 + TAU
    return {
        "ramp": {"t": t, "theta": R_THETA * TAU, "theta_dot": R_THETA, "h": 0.5 * R_H * TAU**2, "h_dot": R_H * TAU,
                 "h_ddot": R_H, "u_g": U_INF * R_G * TAU, "u_g_dot": U_INF * R_G, "dCL": np.sin(3 * TAU),
                 "dCM": -0.2 * TAU, "dCL_dot": 3 * np.cos(3 * TAU), "dCM_dot": -0.2},
        "step": {"t": t, "u_g": STEP_UG, "dCL": TAU**2, "dCM": np.cos(TAU), "dCL_dot": 2 * TAU,
                 "dCM_dot": -np.sin(TAU)},
        "pitch": {"t": t, "theta": 0.5 * Q_THETA * TAU**2, "theta_dot": Q_THETA * TAU, "theta_ddot": Q_THETA,
                  "dCL": 0.1 * TAU, "dCM": 0.05 * TAU, "dCL_dot": 0.1, "dCM_dot": 0.05},
        "svg": {"t": t, "u_g": 1.0, "theta_svg": 0.5, "dCL": 0.3 * TAU, "dCM": 0.2 * TAU, "dCL_dot": 0.3,
                "dCM_dot": 0.2},
    }


def _inputs(signals: dict[str, dict[str, Any]] | None = None) -> dict[str, pd.DataFrame]:
    signals = signals or _signals()
    kinds = {"ramp": "gust", "step": "gust", "pitch": "gust", "svg": "svg"}
    return {"derivatives": derivatives_table(signals),
            "cases": cases_table([{"case_id": c, "kind": kinds[c]} for c in signals])}


def _run(params: LibraryParams | None = None, globals_: dict[str, Any] | None = None,
         inputs: dict[str, pd.DataFrame] | None = None) -> tuple[dict[str, Any], FakeContext]:
    ctx = FakeContext(globals_ or {"reference": {"chord": 2 * B, "u_inf": U_INF}})
    params = params or LibraryParams()
    if "formulation" not in params.model_fields_set:  # these tests check the columns themselves: the derivative form
        params = params.model_copy(update={"formulation": "derivative"})  # (the default, integral, integrates them)
    out = library(inputs or _inputs(), params, ctx)
    for name, value in out.items():
        assert len(encode(name, value)) > 0  # what the runner writes
    return out, ctx


def _case(features: pd.DataFrame, cid: str) -> pd.DataFrame:
    return features[features["case_id"] == cid].reset_index(drop=True)


def test_eq13_columns_equal_their_closed_forms() -> None:
    """Every Eq. 13 column of every gust case equals its definition (stage_inputs' closed forms, with the
    Wagner/Kuessner constants typed in from the literature), starting from rest at the case's first sample
    (t = 5 s here); states, targets and t pass through; the SVG case is not in the default library."""
    out, _ = _run()
    f = out["features.parquet"]
    assert out["library.json"]["cases"] == ["pitch", "ramp", "step"]
    assert list(f["case_id"].unique()) == ["pitch", "ramp", "step"]
    assert list(f.columns) == ["case_id", "t", "dCL", "dCM", *BASE_INPUT_NAMES, "dCL_dot", "dCM_dot"]
    phi_w, dphi_w = indicial(WAGNER_JONES_TERMS, TAU), indicial_rate(WAGNER_JONES_TERMS, TAU)
    psi, dpsi = indicial(SEARS_SPARKS_TERMS, TAU), indicial_rate(SEARS_SPARKS_TERMS, TAU)

    ramp = _case(f, "ramp")
    expected_ramp = {
        "theta_dot": np.full_like(TAU, R_THETA),  # passed through
        "h_ddot_b": np.full_like(TAU, R_H / B),
        "theta_ddot": np.zeros_like(TAU),
        "zW_dot_theta": R_THETA * phi_w,  # z_W'(ramp) = R phi_W
        "zW_dot_hdot_b": R_H / B * phi_w,
        "zW_dot_theta_dot": R_THETA * dphi_w,  # z_W'(step of theta'), the jump's impulse excluded
        "ug_dot_uinf": np.full_like(TAU, R_G),
        "zK_dot_ug_uinf": R_G * psi,  # z_K'(ramp) = R psi
    }
    for name, value in expected_ramp.items():
        np.testing.assert_allclose(ramp[name], value, rtol=0, atol=ATOL, err_msg=name)
    np.testing.assert_allclose(ramp["t"], T0 + TAU, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ramp["dCL"], np.sin(3 * TAU), atol=1e-15)
    np.testing.assert_allclose(ramp["dCL_dot"], 3 * np.cos(3 * TAU), atol=1e-15)
    np.testing.assert_allclose(ramp["dCM_dot"], -0.2, atol=1e-15)

    step = _case(f, "step")
    np.testing.assert_allclose(step["zK_dot_ug_uinf"], STEP_UG / U_INF * dpsi, rtol=0, atol=ATOL)
    for name in ("theta_dot", "h_ddot_b", "zW_dot_theta", "zW_dot_hdot_b", "ug_dot_uinf"):
        np.testing.assert_allclose(step[name], 0.0, atol=0, err_msg=name)
    np.testing.assert_allclose(step["dCM"], np.cos(TAU), atol=1e-15)

    pitch = _case(f, "pitch")
    np.testing.assert_allclose(pitch["theta_ddot"], Q_THETA, atol=0)
    np.testing.assert_allclose(pitch["zW_dot_theta_dot"], Q_THETA * phi_w, rtol=0, atol=ATOL)  # ramp of theta'
    # theta is quadratic, the filter takes it as linear between samples: the state error is at most
    # A_i Q dt^2 / 8 per term, so |z' error| <= 2 (u_inf/b) sum(A_i beta_i) Q dt^2 / 8
    bound = 2 * (U_INF / B) * sum(a * beta for a, beta in WAGNER_JONES_TERMS) * Q_THETA * DT**2 / 8
    np.testing.assert_allclose(pitch["zW_dot_theta"], Q_THETA * indicial_integral(WAGNER_JONES_TERMS, TAU),
                               rtol=0, atol=bound)


def test_a_negligible_column_is_dropped_with_a_warning() -> None:
    """theta'' is 1e-14 rad/s^2 in every gust case (1e-15 of the largest column): dropped, with a warning
    naming it, and recorded in library.json; ``negligible_rtol: 0`` keeps it (only exact zeros go)."""
    signals = _signals()
    signals["pitch"].update(theta_ddot=1e-14, theta_dot=0.0, theta=0.0)
    out, ctx = _run(inputs=_inputs(signals))
    assert "theta_ddot" not in out["features.parquet"].columns
    assert out["library.json"]["dropped"] == ["theta_ddot"]
    assert "theta_ddot" not in out["library.json"]["terms"]
    assert len(ctx.warnings) == 1 and "theta_ddot" in ctx.warnings[0]
    assert ctx.notes["terms"] == out["library.json"]["terms"]

    kept, _ = _run(LibraryParams(negligible_rtol=0.0), inputs=_inputs(signals))
    assert kept["library.json"]["dropped"] == []
    np.testing.assert_allclose(_case(kept["features.parquet"], "pitch")["theta_ddot"], 1e-14, rtol=1e-15)


def test_degree_two_columns_are_products_of_the_degree_one_columns() -> None:
    """degree 2: Theta = [X, U, every product s_i s_j, i <= j], each product column equal to the product of
    its two degree-1 columns; products that are identically zero over the data are dropped (and only those).
    Without cross terms only the squares are added."""
    linear, _ = _run()
    lin = linear["features.parquet"]
    signals = ["dCL", "dCM", *BASE_INPUT_NAMES]
    out, _ = _run(LibraryParams(degree=2))
    f = out["features.parquet"]
    terms = out["library.json"]["terms"]
    assert out["library.json"]["degree"] == 2
    assert terms[:10] == signals
    expected_products = []
    for i, a in enumerate(signals):
        for c in signals[i:]:
            expected_products.append(f"{a}^2" if a == c else f"{a}*{c}")
    expected_dropped = []
    for name in expected_products:
        a, c = (name[:-2], name[:-2]) if name.endswith("^2") else name.split("*")
        product = lin[a].to_numpy() * lin[c].to_numpy()
        if not np.any(product):
            expected_dropped.append(name)
            continue
        np.testing.assert_allclose(f[name].to_numpy(), product, rtol=1e-14, atol=0, err_msg=name)
    assert out["library.json"]["dropped"] == expected_dropped
    assert terms[10:] == [n for n in expected_products if n not in expected_dropped]
    assert "theta_dot*zK_dot_ug_uinf" in terms  # non-zero in the ramp case

    squares, _ = _run(LibraryParams(degree=2, cross_terms=False))
    assert squares["library.json"]["terms"][10:] == [f"{s}^2" for s in signals if np.any(lin[s].to_numpy())]


def test_bias_inputs_states_and_kinds_options() -> None:
    """``bias`` puts a column of ones first; ``inputs`` keeps only the named Eq. 13 inputs (in the library's
    order, whatever the order given); ``include_states: false`` drops dCL, dCM; ``kinds`` chooses the cases."""
    out, _ = _run(LibraryParams(bias=True))
    f = out["features.parquet"]
    assert out["library.json"]["terms"][0] == "1"
    np.testing.assert_array_equal(f["1"].to_numpy(), np.ones(len(f)))

    out, _ = _run(LibraryParams(inputs=["zK_dot_ug_uinf", "theta_dot"]))
    assert out["library.json"]["terms"] == ["dCL", "dCM", "theta_dot", "zK_dot_ug_uinf"]
    ramp = _case(out["features.parquet"], "ramp")
    np.testing.assert_allclose(ramp["zK_dot_ug_uinf"], R_G * indicial(SEARS_SPARKS_TERMS, TAU), atol=ATOL)

    out, _ = _run(LibraryParams(include_states=False, inputs=["theta_dot"]))
    assert out["library.json"]["terms"] == ["theta_dot"]

    out, _ = _run(LibraryParams(kinds=["gust", "svg"]))
    assert out["library.json"]["cases"] == ["pitch", "ramp", "step", "svg"]
    svg = _case(out["features.parquet"], "svg")
    np.testing.assert_allclose(svg["zK_dot_ug_uinf"], 1.0 / U_INF * indicial_rate(SEARS_SPARKS_TERMS, TAU),
                               atol=ATOL)
    out, _ = _run(LibraryParams(kinds=["svg"]))
    assert out["library.json"]["cases"] == ["svg"]
    assert set(out["features.parquet"]["case_id"]) == {"svg"}

    inputs = _inputs()
    inputs["cases"] = inputs["cases"][inputs["cases"]["kind"] == "gust"]
    with pytest.raises(InputError, match="no cases of kind svg"):
        _run(LibraryParams(kinds=["svg"]), inputs=inputs)


def test_reference_values_come_from_the_run() -> None:
    """The filters use the run's reference (``ctx.globals["reference"]``): with b = 1 m and u_inf = 50 m/s
    the reduced time, and so every filtered column, changes accordingly (closed forms with those values)."""
    out, _ = _run(globals_={"reference": {"chord": 2.0, "u_inf": 50.0}})
    ramp = _case(out["features.parquet"], "ramp")
    # u_g = 70 R_G tau m/s in the data, so u_g/u_inf = 1.4 R_G tau for u_inf = 50 m/s
    np.testing.assert_allclose(ramp["zK_dot_ug_uinf"],
                               U_INF * R_G / 50.0 * indicial(SEARS_SPARKS_TERMS, TAU, b=1.0, u_inf=50.0), atol=ATOL)
    np.testing.assert_allclose(ramp["ug_dot_uinf"], U_INF * R_G / 50.0, atol=1e-15)
    np.testing.assert_allclose(ramp["h_ddot_b"], R_H / 1.0, atol=1e-15)
    np.testing.assert_allclose(ramp["zW_dot_hdot_b"], R_H * indicial(WAGNER_JONES_TERMS, TAU, b=1.0, u_inf=50.0),
                               atol=ATOL)


def test_the_default_formulation_is_integral() -> None:
    """Issue 26 (README "The default"): the library's default is the integral form, whose columns are the running
    integrals of the derivative form's, under int: names, with the loads themselves as targets."""
    assert LibraryParams().formulation == "integral"
    ctx = FakeContext({"reference": {"chord": 2 * B, "u_inf": U_INF}})
    out = library(_inputs(), LibraryParams(), ctx)
    assert out["library.json"]["formulation"] == "integral" and out["library.json"]["targets"] == ["dCL", "dCM"]
    assert all(c.startswith("int:") for c in out["library.json"]["columns"])


def test_the_stage_s_warnings_word_for_word_its_progress_and_one_table_indexed_from_0() -> None:
    """A formulation other than the one ``differentiate.method: auto`` chose for is warned (and the same one not);
    a dropped column is named; the cases are shown as progress; the features are one table indexed from 0."""


    signals = _signals()
    signals["pitch"].update(theta_ddot=1e-14, theta_dot=0.0, theta=0.0)
    ref = {"reference": {"chord": 2 * B, "u_inf": U_INF}}
    for chosen, expected in (("integral", []), ("derivative", [
            "differentiate.method auto chose its method for the derivative formulation, but library.formulation is "
            "integral: set differentiate.auto.formulation to match"])):
        ctx = FakeContext(ref)
        out = library({**_inputs(signals), "differentiation": {"auto": {"formulation": chosen}}}, LibraryParams(), ctx)
        assert ctx.warnings == [*expected, "dropped library columns that are zero or negligible over the data: "
                                           "theta_ddot"]
        assert ctx.shown == [("cases", 3)]
        f = out["features.parquet"]
        assert f.index.equals(pd.RangeIndex(len(f))) and len(f) == 3 * len(TAU)
