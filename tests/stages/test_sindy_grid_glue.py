"""The ``sindy-grid`` stage's glue against its docstrings, typed in: the selected model's admissibility note (its
poles against the bounds, the condition of its columns with the collinearity warning word for word, an equation
without terms warned word for word, the simulator handed on without the admissibility check), the checks of the
cases (an unknown hold-out case, lift-only data refused for a free wing and warned otherwise, word for word), and
the bagged uncertainty asked for with the section's settings (issue 33: the stage glue's mutmut survivors). The
stage's selection on data is test_sindy_grid.py's."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import svgpipe.ident.sindy.bagging as bagging
from svgpipe.errors import InputError
from svgpipe.ident.sindy.admissibility import pole_bounds
from svgpipe.ident.sindy.selection import SelectedModel
from svgpipe.ident.sindy.simulator import CoupledRomSimulator
from svgpipe.physics.reference import Reference
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages import sindy_grid as module
from svgpipe.stages.settings import StructureSettings
from svgpipe.stages.sindy_grid import SindyGridParams

TERMS = ("h_ddot_b", "zK_dot_ug_uinf")
STRUCTURE = StructureSettings().structure
REF = Reference()


def _model(coefficients, condition=None, passed_over=None) -> SelectedModel:
    c = np.asarray(coefficients, dtype=float)
    meta = {}
    if condition is not None:
        meta["column_condition"] = condition
    if passed_over is not None:
        meta["passed_over"] = passed_over
    return SelectedModel(TERMS, c, c != 0, {}, meta)


def _simulator(**rom) -> CoupledRomSimulator:
    return CoupledRomSimulator(TERMS, STRUCTURE, REF, {"mode": "free", "outputs": ("dCL", "dCM"), **rom})


def test_the_note_holds_the_bounds_the_poles_the_condition_and_the_points_passed_over():
    model = _model([[-0.1, 6.0], [0.0, 1.6]], condition={"CL": 12.0, "CM": 3.5}, passed_over=[{"point": 4}])
    sim = _simulator(admissibility_dt=2e-3)
    ctx = FakeContext()
    note, handed_on = module.admissibility_note(model, sim, ctx)
    growth, fastest = module.pole_summary(TERMS, model.coefficients[None] * model.support, sim.rom_kwargs, STRUCTURE,
                                          REF)
    assert note == {**pole_bounds(TERMS, sim.rom_kwargs, STRUCTURE, REF, 2e-3).as_dict(),
                    "growth_rate": float(growth[0]), "fastest_pole": float(fastest[0]),
                    "column_condition": {"CL": 12.0, "CM": 3.5}, "column_condition_warn": 100.0,
                    "passed_over": [{"point": 4}]}
    # the loads are the ROM's integrators (no load feedback: a pole at 0), the wing's Table 3 poles are stable
    assert abs(note["growth_rate"]) < 1e-9 and note["fastest_pole"] > 100.0
    assert ctx.warnings == []
    assert handed_on.rom_kwargs == {"mode": "free", "outputs": ("dCL", "dCM")}  # every model shown, none refused
    assert (handed_on.terms, handed_on.structure, handed_on.ref) == (TERMS, STRUCTURE, REF)
    assert sim.rom_kwargs["admissibility_dt"] == 2e-3  # the original is not changed


def test_the_poles_are_those_of_the_selected_terms_only():
    support_dropped = SelectedModel(TERMS, np.array([[-0.1, 6.0], [0.0, 1.6]]),
                                    np.array([[True, False], [False, False]]), {}, {})
    note, _ = module.admissibility_note(support_dropped, _simulator(), FakeContext())
    growth, fastest = module.pole_summary(TERMS, np.array([[[-0.1, 0.0], [0.0, 0.0]]]), {"mode": "free"}, STRUCTURE,
                                          REF)
    assert (note["growth_rate"], note["fastest_pole"]) == (float(growth[0]), float(fastest[0]))


def test_without_a_time_step_no_bounds_and_defaults_for_what_the_model_does_not_record():
    note, handed_on = module.admissibility_note(_model([[0.0, 6.0], [0.0, 1.6]]), _simulator(), FakeContext())
    assert set(note) == {"growth_rate", "fastest_pole", "column_condition", "column_condition_warn", "passed_over"}
    assert (note["column_condition"], note["passed_over"]) == ({}, [])
    assert handed_on.rom_kwargs == {"mode": "free", "outputs": ("dCL", "dCM")}


def test_nearly_collinear_columns_are_warned_word_for_word_above_the_limit_only():
    ctx = FakeContext()
    module.admissibility_note(_model([[0.0, 6.0], [0.0, 1.6]], condition={"CL": 1234.5, "CM": 100.0}),
                              _simulator(), ctx)
    assert ctx.warnings == ["the selected model's library columns are nearly collinear: condition CL 1.23e+03 "
                            "(> 100); its coefficients trade off against each other"]
    ctx = FakeContext()
    module.admissibility_note(_model([[0.0, 6.0], [0.0, 1.6]], condition={"CL": 250.0, "CM": 101.0}),
                              _simulator(), ctx)
    assert ctx.warnings == ["the selected model's library columns are nearly collinear: condition CL 250, CM 101 "
                            "(> 100); its coefficients trade off against each other"]


EMPTY = ("the selected model has no term in {}: it predicts those loads as zero (relative error 1 on every case), "
         "which no model of the grid beat in the coupled-ROM simulations; not a model of the data. Check "
         "structure.mode against how the data's wing moved (free, prescribed, clamped) and the steady loads")


@pytest.mark.parametrize(("coefficients", "scored", "empty"), [
    ([[0.0, 6.0], [0.0, 0.0]], None, "dCM'"),
    ([[0.0, 0.0], [0.0, 1.6]], None, "dCL'"),
    ([[0.0, 0.0], [0.0, 0.0]], None, "dCL', dCM'"),
    ([[0.0, 0.0], [0.0, 0.0]], ("dCL",), "dCL'"),
])
def test_an_equation_without_terms_is_warned_word_for_word(coefficients, scored, empty):
    ctx = FakeContext()
    module.admissibility_note(_model(coefficients), _simulator(**({"scored": scored} if scored else {})), ctx)
    assert ctx.warnings == [EMPTY.format(empty)]


def test_a_lift_only_model_s_empty_moment_equation_is_not_warned():
    ctx = FakeContext()
    module.admissibility_note(_model([[0.0, 6.0], [0.0, 0.0]]), _simulator(scored=("dCL",)), ctx)
    assert ctx.warnings == []


def _inputs(dcm: float = 0.5) -> dict:
    derivatives = pd.DataFrame({"case_id": ["a", "a", "b", "b"], "t": [0.0, 0.1, 0.0, 0.1],
                                "dCM": [0.0, dcm, 0.0, 0.0]})
    return {"library": {"cases": ["a", "b", "c"]}, "derivatives": derivatives}


def test_the_cases_fitted_are_the_library_s_without_the_hold_out_ones():
    ctx = FakeContext()
    assert module._checked_cases(_inputs(), SindyGridParams(holdout=["b"]), "free", ctx) == (["a", "b", "c"],
                                                                                          ["a", "c"], False)
    assert ctx.warnings == []


def test_an_unknown_hold_out_case_is_refused_word_for_word():
    with pytest.raises(InputError) as err:
        module._checked_cases(_inputs(), SindyGridParams(holdout=["a", "z"]), "free", FakeContext())
    assert (err.value.message, err.value.key) == ("holdout case 'z' is not one of the library's cases (a, b, c)",
                                                  "sindy-grid.holdout")


def test_lift_only_data_of_a_free_wing_is_refused_word_for_word():
    with pytest.raises(InputError) as err:
        module._checked_cases(_inputs(dcm=0.0), SindyGridParams(), "free", FakeContext())
    assert (err.value.message, err.value.key) == (
        "dC_M is identically zero (ingest.columns maps no CM: lift-only data): a free wing's pitch equation (Eq. 1) "
        "is driven by C_M, so its gust model needs a CM column; with structure.mode prescribed or clamped the dC_L "
        "equation is identified alone", "ingest.columns.CM")


@pytest.mark.parametrize("mode", ["prescribed", "clamped"])
def test_lift_only_data_of_a_moving_or_clamped_wing_is_warned_word_for_word(mode):
    ctx = FakeContext()
    assert module._checked_cases(_inputs(dcm=0.0), SindyGridParams(), mode, ctx)[2] is True
    assert ctx.warnings == ["lift-only data (no CM): the gust model's dC_L equation alone is identified and scored; "
                            "its dC_M equation is empty (dC_M is not modelled) and residuals, lti, lpv and control "
                            "need a CM column"]


def test_a_moment_in_one_sample_is_not_lift_only_and_no_moment_column_is_not_either():
    assert module._checked_cases(_inputs(dcm=-1e-300), SindyGridParams(), "free", FakeContext())[2] is False
    inputs = _inputs()
    inputs["derivatives"] = inputs["derivatives"].drop(columns="dCM")
    assert module._checked_cases(inputs, SindyGridParams(), "free", FakeContext())[2] is False


class _Outcome:
    def __init__(self, case_data) -> None:
        self.case_data, self.case_rows = case_data, {"a": 10, "b": 12}
        self.min_aic = _model([[0.0, 6.0], [0.0, 1.6]])
        self.min_aic.hyperparameters["threshold_CL"] = 0.1


def test_the_uncertainty_is_asked_for_with_the_section_s_settings(monkeypatch):
    seen = {}

    def bagged(data, rows, ids, hyper, support, *, n_bags, seed, per_sample):  # noqa: ANN001, ANN202
        seen["bagged"] = (data, rows, ids, hyper, support.copy(), n_bags, seed, per_sample)
        return "stl", "refits"

    def block(coefficients, stl, refits, *, level, n_cases):  # noqa: ANN001, ANN202
        seen["block"] = (coefficients.copy(), stl, refits, level, n_cases)
        return {"block": True}

    monkeypatch.setattr(bagging, "bagged_coefficients", bagged)
    monkeypatch.setattr(bagging, "uncertainty_block", block)
    outcome = _Outcome({"a": "lsq"})
    got = module._uncertainty(outcome, SindyGridParams(bags=17, uncertainty_level=0.9, per_sample=False),
                              ["a", "b"], 5)
    assert got == {"block": True}
    data, rows, ids, hyper, support, n_bags, seed, per_sample = seen["bagged"]
    assert (data, rows, ids, hyper, n_bags, seed, per_sample) == ({"a": "lsq"}, {"a": 10, "b": 12}, ["a", "b"],
                                                                 {"threshold_CL": 0.1}, 17, 5, False)
    np.testing.assert_array_equal(support, [[False, True], [False, True]])
    coefficients, stl, refits, level, n_cases = seen["block"]
    np.testing.assert_array_equal(coefficients, [[0.0, 6.0], [0.0, 1.6]])
    assert (stl, refits, level, n_cases) == ("stl", "refits", 0.9, 2)


def test_no_bags_or_no_case_data_no_uncertainty(monkeypatch):
    monkeypatch.setattr(bagging, "bagged_coefficients", lambda *a, **k: pytest.fail("no bagging expected"))
    assert module._uncertainty(_Outcome({"a": 1}), SindyGridParams(bags=0), ["a"], 0) is None
    assert module._uncertainty(_Outcome(None), SindyGridParams(bags=5), ["a"], 0) is None
