"""The LPV criterion registry: the config accepts exactly its names, and each entry gives its formula."""

from __future__ import annotations

from typing import get_args

import numpy as np
import pytest

from svgpipe.ident.lpv.criteria import criterion
from svgpipe.ident.lpv.criterion_registry import CRITERIA, CROSS_VALIDATED, lpv_criterion
from svgpipe.stages.lpv import LpvParams


def test_the_config_allows_exactly_the_registered_criteria() -> None:
    assert CRITERIA == ("bic-eff", "aic-eff", "cv", "eq11", "eq11-cv")  # also the selection table's column order
    assert get_args(LpvParams.model_fields["criterion"].annotation) == CRITERIA
    assert CROSS_VALIDATED == ("cv", "eq11-cv")


@pytest.mark.parametrize(("name", "expected"), [
    ("bic-eff", 400 * np.log(0.01 + 1e-6) + 7 * np.log(400)),
    ("aic-eff", 400 * np.log(0.01 + 1e-6) + 14),
    ("cv", 400 * np.log(0.04 + 1e-6) + 14),
    ("eq11", 2 * np.log(0.01) + 14),
    ("eq11-cv", 2 * np.log(0.04) + 14),
])
def test_each_criterion_is_its_formula(name: str, expected: float) -> None:
    assert criterion(name, 0.01, 0.04, 7, 400.0, floor=1e-6) == pytest.approx(expected, rel=1e-14)


def test_unknown_names_are_refused_with_the_list() -> None:
    with pytest.raises(ValueError, match="expected one of bic-eff, aic-eff, cv, eq11, eq11-cv"):
        lpv_criterion("bic")
    with pytest.raises(ValueError, match="unknown criterion 'aicc-eff'"):
        criterion("aicc-eff", 0.01, 0.04, 7, 400.0)


def test_the_stage_choice_scores_are_registered_in_the_search_criteria_form() -> None:
    from svgpipe.ident.lpv.criteria import rom_loso_criterion
    from svgpipe.ident.lpv.criterion_registry import CHOICES, choice_criterion

    assert CHOICES == ("rom", "rom-loso", "criterion")
    assert get_args(LpvParams.model_fields["choice"].annotation) == CHOICES
    for name in ("rom", "rom-loso"):  # bic-eff's form on the coupled ROM's error
        assert rom_loso_criterion(0.01, 7, 400.0, 1e-6, name) == pytest.approx(
            criterion("bic-eff", 0.01, 0.04, 7, 400.0, floor=1e-6), rel=1e-14)
    assert choice_criterion("rom-loso").cross_validated and not choice_criterion("rom").cross_validated
    with pytest.raises(ValueError, match="expected one of rom, rom-loso"):
        rom_loso_criterion(0.01, 7, 400.0, 1e-6, "criterion")
