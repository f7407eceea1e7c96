"""The control stage's config sections accept every value their documented bounds allow and refuse the rest, at
the boundary itself (issue 33; mutmut's survivor: a weight bound ``ge 0`` moved to ``ge 1`` passed every test,
because the defaults are not validated). The bounds, typed in from the sections' docstrings and README: weights
>= 0; 0 < theta_max_deg <= 90, rate_max_deg_per_s > 0; preview distance, noise_std, delay, seed >= 0, bandwidth
> 0; on-off threshold and preview_distance >= 0."""

from __future__ import annotations

import dataclasses

import pytest
from pydantic import ValidationError

from svgpipe.models.controller_file import Weights
from svgpipe.stages.control import LimitsParams, OnOffParams, PreviewParams, WeightsParams

BELOW = -1e-9


@pytest.mark.parametrize("key", [f.name for f in dataclasses.fields(Weights)])
def test_every_weight_may_be_zero_or_small_and_never_negative(key):
    for ok in (0.0, 1e-12, 0.5, 3.0):
        assert getattr(WeightsParams(**{key: ok}), key) == ok
    with pytest.raises(ValidationError, match=key):
        WeightsParams(**{key: BELOW})


@pytest.mark.parametrize(("model", "key", "lowest_ok", "refused"), [
    (LimitsParams, "theta_max_deg", 1e-9, 0.0),
    (LimitsParams, "rate_max_deg_per_s", 1e-9, 0.0),
    (PreviewParams, "distance", 0.0, BELOW),
    (PreviewParams, "noise_std", 0.0, BELOW),
    (PreviewParams, "delay", 0.0, BELOW),
    (PreviewParams, "bandwidth", 1e-9, 0.0),
    (PreviewParams, "seed", 0, -1),
    (OnOffParams, "threshold", 0.0, BELOW),
    (OnOffParams, "preview_distance", 0.0, BELOW),
])
def test_the_lower_bounds_are_where_the_docs_put_them(model, key, lowest_ok, refused):
    for ok in (lowest_ok, 0.5):
        value = int(ok) if key == "seed" else ok
        assert getattr(model(**{key: value}), key) == value
    with pytest.raises(ValidationError, match=key):
        model(**{key: refused})


def test_the_deflection_limit_is_at_most_90_degrees():
    assert LimitsParams(theta_max_deg=90.0).theta_max_deg == 90.0
    with pytest.raises(ValidationError, match="theta_max_deg"):
        LimitsParams(theta_max_deg=90.000001)


def test_the_estimator_default_is_the_documented_filters_one():
    """Blind mutant 30 (issue 33): ``control.estimator`` defaulting to ``kalman`` changed every run's controller and
    passed every test. The default typed in from the README ("The default estimator takes the measurements as they
    are; ``estimator: kalman`` ... smooths noisy ones"), and the config default agrees with the controller file's."""
    from pathlib import Path

    from svgpipe.models.controller_file import ControllerSettings
    from svgpipe.stages.control import ControlParams

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    assert "The default estimator takes the measurements as they are; `estimator: kalman`" in readme
    assert ControlParams().estimator == "filters"
    assert ControllerSettings().estimator == ControlParams().estimator
    assert ControlParams.model_validate({}).estimator == "filters"
