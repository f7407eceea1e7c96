"""The ``sindy-grid`` config section against its docstrings, typed in: every default, the limits at and past their
bounds, a hyperparameter axis as logspace or values (and a list as its values), the refusals word for word, the
eq11-only options, and the stage as registered (issue 33: the stage glue's mutmut survivors)."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError
from refusals import refusal  # tests/support

from svgpipe.pipeline.registry import REGISTRY
from svgpipe.stages import sindy_grid as module
from svgpipe.stages.sindy_grid import GridAxis, SindyGridParams


def test_the_section_s_defaults():
    p = SindyGridParams()
    assert p.threshold == GridAxis(logspace=(-4, 1, 26)) and p.alpha == GridAxis(logspace=(-8, 0, 17))
    assert (p.normalize_columns, p.per_equation, p.per_equation_alpha, p.folds, p.eval_fraction, p.k_split,
            p.max_iter, p.chunk_size, p.holdout) == ([False, True], True, True, 2, 0.13, 0.4, 20, 64, [])
    assert (p.criterion, p.aic_errors, p.aic_log_weight, p.per_sample, p.scoring, p.parsimony, p.refit_check,
            p.bags, p.uncertainty_level) == ("bic-eff", "joint", 2.0, True, "screened", "one-se-feedback", True,
                                             100, 0.95)


def test_the_default_axes_are_powers_of_ten():
    p = SindyGridParams()
    np.testing.assert_allclose(p.threshold.array(), [10.0 ** (-4 + k / 5) for k in range(26)], rtol=1e-12)
    np.testing.assert_allclose(p.alpha.array(), [10.0 ** (-8 + k / 2) for k in range(17)], rtol=1e-12)


def test_an_axis_as_values_or_a_plain_list():
    axis = GridAxis.model_validate([0.5, 0.0, 2.0])
    assert axis == GridAxis(values=[0.5, 0.0, 2.0]) and axis.logspace is None
    got = axis.array()
    assert got.dtype == np.float64 and got.tolist() == [0.5, 0.0, 2.0]
    assert GridAxis.model_validate((1.0,)).values == [1.0]
    assert GridAxis(logspace=(0, 0, 1)).array().tolist() == [1.0]
    assert SindyGridParams(threshold=[0.1, 0.2]).threshold.array().tolist() == [0.1, 0.2]


@pytest.mark.parametrize(("given", "message"), [
    ({}, "give exactly one of logspace: [start, stop, num] or values: [...]"),
    ({"logspace": (-1, 1, 3), "values": [1.0]}, "give exactly one of logspace: [start, stop, num] or values: [...]"),
    ({"logspace": (-1, 1, 0)}, "logspace needs num >= 1"),
    ({"values": []}, "values must be a non-empty list of non-negative numbers"),
    ({"values": [0.1, -1e-12]}, "values must be a non-empty list of non-negative numbers"),
])
def test_an_axis_s_refusals_word_for_word(given, message):
    assert refusal(GridAxis, given) == message


def test_the_limits_at_and_past_their_bounds():
    ok = SindyGridParams(folds=1, max_iter=1, chunk_size=1, bags=0, eval_fraction=1e-9, uncertainty_level=1 - 1e-9)
    assert (ok.folds, ok.max_iter, ok.chunk_size, ok.bags) == (1, 1, 1, 0)
    for bad in ({"folds": 0}, {"max_iter": 0}, {"chunk_size": 0}, {"bags": -1}, {"eval_fraction": 0.0},
                {"eval_fraction": 1.0}, {"uncertainty_level": 0.0}, {"uncertainty_level": 1.0},
                {"criterion": "eq11", "aic_log_weight": 0.0}, {"parsimony": "max"}, {"scoring": "fast"},
                {"aic_errors": "both"}, {"criterion": "r2"}):
        with pytest.raises(ValidationError):
            SindyGridParams(**bad)


@pytest.mark.parametrize(("given", "message"), [
    ({"aic_errors": "per-state"}, "aic_errors and aic_log_weight are options of criterion eq11, not bic-eff"),
    ({"aic_log_weight": 3.0}, "aic_errors and aic_log_weight are options of criterion eq11, not bic-eff"),
    ({"criterion": "aic-eff", "aic_log_weight": 2.5}, "aic_errors and aic_log_weight are options of criterion eq11, "
                                                      "not aic-eff"),
])
def test_the_eq11_options_refused_with_another_criterion_word_for_word(given, message):
    assert refusal(SindyGridParams, given) == message


def test_the_eq11_options_with_eq11():
    p = SindyGridParams(criterion="eq11", aic_errors="per-state", aic_log_weight=5.0)
    assert (p.aic_errors, p.aic_log_weight) == ("per-state", 5.0)
    assert SindyGridParams(aic_errors="joint", aic_log_weight=2.0).criterion == "bic-eff"


def test_the_stage_as_registered():
    st = REGISTRY["sindy-grid"]
    assert st.implementation is module.sindy_grid_stage and st.params_model is SindyGridParams
    assert st.inputs == {"features": "library/features.parquet", "library": "library/library.json",
                         "derivatives": "differentiate/derivatives.parquet", "cases": "ingest/cases.parquet"}
    assert st.outputs == ("grid.parquet", "scores.parquet", "predictions.parquet", "selection.json",
                          "models:gust_min_aic.json", "models:gust_overfit.json")
    assert st.uses == ("reference", "structure", "seed", "provenance")


def test_every_choice_of_each_literal_and_a_weight_below_one():
    for scoring in ("screened", "full"):
        assert SindyGridParams(scoring=scoring).scoring == scoring
    for rule in ("min", "one-se", "one-se-feedback"):
        assert SindyGridParams(parsimony=rule).parsimony == rule
    for errors in ("joint", "per-state"):
        assert SindyGridParams(criterion="eq11", aic_errors=errors).aic_errors == errors
    assert SindyGridParams(criterion="eq11", aic_log_weight=0.5).aic_log_weight == 0.5
