"""The ``library`` stage's config section and registration against their docstrings, typed in: the defaults,
every choice of each literal accepted, the limits at and past their bounds, the refusals word for word (issue 33:
the stage glue's mutmut survivors)."""

from __future__ import annotations

import pandas as pd
import pytest
from pydantic import ValidationError
from refusals import refusal  # tests/support

from svgpipe.errors import InputError
from svgpipe.physics.terms import BASE_INPUTS, DEFAULT_INPUTS
from svgpipe.pipeline.registry import REGISTRY
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages import library as module
from svgpipe.stages.library import LibraryParams, library


def test_the_section_s_defaults():
    p = LibraryParams()
    assert (p.inputs, p.include_states, p.degree, p.cross_terms, p.bias, p.kinds, p.negligible_rtol) == (
        list(DEFAULT_INPUTS), True, 1, True, False, ["gust"], 1e-10)
    assert (p.formulation, p.indicial, p.wagner_terms, p.kuessner_terms, p.wagner_phi0, p.kuessner_psi0) == (
        "integral", "fixed", 3, 3, 0.5, 0.0)
    assert type(p.bias) is bool


@pytest.mark.parametrize(("key", "values"), [("degree", (1, 2)), ("formulation", ("integral", "derivative")),
                                             ("indicial", ("fixed", "fit")), ("kinds", (["gust"], ["svg"]))])
def test_every_choice_of_a_literal_is_accepted_and_another_refused(key, values):
    for v in values:
        assert getattr(LibraryParams(**{key: v}), key) == v
    with pytest.raises(ValidationError):
        LibraryParams(**{key: 3 if key == "degree" else ("other" if key != "kinds" else ["other"])})


def test_the_limits_at_and_past_their_bounds():
    for key in ("wagner_terms", "kuessner_terms"):
        assert getattr(LibraryParams(**{key: 1}), key) == 1 and getattr(LibraryParams(**{key: 4}), key) == 4
        for bad in (0, 5):
            with pytest.raises(ValidationError):
                LibraryParams(**{key: bad})
    for key in ("wagner_phi0", "kuessner_psi0"):
        assert getattr(LibraryParams(**{key: 0.0}), key) == 0.0 and getattr(LibraryParams(**{key: None}), key) is None
        assert getattr(LibraryParams(**{key: 0.999}), key) == 0.999
        for bad in (-1e-9, 1.0):
            with pytest.raises(ValidationError):
                LibraryParams(**{key: bad})


def test_an_unknown_input_is_refused_word_for_word():
    assert LibraryParams(inputs=list(BASE_INPUTS)).inputs == list(BASE_INPUTS)
    assert refusal(LibraryParams, {"inputs": ["theta_dot", "wobble"]}) == (
        f"unknown input 'wobble'; the Eq. 13 inputs are {', '.join(BASE_INPUTS)}")


def test_the_stage_as_registered():
    st = REGISTRY["library"]
    assert st.implementation is module.library and st.params_model is LibraryParams
    assert st.inputs == {"derivatives": "differentiate/derivatives.parquet", "cases": "ingest/cases.parquet",
                         "differentiation": "differentiate/differentiate.json"}
    assert (st.outputs, st.uses) == (("features.parquet", "library.json"), ("reference",))


def test_no_case_of_the_kinds_is_refused_word_for_word_naming_the_key():
    cases = pd.DataFrame({"case_id": ["a", "b"], "kind": ["steady", "svg"]})
    with pytest.raises(InputError) as exc:
        library({"cases": cases}, LibraryParams(), FakeContext())
    assert (exc.value.message, exc.value.key) == ("no cases of kind gust to build a library from", "library.kinds")
    with pytest.raises(InputError, match="^library.kinds: no cases of kind gust, svg to build a library from$"):
        library({"cases": cases.assign(kind="steady")}, LibraryParams(kinds=["gust", "svg"]), FakeContext())
