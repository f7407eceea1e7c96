"""The ``differentiate`` stage against its docstrings, typed in: the config section's defaults, limits and refusals
word for word, the columns and which signal each derivative is of, the exact u_g' kept only where every sample is
finite, the record and notes, the motion check in free mode only, the refusals of ``method: auto`` before any
scoring, and the stage as registered (issue 33: the stage glue's mutmut survivors)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from pydantic import ValidationError
from refusals import refusal  # tests/support

from svgpipe.errors import InputError
from svgpipe.pipeline.registry import REGISTRY
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages import differentiate as module
from svgpipe.stages.differentiate import AutoParams, DifferentiateParams, MethodParams, differentiate

T = np.linspace(0.0, 1.0, 201)


def _deltas(case_id: str = "c", t0: float = 0.0, ug_dot: np.ndarray | None = None) -> pd.DataFrame:
    """Every signal a distinct polynomial of t (exact for every method below): dCL = t, dCM = 2 t, h = 3 t^2,
    theta = 4 t^2, theta_svg = 5 t, u_g = 6 t."""
    t = T + t0
    frame = pd.DataFrame({"case_id": case_id, "t": t, "dCL": T, "dCM": 2 * T, "h": 3 * T**2, "theta": 4 * T**2,
                          "theta_svg": 5 * T, "u_g": 6 * T})
    if ug_dot is not None:
        frame["u_g_dot"] = ug_dot
    return frame


def test_the_method_s_defaults_and_the_auto_section_s():
    m = MethodParams()
    assert (m.method, m.window, m.order, m.cutoff, m.kwargs) == ("savitzky-golay", None, None, None, {})
    a = AutoParams()
    assert (a.candidates, a.prune_by_noise, a.formulation, a.criterion, a.alpha, a.folds, a.eval_fraction,
            a.k_split, a.exclude) == (None, True, "integral", "bic-eff", [1e-5], 2, 0.13, 0.4, [])
    np.testing.assert_allclose(a.threshold, [10.0 ** (-4 + k / 2) for k in range(11)], rtol=1e-12)
    assert DifferentiateParams().auto == a and DifferentiateParams().method == "savitzky-golay"


def test_the_limits_at_and_past_their_bounds():
    assert AutoParams(folds=1).folds == 1
    assert AutoParams(threshold=[0.0], alpha=[0.0]).threshold == [0.0]
    for bad in ({"folds": 0}, {"eval_fraction": 0.0}, {"eval_fraction": 1.0}):
        with pytest.raises(ValidationError):
            AutoParams(**bad)
    assert MethodParams(method="spectral", cutoff=1e-9).cutoff == 1e-9
    with pytest.raises(ValidationError):
        MethodParams(method="spectral", cutoff=0.0)


@pytest.mark.parametrize(("given", "message"), [
    ({"method": "auto", "window": 7}, "method auto takes its settings under auto:, not window/order/cutoff/kwargs"),
    ({"method": "auto", "order": 3}, "method auto takes its settings under auto:, not window/order/cutoff/kwargs"),
    ({"method": "auto", "cutoff": 5.0}, "method auto takes its settings under auto:, not window/order/cutoff/kwargs"),
    ({"method": "auto", "kwargs": {"a": 1}}, "method auto takes its settings under auto:, not "
                                             "window/order/cutoff/kwargs"),
    ({"method": "pysindy:SmoothedFiniteDifference", "window": 7, "order": 3},
     "pysindy:SmoothedFiniteDifference: give its parameters under kwargs, not ['order', 'window']"),
    ({"method": "derivative:Spline", "cutoff": 2.0}, "derivative:Spline: give its parameters under kwargs, not "
                                                     "['cutoff']"),
    ({"method": "savitzky-golay", "kwargs": {"window": 7}}, "kwargs is for pysindy:/derivative: methods, not "
                                                            "'savitzky-golay'"),
])
def test_the_method_s_refusals_word_for_word(given, message):
    assert refusal(MethodParams, given) == message


@pytest.mark.parametrize(("given", "message"), [
    ({"candidates": [{"method": "finite-difference"}, {"method": "auto"}]}, "auto is not a candidate of itself"),
    ({"threshold": []}, "auto.threshold and auto.alpha must be non-empty lists of non-negative numbers"),
    ({"alpha": []}, "auto.threshold and auto.alpha must be non-empty lists of non-negative numbers"),
    ({"threshold": [0.1, -1e-9]}, "auto.threshold and auto.alpha must be non-empty lists of non-negative numbers"),
    ({"alpha": [-1e-9]}, "auto.threshold and auto.alpha must be non-empty lists of non-negative numbers"),
])
def test_the_auto_section_s_refusals_word_for_word(given, message):
    assert refusal(AutoParams, given) == message


def test_the_method_given_is_the_one_built():
    assert MethodParams(window=21, order=4).derivative_method().kwargs == {"window": 21, "order": 4}
    assert MethodParams(method="spectral", cutoff=12.5).derivative_method().kwargs == {"cutoff": 12.5}
    assert MethodParams(method="finite-difference").derivative_method().kwargs == {}
    lib = MethodParams(method="pysindy:SmoothedFiniteDifference", kwargs={"smoother_kws": {"window_length": 11}})
    assert lib.derivative_method().kwargs == {"smoother_kws": {"window_length": 11}}
    assert MethodParams(method="auto").method == "auto"  # valid: not built until the choice


def test_the_columns_typed_in():
    assert module.DERIVATIVE_COLUMNS == (
        "case_id", "t", "dCL", "dCM", "dCL_dot", "dCM_dot", "h", "h_dot", "h_ddot", "theta", "theta_dot",
        "theta_ddot", "u_g", "u_g_dot", "theta_svg", "theta_svg_dot")


@pytest.mark.parametrize("method", ["savitzky-golay", "finite-difference"])
def test_each_derivative_is_of_its_own_signal(method):
    d = module.differentiate_case(_deltas(t0=3.0), MethodParams(method=method).derivative_method())
    assert tuple(d.columns) == module.DERIVATIVE_COLUMNS
    np.testing.assert_allclose(d["t"], T + 3.0)
    assert set(d["case_id"]) == {"c"}
    for name, value in (("dCL", T), ("dCM", 2 * T), ("h", 3 * T**2), ("theta", 4 * T**2), ("theta_svg", 5 * T),
                        ("u_g", 6 * T)):
        np.testing.assert_allclose(d[name], value, atol=1e-12)
    interior = slice(2, -2)  # finite differences are one-sided at the ends
    for name, value in (("dCL_dot", 1.0 + 0 * T), ("dCM_dot", 2.0 + 0 * T), ("h_dot", 6 * T), ("theta_dot", 8 * T),
                        ("theta_svg_dot", 5.0 + 0 * T), ("u_g_dot", 6.0 + 0 * T), ("h_ddot", 6.0 + 0 * T),
                        ("theta_ddot", 8.0 + 0 * T)):
        np.testing.assert_allclose(d[name].to_numpy()[interior], value[interior], rtol=1e-6, atol=1e-6,
                                   err_msg=name)


def test_the_exact_u_g_dot_is_kept_only_when_every_sample_is_finite():
    method = MethodParams().derivative_method()
    exact = np.full(len(T), 7.0)  # not the derivative of u_g = 6 t: kept as given
    np.testing.assert_array_equal(module.differentiate_case(_deltas(ug_dot=exact), method)["u_g_dot"], exact)
    partly = exact.copy()
    partly[50] = np.nan
    got = module.differentiate_case(_deltas(ug_dot=partly), method)["u_g_dot"].to_numpy()
    np.testing.assert_allclose(got, 6.0, rtol=1e-9)  # every sample computed, not only the NaN one


def test_the_record_notes_and_cases_in_the_table_s_order():
    deltas = pd.concat([_deltas("z", ug_dot=np.full(len(T), 6.0)), _deltas("a", t0=1.0),
                        _deltas("m", ug_dot=np.r_[np.nan, np.full(len(T) - 1, 6.0)])], ignore_index=True)
    ctx = FakeContext({"structure": "clamped"})
    out = differentiate({"deltas": deltas}, DifferentiateParams(window=9, order=2), ctx)
    table, record = out["derivatives.parquet"], out["differentiate.json"]
    assert list(dict.fromkeys(table["case_id"])) == ["z", "a", "m"]
    assert list(table.index) == list(range(3 * len(T)))
    assert record == {
        "method": "savitzky-golay", "params": {"window": 9, "order": 2},
        "first_derivative": "savitzky-golay(order=2, window=9)",
        "second_derivative": "savitzky-golay(order=2, window=9): deriv=2 of the same local polynomial",
        "u_g_dot": {"exact_from_ingest": ["z"], "computed": ["a", "m"]}}  # clamped: no motion check
    assert ctx.notes == {"derivative_method": "savitzky-golay(order=2, window=9)",
                         "second_derivative": "savitzky-golay(order=2, window=9): deriv=2 of the same local "
                                              "polynomial"}
    assert ctx.warnings == []


def test_a_free_wing_s_motion_is_checked_and_recorded():
    from svgpipe.ident.signals.motion_check import departure_warning, motion_fits, motion_warning
    from svgpipe.stages.settings import reference_of, structure_of

    ctx = FakeContext()  # structure default: free
    deltas = pd.concat([_deltas("z"), _deltas("a", t0=1.0)], ignore_index=True)
    out = differentiate({"deltas": deltas}, DifferentiateParams(), ctx)
    check = out["differentiate.json"]["motion_check"]
    assert set(check) == {"limit", "follows", "depart_limit", "departs", "cases"}
    assert (check["limit"], check["depart_limit"]) == (0.5, 0.05)
    assert list(check["cases"]) == ["z", "a"] and isinstance(check["follows"], bool)  # the table's order
    table = out["derivatives.parquet"]
    fits = motion_fits(((cid, g["t"].to_numpy(), {k: g[k].to_numpy() for k in ("h", "theta", "h_dot", "theta_dot",
                                                                                "dCL", "dCM")})
                        for cid, g in table.groupby("case_id", sort=False)), structure_of({}).structure,
                       reference_of({}))
    assert ctx.warnings == [w for w in (motion_warning(fits), departure_warning(fits)) if w is not None]
    assert check["follows"] is (motion_warning(fits) is None)
    assert check["cases"] == {f.case_id: f.to_dict() for f in fits}
    prescribed = differentiate({"deltas": _deltas()}, DifferentiateParams(), FakeContext({"structure": "prescribed"}))
    assert "motion_check" not in prescribed["differentiate.json"]


def test_no_cases_give_an_empty_table_with_the_columns():
    empty = _deltas().iloc[:0]
    out = differentiate({"deltas": empty}, DifferentiateParams(), FakeContext())
    assert list(out["derivatives.parquet"].columns) == list(module.DERIVATIVE_COLUMNS)
    assert len(out["derivatives.parquet"]) == 0 and "motion_check" not in out["differentiate.json"]


def test_a_case_too_short_for_the_method_is_named():
    deltas = pd.concat([_deltas("long"), _deltas("short").iloc[:5]], ignore_index=True)
    with pytest.raises(InputError) as err:
        differentiate({"deltas": deltas}, DifferentiateParams(), FakeContext())
    assert err.value.key == "differentiate.method" and err.value.message.startswith("case 'short': ")


def _cases(ids: list[str], kinds: list[str]) -> pd.DataFrame:
    return pd.DataFrame({"case_id": ids, "kind": kinds, "sign": [1] * len(ids), "k": [0.1 * (i + 1) for i in
                                                                                      range(len(ids))]})


def _auto_error(deltas: pd.DataFrame, inputs: dict, **auto) -> InputError:
    with pytest.raises(InputError) as err:
        differentiate({"deltas": deltas, **inputs}, DifferentiateParams(method="auto", auto=auto), FakeContext())
    return err.value


def test_auto_refuses_without_the_case_table():
    err = _auto_error(_deltas(), {})
    assert (err.message, err.key) == ("method auto needs the case table (ingest/cases.parquet)",
                                      "differentiate.method")


def test_auto_refuses_fewer_than_two_gust_cases_counting_only_gust_rows_in_the_deltas_and_not_excluded():
    deltas = pd.concat([_deltas("g1"), _deltas("g2"), _deltas("s1")], ignore_index=True)
    cases = _cases(["g1", "g2", "g3", "s1"], ["gust", "gust", "gust", "svg"])  # g3 has no rows
    err = _auto_error(deltas, {"cases": cases}, exclude=["g2"])
    assert (err.message, err.key) == ("method auto needs at least 2 gust cases to cross-validate, found 1",
                                      "differentiate.method")


def test_auto_refuses_a_non_uniform_time_step():
    uneven = _deltas("g1").assign(t=T**2)
    deltas = pd.concat([uneven, _deltas("g2")], ignore_index=True)
    err = _auto_error(deltas, {"cases": _cases(["g1", "g2"], ["gust", "gust"])})
    assert (err.message, err.key) == ("method auto needs a uniform time step (resample at ingest)",
                                      "differentiate.method")


def test_auto_refuses_folds_it_cannot_build():
    deltas = pd.concat([_deltas("g1"), _deltas("g2")], ignore_index=True)
    err = _auto_error(deltas, {"cases": _cases(["g1", "g2"], ["gust", "gust"])}, folds=5)
    assert err.message.startswith("method auto cannot build its folds: ") and err.key == "differentiate.auto"


def test_the_stage_as_registered():
    st = REGISTRY["differentiate"]
    assert st.implementation is module.differentiate and st.params_model is DifferentiateParams
    assert st.inputs == {"deltas": "steady/deltas.parquet", "cases": "ingest/cases.parquet"}
    assert st.outputs == ("derivatives.parquet", "differentiate.json")
    assert st.uses == ("reference", "structure", "seed")
    assert module._noise_signals("integral") == ("h", "theta")
    assert module._noise_signals("derivative") == ("dCL", "dCM", "h", "theta")
