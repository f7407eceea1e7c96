"""The ranking of the scored grid points (:func:`svgpipe.ident.sindy.selection.ranked_points`) against the
documented tie-break, on random summaries full of ties (issue 33, blind mutant set 2 no. 6: ties broken to the
SMALLER threshold_CL passed every test, the refit on all cases then using another threshold).

Typed in from the module docstring of :mod:`svgpipe.ident.sindy.selection`: lowest mean AIC-hat first; ties:
"smaller mean d, then larger threshold_CL, larger threshold_CM, larger alpha_CL, larger alpha_CM, normalize True
before False"; the unusable points (NaN or +inf mean AIC-hat: diverged or not admitted) are left out, -inf (exact
simulations) is the best there is. The values are drawn from small sets so that every key decides somewhere."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.ident.sindy.selection import AllDivergedError, best_point, ranked_points

ROW = st.tuples(st.sampled_from([-np.inf, -3.0, 1.5, 1.5, np.inf, np.nan]), st.sampled_from([2.0, 3.0, 3.5]),
                st.sampled_from([0.01, 0.02, 0.05]), st.sampled_from([0.01, 0.02]), st.sampled_from([0.0, 1e-3]),
                st.sampled_from([0.0, 1e-3]), st.booleans())
COLS = ["mean_aic_hat", "mean_d", "threshold_CL", "threshold_CM", "alpha_CL", "alpha_CM", "normalize"]


def _expected(rows: list[tuple]) -> list[int]:
    usable = [i for i, r in enumerate(rows) if not (np.isnan(r[0]) or r[0] == np.inf)]
    return sorted(usable, key=lambda i: (rows[i][0], rows[i][1], -rows[i][2], -rows[i][3], -rows[i][4], -rows[i][5],
                                         not rows[i][6], i))


@settings(max_examples=100, deadline=None)
@given(rows=st.lists(ROW, min_size=1, max_size=30, unique=True))
def test_the_ranking_is_the_documented_order(rows):
    summary = pd.DataFrame(rows, columns=COLS)
    summary["reason"] = ""
    expected = _expected(rows)
    if not expected:  # every point diverged or was not admitted: no model to select
        with pytest.raises(AllDivergedError):
            ranked_points(summary)
        return
    ranked = ranked_points(summary)
    assert list(ranked.index) == expected
    assert best_point(summary).name == expected[0]
