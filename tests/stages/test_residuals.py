"""Stage ``residuals``: a known gust model's loads are removed exactly, for both gust models.

Two checks with expected values computed without the stage's code path:

1. closed forms: for ramp motion and a ramp gust the paper's Eq. 14 and Eq. 16 models (typed in,
   ``stage_inputs``) integrate to closed forms (``stage_inputs.ramp_wing_loads``, from the typed-in Wagner and
   Kuessner functions); the measured loads are Eq. 14's plus a known residual, so the min-AIC residual must be
   that residual and the overfit residual that residual plus Eq. 14 minus Eq. 16. The ROM is exact (to
   round-off) for inputs linear between samples, so to 1e-10.
2. smooth signals: the measured loads are a gust model's prescribed-motion ROM response
   (``physics.rom.coupled_rom``, mode "prescribed") plus a known residual; the residual against that model
   must be the known one to 1e-10, whichever slot (min_aic / overfit) the model is in.

The scheduling signal p is z_K(theta_SVG) in rad: for a ramp theta_SVG = R t, p = R I_K(t) (closed form).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import pytest
from stage_inputs import (
    EQ14,
    EQ16,
    SEARS_SPARKS_TERMS,
    U_INF,
    B,
    cases_table,
    coefficient_rows,
    derivatives_table,
    indicial_integral,
    ramp_wing_loads,
)

from svgpipe.errors import InputError
from svgpipe.models.gust_file import GustModelFile, gust_model_to_dict
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing, GustModel
from svgpipe.physics.structure import paper_structure
from svgpipe.pipeline.store import encode
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.residuals import ResidualsParams, residuals

REF = Reference()
TERMS = ("theta_dot", "h_ddot_b", "theta_ddot", "zW_dot_theta", "zW_dot_hdot_b", "zW_dot_theta_dot",
         "ug_dot_uinf", "zK_dot_ug_uinf")
DT = 1e-3
TAU = np.arange(0.0, 0.5 + DT / 2, DT)
R_THETA, R_H, R_G, R_SVG = 0.2, 1.5, 0.04, 3.0  # rad/s, m/s^2, 1/s, rad/s
# the known residual (the "SVG loads"), zero at tau = 0 like everything else
RESIDUAL = np.column_stack([0.03 * np.sin(20 * TAU), -0.01 * (1 - np.cos(15 * TAU))])


def _model_file(model: dict[str, dict[str, float]]) -> dict[str, Any]:
    """A gust-model file (svgpipe.sindyc/1) of a model given as {"CL": {term: coef}, "CM": {...}}."""
    gm = GustModelFile(GustModel(TERMS, coefficient_rows(model, TERMS)), metadata={"source": "test"})
    return gust_model_to_dict(gm)


def _ramp_case(t0: float, scale: float = 1.0) -> dict[str, Any]:
    """Ramp motion and gust starting at rest at the case's first sample t0 (see stage_inputs.ramp_wing_loads)."""
    rt, rh, rg = scale * R_THETA, scale * R_H, scale * R_G
    return {"t": t0 + TAU, "theta": rt * TAU, "theta_dot": rt, "h": 0.5 * rh * TAU**2, "h_dot": rh * TAU,
            "h_ddot": rh, "u_g": U_INF * rg * TAU, "u_g_dot": U_INF * rg, "theta_svg": scale * R_SVG * TAU}


def _closed_form_inputs() -> dict[str, Any]:
    signals: dict[str, dict[str, Any]] = {}
    for cid, t0, scale in (("svg_b", 1.0, -0.5), ("svg_a", 7.25, 1.0)):
        case = _ramp_case(t0, scale)
        wing = ramp_wing_loads(EQ14, TAU, r_theta=scale * R_THETA, r_h=scale * R_H, r_g=scale * R_G)
        measured = wing + scale * RESIDUAL
        signals[cid] = {**case, "dCL": measured[:, 0], "dCM": measured[:, 1]}
    signals["gust_only"] = {**_ramp_case(0.0), "dCL": 1.0, "dCM": 1.0}  # a gust case: no residual for it
    cases = cases_table([{"case_id": "svg_b", "kind": "svg"}, {"case_id": "svg_a", "kind": "svg"},
                         {"case_id": "gust_only", "kind": "gust"}])
    return {"derivatives": derivatives_table(signals), "cases": cases, "min_aic": _model_file(EQ14),
            "overfit": _model_file(EQ16)}


def _run(inputs: dict[str, Any]) -> pd.DataFrame:
    out = residuals(inputs, ResidualsParams(), FakeContext({"reference": {"chord": 2 * B, "u_inf": U_INF}}))
    assert len(encode("residuals.parquet", out["residuals.parquet"])) > 0
    return out["residuals.parquet"]


def _rows(res: pd.DataFrame, cid: str, model: str) -> pd.DataFrame:
    rows = res[(res["case_id"] == cid) & (res["gust_model"] == model)]
    assert len(rows) == len(TAU)
    return rows


def test_closed_form_gust_model_loads_are_removed_for_both_models() -> None:
    """Measured = Eq. 14's closed-form loads + a known residual: the min-AIC (Eq. 14) residual is the known
    residual, the overfit (Eq. 16) residual the known residual + Eq. 14 - Eq. 16 (closed forms), both to 1e-10;
    dC*_wing are the closed forms; only SVG cases appear, sorted, on their own time axis; p = z_K(theta_SVG)."""
    res = _run(_closed_form_inputs())
    assert sorted(set(res["case_id"])) == ["svg_a", "svg_b"]
    assert list(res["case_id"].drop_duplicates()) == ["svg_a", "svg_b"]
    assert list(res["gust_model"].drop_duplicates()) == ["min_aic", "overfit"]
    for cid, t0, scale in (("svg_a", 7.25, 1.0), ("svg_b", 1.0, -0.5)):
        rates = {"r_theta": scale * R_THETA, "r_h": scale * R_H, "r_g": scale * R_G}
        eq14, eq16 = ramp_wing_loads(EQ14, TAU, **rates), ramp_wing_loads(EQ16, TAU, **rates)
        known = scale * RESIDUAL
        for model, wing in (("min_aic", eq14), ("overfit", eq16)):
            rows = _rows(res, cid, model)
            np.testing.assert_allclose(rows["t"], t0 + TAU, rtol=0, atol=1e-12)
            np.testing.assert_allclose(rows[["dCL_wing", "dCM_wing"]].to_numpy(), wing, rtol=0, atol=1e-10)
            np.testing.assert_allclose(rows[["dCL_res", "dCM_res"]].to_numpy(), known + eq14 - wing, rtol=0,
                                       atol=1e-10)
            np.testing.assert_allclose(rows[["dCL", "dCM"]].to_numpy(), eq14 + known, rtol=0, atol=1e-15)
            np.testing.assert_allclose(rows["theta_svg"], scale * R_SVG * TAU, rtol=0, atol=1e-15)
            np.testing.assert_allclose(rows["p"], scale * R_SVG * indicial_integral(SEARS_SPARKS_TERMS, TAU),
                                       rtol=0, atol=1e-12)
        # the two models really differ here, so a mix-up of the two files would show
        assert np.max(np.abs(eq16 - eq14)) > 1e-2


def _smooth_case(c: int) -> dict[str, np.ndarray]:
    """Smooth motion (starting at rest), a 1-cos gust and an SVG ramp: no closed form, ROM-generated loads."""
    w1, w2, tg = 11.0 + 2 * c, 6.0 + c, 0.3
    on = TAU <= tg
    return {"theta": 0.02 * np.sin(w1 * TAU), "theta_dot": 0.02 * w1 * np.cos(w1 * TAU),
            "theta_ddot": -0.02 * w1**2 * np.sin(w1 * TAU), "h": 0.05 * (1 - np.cos(w2 * TAU)),
            "h_dot": 0.05 * w2 * np.sin(w2 * TAU), "h_ddot": 0.05 * w2**2 * np.cos(w2 * TAU),
            "u_g": np.where(on, 2.0 * (1 - np.cos(2 * np.pi * TAU / tg)), 0.0),
            "u_g_dot": np.where(on, 2.0 * 2 * np.pi / tg * np.sin(2 * np.pi * TAU / tg), 0.0),
            "theta_svg": np.deg2rad(90.0) * np.clip(TAU / 0.2, 0.0, 1.0)}


@pytest.mark.parametrize("slot", ["min_aic", "overfit"])
def test_rom_generated_loads_are_removed_exactly(slot: str) -> None:
    """Measured = the prescribed-motion ROM response of a gust model + a known residual; whichever slot holds
    that model, its residual is the known one (1e-10); the other slot's model (Eq. 14 vs Eq. 16) leaves a
    residual that differs from it by much more."""
    generating, other = (EQ16, EQ14) if slot == "min_aic" else (EQ14, EQ16)
    signals = {}
    for c, cid in enumerate(("s1", "s2")):
        sig = _smooth_case(c)
        forcing = CaseForcing(TAU, sig["u_g"], sig["u_g_dot"], motion={k: sig[k] for k in (
            "h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")})
        sim = coupled_rom(TERMS, coefficient_rows(generating, TERMS)[None], [forcing], structure=paper_structure(),
                          ref=REF, mode="prescribed")
        wing = np.column_stack([sim.dCL[0, 0], sim.dCM[0, 0]])
        signals[cid] = {"t": 3.0 + TAU, **sig, "dCL": wing[:, 0] + RESIDUAL[:, 0], "dCM": wing[:, 1] + RESIDUAL[:, 1]}
    files = {slot: _model_file(generating), ("overfit" if slot == "min_aic" else "min_aic"): _model_file(other)}
    inputs = {"derivatives": derivatives_table(signals), "cases": cases_table(
        [{"case_id": "s1", "kind": "svg"}, {"case_id": "s2", "kind": "svg"}]), **files}
    res = _run(inputs)
    other_slot = "overfit" if slot == "min_aic" else "min_aic"
    for cid in ("s1", "s2"):
        np.testing.assert_allclose(_rows(res, cid, slot)[["dCL_res", "dCM_res"]].to_numpy(), RESIDUAL, rtol=0,
                                   atol=1e-10)
        off = _rows(res, cid, other_slot)[["dCL_res", "dCM_res"]].to_numpy() - RESIDUAL
        assert np.max(np.abs(off)) > 1e-3


def test_no_svg_case_is_an_input_error() -> None:
    """Without an SVG case there is nothing to model: an InputError naming cases.csv."""
    inputs = _closed_form_inputs()
    inputs["cases"] = inputs["cases"].assign(kind="gust")
    with pytest.raises(InputError, match="no 'svg' case"):
        _run(inputs)


def test_the_table_carries_the_scheduling_library_signals() -> None:
    """What the LPV scheduling library is built from, on the residual samples: theta_svg, theta_svg_dot, h and
    theta as measured (the derivatives table's own columns), for every gust model."""
    inputs = _closed_form_inputs()
    der = inputs["derivatives"]
    der["theta_svg_dot"] = np.sin(np.arange(len(der)))  # any distinct values: they must be carried, not recomputed
    res = _run(inputs)
    for cid in ("svg_a", "svg_b"):
        measured = der[der["case_id"] == cid].sort_values("t")
        for model in ("min_aic", "overfit"):
            rows = _rows(res, cid, model)
            for col in ("theta_svg", "theta_svg_dot", "h", "theta"):
                np.testing.assert_array_equal(rows[col].to_numpy(), measured[col].to_numpy())
        assert np.ptp(measured["h"]) > 0 and np.ptp(measured["theta"]) > 0


def test_p_uses_each_gust_models_kuessner_function() -> None:
    """p = z_K(theta_SVG) with the Kuessner function of THAT gust model (the LPV model file says so): a model
    file with another (typed-in, two-term) Kuessner function gives p of its closed form, the other the
    Sears-Sparks one."""
    from svgpipe.physics.indicial import IndicialFunction

    inputs = _closed_form_inputs()
    other = ((0.6, 0.2), (0.4, 2.0))  # psi(s) = 1 - 0.6 exp(-0.2 s) - 0.4 exp(-2 s)
    gm = GustModelFile(GustModel(TERMS, coefficient_rows(EQ16, TERMS)),
                       kuessner=IndicialFunction("kuessner", (0.6, 0.4), (0.2, 2.0)))
    inputs["overfit"] = gust_model_to_dict(gm)
    res = _run(inputs)
    for model, terms in (("min_aic", SEARS_SPARKS_TERMS), ("overfit", other)):
        rows = _rows(res, "svg_a", model)
        np.testing.assert_allclose(rows["p"], R_SVG * indicial_integral(terms, TAU), rtol=0, atol=1e-12)


def test_a_lift_only_gust_model_is_refused_in_one_line() -> None:
    """residuals (and lti, lpv, control after it) need dC_M: a lift-only gust model (issue 30) is bad input."""
    import pytest

    from svgpipe.errors import InputError
    from svgpipe.pipeline.testing import FakeContext
    from svgpipe.stages.residuals import ResidualsParams, residuals

    with pytest.raises(InputError, match="lift-only data .*residuals, lti, lpv, control") as exc:
        residuals({"min_aic": {"metadata": {"lift_only": True}}}, ResidualsParams(), FakeContext())
    assert "\n" not in str(exc.value)


# --- the stage's definitions, typed in (issue 33: its mutmut survivors) ------------------------------------------


def test_the_stage_as_registered() -> None:
    from svgpipe.pipeline.registry import REGISTRY
    from svgpipe.stages import residuals as module

    st = REGISTRY["residuals"]
    assert st.implementation is module.residuals and st.params_model is ResidualsParams
    assert st.inputs == {"derivatives": "differentiate/derivatives.parquet", "cases": "ingest/cases.parquet",
                         "min_aic": "sindy-grid/models:gust_min_aic.json",
                         "overfit": "sindy-grid/models:gust_overfit.json"}
    assert (st.outputs, st.uses) == (("residuals.parquet",), ("reference",))


def test_the_refusals_word_for_word_with_their_keys() -> None:
    with pytest.raises(InputError) as exc:
        residuals({"min_aic": {"metadata": {"lift_only": True}}}, ResidualsParams(), FakeContext())
    assert (exc.value.message, exc.value.key) == (
        "the gust model was identified from lift-only data (ingest.columns maps no CM): the SVG residual loads and "
        "their LTI/LPV models and the controller (residuals, lti, lpv, control) need dC_M; map a CM column or use "
        "pipeline 'gust'", "ingest.columns.CM")
    inputs = _closed_form_inputs()
    inputs["cases"] = inputs["cases"].assign(kind="gust")
    with pytest.raises(InputError) as exc:
        _run(inputs)
    assert (exc.value.message, exc.value.key) == (
        "the dataset has no 'svg' case: no residual loads to model (use pipeline 'gust')", "cases.csv")


def test_cases_of_different_lengths_each_keep_their_own_samples_in_one_table_indexed_from_0() -> None:
    inputs = _closed_form_inputs()
    der = inputs["derivatives"]
    short = der[(der["case_id"] == "svg_b") & (der["t"] > 1.0 + 0.3)].index
    inputs["derivatives"] = der.drop(short).reset_index(drop=True)
    res = _run(inputs)
    assert res.index.equals(pd.RangeIndex(len(res)))
    for model in ("min_aic", "overfit"):
        b = res[(res["case_id"] == "svg_b") & (res["gust_model"] == model)]
        assert len(b) == np.count_nonzero(TAU <= 0.3 + 1e-9) and len(_rows(res, "svg_a", model)) == len(TAU)
    b = res[(res["case_id"] == "svg_b") & (res["gust_model"] == "min_aic")]
    np.testing.assert_allclose(b[["dCL_res", "dCM_res"]].to_numpy(), -0.5 * RESIDUAL[:len(b)], rtol=0, atol=1e-10)


def test_a_model_that_diverges_on_one_load_is_warned_once_and_a_finite_one_not(monkeypatch) -> None:
    from svgpipe.stages import residuals as module

    ctx = FakeContext({"reference": {"chord": 2 * B, "u_inf": U_INF}})
    residuals(_closed_form_inputs(), ResidualsParams(), ctx)
    assert ctx.warnings == []
    calls = []

    def lift_diverges(*args, **kwargs):
        sim = coupled_rom(*args, **kwargs)
        if not calls:  # the min-AIC model's run; the case in sorted order first: svg_a
            sim.dCL[0, 0, -5:] = np.inf
        calls.append(1)
        return sim

    monkeypatch.setattr(module, "coupled_rom", lift_diverges)
    residuals(_closed_form_inputs(), ResidualsParams(), ctx)
    assert ctx.warnings == ["svg_a: gust model 'min_aic' diverged when driven by the measured motion"]
