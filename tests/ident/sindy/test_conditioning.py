"""The condition of a selected model's equilibrated columns (issue 26, section 2)."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.ident.sindy.conditioning import column_conditions
from svgpipe.ident.sindy.stlsq import LsqData


def test_condition_of_scaled_orthogonal_columns_is_one_and_of_near_collinear_ones_large() -> None:
    rng = np.random.default_rng(0)
    n = 400
    a, b = rng.standard_normal(n), rng.standard_normal(n)
    b -= a * (a @ b) / (a @ a)  # exactly orthogonal to a
    eps = 1e-3
    near = a + eps * b * np.linalg.norm(a) / np.linalg.norm(b)  # angle ~eps to a
    theta = np.column_stack([1e4 * a, 1e-3 * b, near])  # scales do not count (equilibrated)
    lsq = LsqData.from_arrays(theta, np.zeros((n, 2)))
    support = np.array([[True, True, False], [True, False, True]])
    cl, cm = column_conditions(lsq, support)
    assert cl == pytest.approx(1.0, rel=1e-9)
    assert cm == pytest.approx(2.0 / eps, rel=1e-3)  # singular values sqrt(1 +- cos) of unit columns at angle eps
    single, empty = column_conditions(lsq, np.array([[False, True, False], [False, False, False]]))
    assert single == 1.0 and np.isnan(empty)


def test_an_empty_equation_does_not_end_the_list_and_a_zero_column_is_singular() -> None:
    """One figure per equation whatever comes before it; a selected column that is zero over the data (no
    information at all) makes the equation's columns singular: inf, without a numerical warning."""
    import warnings

    rng = np.random.default_rng(1)
    theta = np.column_stack([rng.standard_normal(50), rng.standard_normal(50), np.zeros(50)])
    lsq = LsqData.from_arrays(theta, np.zeros((50, 2)))
    empty_first = column_conditions(lsq, np.array([[False, False, False], [True, True, False]]))
    assert len(empty_first) == 2 and np.isnan(empty_first[0]) and 1.0 <= empty_first[1] < 10.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning of a division by zero
        singular = column_conditions(lsq, np.array([[True, False, True], [False, True, True]]))
    assert singular == [float("inf"), float("inf")]


def test_the_warning_threshold_is_the_documented_100() -> None:
    """The module docstring's reasoning (noise-to-signal ~1e-3 moves coefficients by >= 10 % above 100)."""
    from svgpipe.ident.sindy import conditioning

    assert conditioning.COND_WARN == 100.0 and "``COND_WARN`` = 100" in conditioning.__doc__
