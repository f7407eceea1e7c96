"""The ``lpv`` stage's glue against its docstrings, typed in: the section's own defaults and limits (the shared ones
are the domain's: test_lpv_settings.py), the refusals word for word, the hold-out checks, the SVG records of one gust
model (sorted, t from 0, no motion on a clamped wing), the scheduling written into a model file, the executor's
width, and the stage as registered (issue 33: the stage glue's mutmut survivors)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from pydantic import ValidationError
from refusals import refusal  # tests/support

from svgpipe.errors import InputError
from svgpipe.ident.lpv.identify import LpvStructure
from svgpipe.models.lpv_file import Scheduling
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, IndicialFunction
from svgpipe.pipeline.registry import REGISTRY
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages import lpv as module
from svgpipe.stages.lpv import LpvParams


def test_the_section_s_own_defaults():
    p = LpvParams()
    assert (p.choice, p.holdout, p.sweep_models, p.n_p_grid) == ("rom", [], ["min_aic"], 41)
    assert module.SOURCES == ("measured", "rom_lpv", "rom_lti", "rom_lti_era")


def test_the_limits_at_and_past_their_bounds():
    ok = LpvParams(decimate=1, max_nfev=10, n_p_grid=3, states=1, sweep=[1])
    assert (ok.decimate, ok.max_nfev, ok.n_p_grid, ok.states, ok.sweep) == (1, 10, 3, 1, [1])
    for bad in ({"decimate": 0}, {"max_nfev": 9}, {"n_p_grid": 2}, {"choice": "best"}, {"criterion": "r2"},
                {"sweep_models": ["paper"]}, {"scheduling": "manual"}):
        with pytest.raises(ValidationError):
            LpvParams(**bad)


def test_the_sweep_is_sorted_without_repeats():
    assert LpvParams(sweep=[3, 1, 3, 2]).sweep == [1, 2, 3]
    assert LpvParams(states="auto").states == "auto"


@pytest.mark.parametrize(("given", "message"), [
    ({"states": 0}, "expected auto or a number of states >= 1"),
    ({"states": -2}, "expected auto or a number of states >= 1"),
    ({"sweep": []}, "expected a non-empty list of state counts >= 1"),
    ({"sweep": [2, 0]}, "expected a non-empty list of state counts >= 1"),
    ({"signals": []}, "expected at least one signal"),
    ({"inputs": []}, "expected at least one signal"),
    ({"signals": ["theta_svg", "alpha"]}, "unknown scheduling signal 'alpha' (known: z_K(theta_svg), theta_svg, "
                                          "theta_svg^2, sin(theta_svg), |theta_svg'|, h, theta)"),
    ({"inputs": ["u"]}, "unknown scheduling signal 'u' (known: z_K(theta_svg), theta_svg, theta_svg^2, "
                        "sin(theta_svg), |theta_svg'|, h, theta)"),
])
def test_the_refusals_word_for_word(given, message):
    assert refusal(LpvParams, given) == message


def test_every_known_signal_is_accepted():
    names = ["z_K(theta_svg)", "theta_svg", "theta_svg^2", "sin(theta_svg)", "|theta_svg'|", "h", "theta"]
    assert LpvParams(signals=names, inputs=names).signals == names
    assert LpvParams(signals=None).signals is None


def test_the_hold_out_cases_must_be_svg_cases_and_leave_one_to_fit():
    module._check_holdout(LpvParams(holdout=["b"]), ["a", "b"])
    with pytest.raises(InputError) as err:
        module._check_holdout(LpvParams(holdout=["a", "x"]), ["a", "b"])
    assert (err.value.message, err.value.key) == ("holdout case 'x' is not an SVG case (SVG cases: a, b)",
                                                  "lpv.holdout")
    with pytest.raises(InputError) as err:
        module._check_holdout(LpvParams(holdout=["b", "a"]), ["a", "b"])
    assert (err.value.message, err.value.key) == ("every SVG case is held out: nothing left to fit", "lpv.holdout")


def _residuals(with_rate: bool = True) -> pd.DataFrame:
    rows = []
    for model, cid, t0 in (("min_aic", "s2", 1.0), ("min_aic", "s1", 4.0), ("overfit", "s0", 0.0)):
        for t in (t0 + 0.002, t0, t0 + 0.001):
            row = {"gust_model": model, "case_id": cid, "t": t, "dCL_res": 2 * t, "dCM_res": -t,
                   "theta_svg": 3 * t, "h": 4 * t, "theta": 5 * t}
            if with_rate:
                row["theta_svg_dot"] = 6 * t
            rows.append(row)
    return pd.DataFrame(rows)


@pytest.mark.parametrize("mode", ["free", "prescribed"])
def test_the_records_of_one_gust_model_sorted_from_t_zero_with_the_motion(mode):
    records = module._records(_residuals(), "min_aic", mode)
    assert list(records) == ["s1", "s2"]
    r = records["s1"]
    np.testing.assert_allclose(r.t, [0.0, 0.001, 0.002], atol=1e-12)
    t = np.array([4.0, 4.001, 4.002])
    np.testing.assert_allclose(r.y, np.column_stack([2 * t, -t]))
    for name, factor in (("theta_svg", 3), ("h", 4), ("theta", 5), ("theta_svg_dot", 6)):
        np.testing.assert_allclose(getattr(r, name), factor * t, err_msg=name)


def test_a_clamped_wing_s_records_have_no_motion_and_a_missing_rate_is_none():
    r = module._records(_residuals(with_rate=False), "min_aic", "clamped")["s2"]
    assert r.h is None and r.theta is None and r.theta_svg_dot is None
    np.testing.assert_allclose(r.theta_svg, 3 * np.array([1.0, 1.001, 1.002]))
    assert module._records(_residuals(), "none", "free") == {}


class _Gust:
    """What the stage reads of a gust model file: its Kuessner function (not the textbook one), and what ``_fly``
    builds its ROM from (never run here: the simulations are replaced)."""

    kuessner = IndicialFunction("fitted", (0.4, 0.6), (0.2, 1.5))
    structure = wagner = None
    model = SimpleNamespace(terms=(), coefficients=np.zeros((2, 0)))


def test_the_paper_s_scheduling_and_a_selected_one():
    paper = LpvStructure(("z_K(theta_svg)",), ("ABCD",), "z_K(theta_svg)", 2, paper=True)
    got = module._scheduling(paper, _Gust())
    assert got == Scheduling("kuessner(theta_svg)", "rad", _Gust.kuessner)
    assert (got.signals, got.input) == ((), None)
    auto = LpvStructure(("theta_svg", "h"), ("A", "B"), "z_K(theta_svg)", 1)
    got = module._scheduling(auto, _Gust())
    assert got == Scheduling("theta_svg, h", "rad, m", _Gust.kuessner, signals=(("theta_svg", "rad"), ("h", "m")),
                             input=("z_K(theta_svg)", "rad"))
    assert got.filter is not KUESSNER_SEARS_SPARKS


class _Executor:
    def __init__(self, workers):
        self.workers = workers


@pytest.mark.parametrize(("executor", "width"), [(None, 1), (_Executor(None), 1), (_Executor(0), 1),
                                                 (_Executor(1), 1), (_Executor(3), 3)])
def test_the_search_s_width_is_the_executor_s_workers(executor, width):
    ctx = FakeContext()
    if executor is not None:
        ctx.executor = executor
    assert module._width(ctx) == width


def test_the_mapper_is_the_context_s_map_with_its_label():
    ctx = FakeContext()
    assert module._mapper(ctx)(lambda x: 2 * x, [1, 2], "fits") == [2, 4] and ctx.mapped == ["fits"]


def test_a_generator_s_result_is_returned_through_the_progress():
    def steps():
        yield "one"
        yield "two"
        return 42

    ctx = FakeContext()
    assert module._drive(ctx, steps(), "LPV fits") == 42 and ctx.shown == [("LPV fits", None)]


def test_the_first_three_distinct_numerical_warnings_are_quoted_in_order():
    ctx = FakeContext()
    big = np.array([1e300])
    with module._numerical_warnings(ctx, "x"):
        np.exp(np.array([1e4]))  # overflow encountered in exp
        _ = big * big  # overflow encountered in multiply
        _ = np.array([1.0]) / np.array([0.0])  # divide by zero encountered in divide
        _ = np.array([np.inf]) - np.array([np.inf])  # invalid value encountered in subtract
    assert ctx.warnings == ["x: 4 numerical warnings in candidate fits or simulations (divide by zero encountered in "
                            "divide; invalid value encountered in subtract; overflow encountered in exp); those "
                            "candidates' errors are inf or NaN and none of them is exported"]


def test_numerical_warnings_become_one_stage_warning_and_none_stays_silent():
    ctx = FakeContext()
    with module._numerical_warnings(ctx, "the LPV search"):
        np.exp(np.array([1e4]))
        np.exp(np.array([2e4]))
    assert len(ctx.warnings) == 1
    w = ctx.warnings[0]
    assert w.startswith("the LPV search: 2 numerical warnings in candidate fits or simulations (")
    assert "overflow" in w and w.endswith("); those candidates' errors are inf or NaN and none of them is exported")
    quiet = FakeContext()
    with module._numerical_warnings(quiet, "x"):
        np.exp(np.array([1.0]))
    assert quiet.warnings == []


def test_the_stage_as_registered():
    st = REGISTRY["lpv"]
    assert st.implementation is module.lpv and st.params_model is LpvParams
    assert st.inputs == {"residuals": "residuals/residuals.parquet", "derivatives": "differentiate/derivatives.parquet",
                         "lti": "lti/lti.json", "min_aic": "sindy-grid/models:gust_min_aic.json",
                         "overfit": "sindy-grid/models:gust_overfit.json"}
    assert st.outputs == ("sweep.parquet", "selection.parquet", "predictions.parquet", "frozen.parquet",
                          "frozen_signals.parquet", "lpv.json", "models:svg_lpv_min_aic.json",
                          "models:svg_lpv_overfit.json")
    assert st.uses == ("reference", "structure", "provenance")


def test_every_choice_of_each_literal():
    for scheduling in ("auto", "paper"):
        assert LpvParams(scheduling=scheduling).scheduling == scheduling
    for models in (["min_aic"], ["overfit"], ["min_aic", "overfit"]):
        assert LpvParams(sweep_models=models).sweep_models == models
    for choice in ("rom", "rom-loso", "criterion"):
        assert LpvParams(choice=choice).choice == choice
    for criterion in ("bic-eff", "aic-eff", "cv", "eq11", "eq11-cv"):
        assert LpvParams(criterion=criterion).criterion == criterion


def _ident(*, paper: bool, selection=None, table=None, signals=("theta_svg", "h")):
    """An identification as the stage reads it (fields of ident.lpv.identify.LpvIdentification)."""
    from types import SimpleNamespace

    structure = LpvStructure(signals, ("A", "BD")[: len(signals)], "z_K(theta_svg)", 2, paper=paper)
    return SimpleNamespace(structure=structure, table=table or [], selection=selection, aic=-4.5,
                           train_nrmse=np.array([[0.1, 0.2]]), stable=True, offset=np.array([0.01, -0.02]),
                           p_range=tuple((0.0, 0.1 * (i + 1)) for i in range(len(signals))), n_function_evals=12)


def _frozen():
    rows = []
    for signal, unit in (("theta_svg", "rad"), ("h", "m")):
        for value, rhp in ((0.0, False), (0.05, True), (0.1, True)):
            rows.append({"signal": signal, "unit": unit, "value": value, "poles": [(-1.0, 2.0), (-1.0, -2.0)],
                         "zeros": [[(0.5 if rhp else -0.5, 0.0)], [(-3.0, 0.0), (-4.0, 0.0)]],
                         "rhp_zero": [rhp, False]})
    return rows


def test_the_frozen_tables_long_form_and_the_first_signal_s():
    from types import SimpleNamespace

    sel = SimpleNamespace(options=SimpleNamespace(criterion="bic-eff"))
    table = [{"n_states": 1, "threshold": 0.01, "signals": ["theta_svg"], "bic-eff": -3.0, "aic": 1.0},
             {"n_states": 1, "threshold": 0.1, "signals": ["theta_svg", "h"], "bic-eff": -5.0, "aic": 2.0},
             {"n_states": 2, "threshold": 0.01, "signals": ["h"], "bic-eff": -4.0, "aic": 3.0},
             {"n_states": 2, "threshold": 0.1, "signals": ["h"], "bic-eff": -1.0, "aic": 4.0},
             {"n_states": 2, "threshold": 0.3, "signals": ["h"], "bic-eff": -4.0, "aic": 5.0}]  # a tie: the first kept
    got = module._tables("min_aic", _ident(paper=False, selection=sel, table=table), _frozen())
    # sweep: per state count the row with the lowest criterion, without its signals and threshold
    assert got["sweep"].to_dict("records") == [{"gust_model": "min_aic", "n_states": 1, "bic-eff": -5.0, "aic": 2.0},
                                               {"gust_model": "min_aic", "n_states": 2, "bic-eff": -4.0, "aic": 3.0}]
    sel_rows = got["selection"].to_dict("records")
    assert [r["signals"] for r in sel_rows] == ["theta_svg", "theta_svg h", "h", "h", "h"]
    assert all(r["gust_model"] == "min_aic" for r in sel_rows) and len(sel_rows) == 5
    long = got["frozen_signals"]
    assert list(long.columns) == ["gust_model", "signal", "unit", "p", "kind", "re", "im"]
    assert len(long) == 6 * (2 + 1 + 2)  # per signal value: 2 poles, 1 dC_L zero, 2 dC_M zeros
    first = long[(long["signal"] == "theta_svg") & (long["p"] == 0.05)]
    assert first[["kind", "re", "im"]].values.tolist() == [["pole", -1.0, 2.0], ["pole", -1.0, -2.0],
                                                           ["zero_dCL", 0.5, 0.0], ["zero_dCM", -3.0, 0.0],
                                                           ["zero_dCM", -4.0, 0.0]]
    assert set(long[long["signal"] == "h"]["unit"]) == {"m"}
    frozen = got["frozen"]
    assert list(frozen.columns) == ["gust_model", "p", "kind", "re", "im"] and len(frozen) == 15  # theta_svg only


def test_the_paper_form_s_sweep_is_its_table():
    table = [{"n_states": 2, "aic": 1.0}, {"n_states": 3, "aic": 2.0}]
    got = module._tables("overfit", _ident(paper=True, table=table, signals=("z_K(theta_svg)",)), [])
    assert got["sweep"].to_dict("records") == [{"gust_model": "overfit", "n_states": 2, "aic": 1.0},
                                               {"gust_model": "overfit", "n_states": 3, "aic": 2.0}]
    assert got["selection"].empty


def test_the_metrics_of_a_selected_model():
    from types import SimpleNamespace

    class Support:
        def label(self, signals):  # noqa: ANN001, ANN202
            return f"support of {'+'.join(signals)}"

    sel = SimpleNamespace(options=SimpleNamespace(criterion="aic-eff"), n_eff=[120.0, 80.0], searched_states=(1, 2),
                          candidates=[1, 2, 3], selected=SimpleNamespace(fit=SimpleNamespace(support=Support())),
                          signals=("theta_svg", "h"))
    got = module._metrics(_ident(paper=False, selection=sel), _frozen(), {"s1": {"held_out": False}})
    assert got == {
        "n_states": 2, "aic": -4.5, "train_nrmse": got["train_nrmse"], "frozen_stable": True, "p_range": [0.0, 0.1],
        "validation": {"s1": {"held_out": False}}, "rhp_zero_dCL_from_p": 0.05, "n_function_evals": 12,
        "scheduling": {"mode": "auto", "signals": ["theta_svg", "h"], "input": "z_K(theta_svg)",
                       "blocks": {"theta_svg": "A", "h": "BD"}, "p_ranges": {"theta_svg": [0.0, 0.1], "h": [0.0, 0.2]}},
        "output_offset": got["output_offset"],
        "selection": {"criterion": "aic-eff", "n_eff": [120.0, 80.0], "searched_states": [1, 2], "n_candidates": 3,
                      "support": "support of theta_svg+h"}}
    np.testing.assert_array_equal(got["train_nrmse"], [[0.1, 0.2]])
    np.testing.assert_array_equal(got["output_offset"], [0.01, -0.02])


def test_the_metrics_of_the_paper_form_have_no_offset_and_no_selection():
    frozen = [r for r in _frozen() if r["signal"] == "theta_svg"]
    for r in frozen:
        r["rhp_zero"] = [False, True]
    got = module._metrics(_ident(paper=True, signals=("z_K(theta_svg)",)),
                          [{**r, "signal": "z_K(theta_svg)"} for r in frozen], {})
    assert "output_offset" not in got and "selection" not in got
    assert got["rhp_zero_dCL_from_p"] is None and got["scheduling"]["mode"] == "paper"


def test_a_refit_task_is_the_fit_or_the_lti_baseline(monkeypatch):
    calls = []
    monkeypatch.setattr(module, "fit_structure", lambda *a, **k: calls.append(("fit", a, k)) or "fitted")
    monkeypatch.setattr(module, "lti_baseline", lambda *a, **k: calls.append(("lti", a, k)) or "baseline")
    assert module._refit_task(("fit", "train", "structure", "settings", {"ref": 1})) == ("fitted", [])
    assert module._refit_task(("lti", "train", "structure", "settings", {"ref": 2})) == ("baseline", [])
    assert calls == [("fit", ("train", "structure", "settings"), {"ref": 1}),
                     ("lti", ("train", "structure", "settings"), {"ref": 2})]


def _derivatives():
    rows = []
    for cid, t0 in (("s1", 2.0), ("s2", 5.0)):
        for k in range(3):
            rows.append({"case_id": cid, "t": t0 + 0.01 * k, "dCL": k + t0, "dCM": -k, "u_g": 0.0, "u_g_dot": 0.0,
                         **{m: 0.0 for m in ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")}})
    return pd.DataFrame(rows)


@pytest.mark.parametrize(("mode", "couple"), [("free", True), ("prescribed", False), ("clamped", False)])
def test_the_admissible_choice_couples_a_free_wing_only_and_warns_its_message(monkeypatch, mode, couple):

    seen = {}
    monkeypatch.setattr(module, "selection_cases", lambda train, settings, **kw: ("by input", train, kw))

    def choice(ident, by_input, train, totals, forcings, fly, **kw):  # noqa: ANN001, ANN003, ANN202
        seen.update(ident=ident, by_input=by_input, totals=totals, forcings=forcings, kw=kw)
        return "chosen", {"m": 1}, "exported the paper's form"

    monkeypatch.setattr(module, "admissible_choice", choice)
    gust = _Gust()
    ctx = FakeContext()
    cache: dict = {}
    got = module._admissible("ident", ["r1", "r2"], ("s2", "s1"), _derivatives(), gust, "settings", "ref", mode,
                             "rom-loso", ctx, cache)
    assert got == ("chosen", {"m": 1})
    assert ctx.warnings == ["min-AIC LPV model: exported the paper's form"]
    kw = seen["kw"]
    assert kw["couple"] is couple and kw["choice"] == "rom-loso" and kw["lti_cache"] is cache
    assert (kw["settings"], kw["ref"], kw["kuessner"], kw["width"]) == ("settings", "ref", _Gust.kuessner, 1)
    assert seen["by_input"] == ("by input", ["r1", "r2"], {"ref": "ref", "kuessner": _Gust.kuessner})
    np.testing.assert_array_equal(seen["totals"][0], [[5.0, 0.0], [6.0, -1.0], [7.0, -2.0]])  # s2 first, as given
    assert len(seen["forcings"]) == 2
    assert all((f.motion is not None) is (mode == "prescribed") for f in seen["forcings"])


def test_no_message_no_warning(monkeypatch):

    monkeypatch.setattr(module, "selection_cases", lambda *a, **k: None)
    monkeypatch.setattr(module, "admissible_choice", lambda *a, **k: ("c", {}, ""))
    gust = _Gust()
    ctx = FakeContext()
    module._admissible("i", [], ("s1",), _derivatives(), gust, "s", "r", "free", "rom", ctx, {})
    assert ctx.warnings == []


@pytest.mark.parametrize("with_era", [True, False])
@pytest.mark.parametrize(("mode", "couple"), [("free", True), ("clamped", False)])
def test_the_validation_simulates_each_svg_model_with_its_signals_and_warns_its_problems(monkeypatch, with_era, mode,
                                                                                         couple):
    from types import SimpleNamespace

    seen = {}

    def totals(models, records, forcings, fly, **kw):  # noqa: ANN001, ANN003, ANN202
        seen.update(models=models, records=records, kw=kw)
        return [[f"{i}:{r}" for r in records] for i in range(len(models))], ["problem one"]

    monkeypatch.setattr(module, "coupled_totals", totals)
    structure = LpvStructure(("theta_svg", "h"), ("A", "B"), "theta_svg", 1)
    ident = SimpleNamespace(structure=structure, model="lpv model")
    gust = _Gust()
    records = {"s1": "r1", "s2": "r2"}
    measured = ({"s1": _derivatives()[:3], "s2": _derivatives()[3:]}, ["f1", "f2"])
    ctx = FakeContext()
    out = module._validate(ident, "lti model", "era model" if with_era else None, gust, records, measured, "ref", mode,
                           ctx)
    names = [(m.model, m.signals, m.input) for m in seen["models"]]
    assert names == [("lpv model", ("theta_svg", "h"), "theta_svg"), ("lti model", ("theta_svg",), "theta_svg")] + (
        [("era model", ("z_K(theta_svg)",), "z_K(theta_svg)")] if with_era else [])
    assert seen["records"] == ["r1", "r2"] and seen["kw"] == {"couple": couple, "ref": "ref",
                                                              "kuessner": _Gust.kuessner}
    assert list(out) == ["measured", "rom_lpv", "rom_lti"] + (["rom_lti_era"] if with_era else [])
    assert out["rom_lti"] == ["1:r1", "1:r2"]
    np.testing.assert_array_equal(out["measured"][1], [[5.0, 0.0], [6.0, -1.0], [7.0, -2.0]])
    assert ctx.warnings == ["problem one"]
