"""How many models the LPV selection polishes (ident/lpv/select.py), against its docstring (issue 33, blind mutant
set 2 no. 16: polishing the ``n_contenders - 1`` best instead of the ``n_contenders`` best passed every test,
because on the tests' problems the per-(input, state count) bests already made up the difference).

Typed in from ``select_lpv``'s docstring: the contenders -- "per input and state count the best by the
criterion's in-sample companion, and the ``n_contenders`` best overall" -- are polished (and cross-validated for
"cv"); the others keep cv_error = NaN. With ONE input and ONE state count the per-group best is the best
overall, so exactly min(n_contenders, number of candidates) models are polished and cross-validated, whatever
n_contenders. The problem is the orchestration tests' one (one state, p = u in B), with six thresholds so that
the table has three distinct models; about 1 s per selection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from svgpipe.ident.lpv.select import SelectionOptions, run_steps, select_lpv_steps, serial_map
from tests.ident.lpv.test_select_orchestration_properties import CASES  # the orchestration tests' problem


@pytest.mark.parametrize("n_contenders", [1, 2, 3, 5])
def test_exactly_the_n_contenders_best_are_polished_in_one_group(n_contenders):
    opts = SelectionOptions(states=(1,), max_signals=1, n_refit=1, thresholds=(1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 0.3),
                            n_contenders=n_contenders, max_nfev=20, polish_nfev=10, cv_nfev=10, criterion="cv")
    polished = []

    def mapper(func, items, label):
        if "polish" in label:
            polished.extend(items)
        return serial_map(func, items, label)

    sel = run_steps(select_lpv_steps({"u": CASES}, ("p",), opts, mapper=mapper))
    assert {(c.input, c.n_states) for c in sel.candidates} == {("u", 1)}  # one group
    assert len(sel.candidates) >= 3  # the problem is big enough for n_contenders 1..3 to differ
    expected = min(n_contenders, len(sel.candidates))
    assert len(polished) == expected
    validated = [c for c in sel.candidates if np.size(c.cv_errors)]
    assert len(validated) == expected
    assert all(math.isfinite(c.scores["cv"]) for c in validated)
    assert all(math.isinf(c.scores["cv"]) for c in sel.candidates if not np.size(c.cv_errors))
    assert sel.selected in validated
