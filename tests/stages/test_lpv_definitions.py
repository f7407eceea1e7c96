"""The ``lpv`` stage's glue against its docstrings, typed in: the section's own defaults and limits (the shared ones
are the domain's: test_lpv_settings.py), the refusals word for word, the hold-out checks, the SVG records of one gust
model (sorted, t from 0, no motion on a clamped wing), the scheduling written into a model file, the executor's
width, and the stage as registered (issue 33: the stage glue's mutmut survivors)."""

from __future__ import annotations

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
    kuessner = IndicialFunction("fitted", (0.4, 0.6), (0.2, 1.5))  # not the textbook one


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
