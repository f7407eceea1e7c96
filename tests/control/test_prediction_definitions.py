"""The MPC's prediction model against control/prediction.py's docstrings, typed in here (issue 33; mutmut on
control/prediction.py): what it refuses, with its exact message."""

from __future__ import annotations

import dataclasses

import pytest

from svgpipe.control.prediction import WingPrediction
from svgpipe.synth.truth import resolve_truth

TRUTH = resolve_truth("paper-eq14")


@pytest.mark.parametrize("mode", ["free", "clamped"])
def test_the_wing_prediction_takes_a_free_or_clamped_model(mode):
    wing = WingPrediction(dataclasses.replace(TRUTH.gust_model, mode=mode), 0.01, 5)
    assert wing.O.shape == (5 * 4, wing.n_x)


def test_a_prescribed_model_is_refused_by_name():
    """A prescribed-motion model has no structure to predict the wing's motion with."""
    with pytest.raises(ValueError, match=r"^the prediction model needs a gust model in mode 'free' or 'clamped'$"):
        WingPrediction(dataclasses.replace(TRUTH.gust_model, mode="prescribed"), 0.01, 5)
