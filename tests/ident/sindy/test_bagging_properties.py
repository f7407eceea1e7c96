"""Properties of the case bootstrap of :func:`svgpipe.ident.sindy.bagging.bagged_coefficients`, whatever the
seed (issue 33, blind mutant 03: drawing from ``ids[0 .. n-2]`` -- the last case never in a bag -- passed the
coverage tests).

The definition, typed in from the module docstring: each bag draws as many cases as there are, **with
replacement, from all cases**. A one-term model (a constant) whose case c has the target (n + 1)^c makes the
draw readable from the bag's refit: with equal row counts, the least-squares constant of a bag is the mean of
its drawn cases' targets, sum_c count_c (n + 1)^c / n, and the counts (each <= n) are its base-(n + 1) digits."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.ident.sindy.bagging import bagged_coefficients
from svgpipe.ident.sindy.stlsq import LsqData

N_CASES = 5
ROWS = 4
HYPER = {"threshold_CL": 0.0, "threshold_CM": 0.0, "alpha": 0.0, "normalize_columns": False, "max_iter": 5}


def _draw_counts(seed: int, n_bags: int) -> np.ndarray:
    """(n_bags, N_CASES): how often each case entered each bag, decoded from the refits."""
    ids = [f"case{c}" for c in range(N_CASES)]
    base = N_CASES + 1
    data = {cid: LsqData.from_arrays(np.ones((ROWS, 1)), np.full((ROWS, 2), float(base ** c)))
            for c, cid in enumerate(ids)}
    rows = dict.fromkeys(ids, ROWS)
    _, refits = bagged_coefficients(data, rows, ids, HYPER, np.ones((2, 1), bool), n_bags=n_bags, seed=seed)
    total = np.rint(refits[:, 0, 0] * N_CASES).astype(np.int64)  # sum_c count_c base^c
    np.testing.assert_allclose(refits[:, 0, 0] * N_CASES, total, atol=1e-6)
    counts = np.stack([(total // base ** c) % base for c in range(N_CASES)], axis=1)
    return counts


@pytest.mark.parametrize("seed", [0, 1, 7, 2026])
def test_every_bag_draws_n_cases_and_every_case_enters_some_bag(seed):
    counts = _draw_counts(seed, n_bags=100)
    assert (counts.sum(axis=1) == N_CASES).all(), "a bag draws as many cases as there are"
    # with replacement from all cases: a given case is missing from all 100 bags with chance (4/5)^500 ~ 1e-49
    assert (counts.sum(axis=0) > 0).all(), f"cases never drawn: {np.flatnonzero(counts.sum(axis=0) == 0)}"
    # uniform: each case drawn once per bag on average (100 bags: 500 draws, binomial sd ~ 9 per case)
    assert np.all(np.abs(counts.sum(axis=0) - 100) < 50)
    # with replacement: some bag draws a case twice (a bag without repeats has chance 5!/5^5 = 3.8 %)
    assert (counts > 1).any()
