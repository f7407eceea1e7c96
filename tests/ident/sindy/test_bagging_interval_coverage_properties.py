"""The bagged intervals of :func:`svgpipe.ident.sindy.bagging.uncertainty_block` have the nominal two-sided
coverage, whatever the level, the number of cases and the bags (issue 33, blind mutant set 2 no. 2: the one-sided
quantile t(level) instead of t(0.5 + level / 2) -- intervals ~18 % too narrow -- survived the package's tests of
6457eeb).

Typed in from the docstrings: the interval is the selected value +- z sigma_b, sigma_b the bags' standard
deviation (ddof 1); without ``n_cases`` z is the two-sided normal quantile, with it the small-sample one: a
two-sided Student-t interval with n - 1 degrees of freedom on the standard error sqrt(n / (n - 1)) sigma_b. So
the probability that a t(n - 1) variable falls within +- z / sqrt(n / (n - 1)) is ``level`` (16 cases, 95 %:
z = 2.13 sqrt(16/15) = 2.20)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm
from scipy.stats import t as student_t

from svgpipe.ident.sindy.bagging import uncertainty_block


@settings(max_examples=60, deadline=None)
@given(level=st.floats(0.5, 0.995), n_cases=st.one_of(st.none(), st.integers(2, 60)),
       n_bags=st.integers(2, 30), seed=st.integers(0, 10_000))
def test_the_interval_has_the_nominal_two_sided_coverage(level, n_cases, n_bags, seed):
    rng = np.random.default_rng(seed)
    coef = rng.normal(size=(2, 4))
    refits = coef + rng.normal(scale=rng.uniform(0.01, 1.0, (2, 4)), size=(n_bags, 2, 4))
    thresholded = refits * (rng.random(refits.shape) < 0.8)
    block = uncertainty_block(coef, thresholded, refits, level=level, n_cases=n_cases)
    lower, upper, std = (np.asarray(block[k]) for k in ("lower", "upper", "std"))
    np.testing.assert_allclose(std, refits.std(axis=0, ddof=1), rtol=1e-12)
    np.testing.assert_allclose((lower + upper) / 2, coef, rtol=1e-12, atol=1e-12)  # symmetric about the value
    z = (upper - lower) / (2 * std)
    np.testing.assert_allclose(z, block["z"], rtol=1e-9)
    if n_cases is None:
        coverage = norm.cdf(block["z"]) - norm.cdf(-block["z"])
    else:
        q = block["z"] / np.sqrt(n_cases / (n_cases - 1))
        coverage = student_t.cdf(q, n_cases - 1) - student_t.cdf(-q, n_cases - 1)
    assert coverage == pytest.approx(level, abs=1e-9)
    assert block["level"] == level and block["n_bags"] == n_bags
    np.testing.assert_array_equal(block["inclusion"], (thresholded != 0).mean(axis=0))


def test_sixteen_cases_at_95_percent_is_the_documented_2_20():
    refits = np.random.default_rng(0).normal(size=(50, 2, 3))
    assert uncertainty_block(np.zeros((2, 3)), refits, refits, n_cases=16)["z"] == pytest.approx(2.20, abs=5e-3)
