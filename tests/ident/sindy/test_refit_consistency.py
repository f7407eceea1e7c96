"""The refit on all cases against its folds' supports (svgpipe.ident.sindy.refit_consistency) and the selection's
pass-over of an inconsistent refit (select_min_aic's fold_supports)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from svgpipe.ident.sindy.refit_consistency import MAX_PASSES, refit_departures
from svgpipe.ident.sindy.selection import select_min_aic
from svgpipe.ident.sindy.stlsq import LsqData

TERMS = ("a", "b", "c")


def sup(cl: str, cm: str) -> np.ndarray:
    """A (2, 3) support from two strings of 0/1, e.g. sup("110", "010")."""
    return np.array([[ch == "1" for ch in cl], [ch == "1" for ch in cm]])


def test_departures_are_terms_every_fold_has_dropped_or_none_has_added():
    folds = [sup("110", "011"), sup("100", "011")]
    assert refit_departures(sup("100", "011"), folds, TERMS) == {}  # between intersection and union: consistent
    assert refit_departures(sup("110", "011"), folds, TERMS) == {}
    out = refit_departures(sup("011", "001"), folds, TERMS)
    assert out == {"dCL": {"added": ["c"], "dropped": ["a"]}, "dCM": {"added": [], "dropped": ["b"]}}


def _data():
    """Targets that make the point of a small threshold keep the tiny third column (the refit differs with it)."""
    rng = np.random.default_rng(3)
    theta = rng.standard_normal((300, 3))
    y = theta @ np.array([[1.0, 0.0], [0.0, 2.0], [0.01, 0.0]]) + 1e-3 * rng.standard_normal((300, 2))
    return LsqData.from_arrays(theta, y)


def _summary(n: int) -> pd.DataFrame:
    """n points, the best first: threshold 1e-4 (keeps c in dC_L') then 0.1 (drops it)."""
    thr = [1e-4] * (n - 1) + [0.1]
    return pd.DataFrame({"normalize": [False] * n, "threshold_CL": thr, "threshold_CM": thr,
                         "alpha_CL": [0.0] * n, "alpha_CM": [0.0] * n,
                         "mean_aic_hat": -10.0 + np.arange(n), "mean_d": [4.0] * (n - 1) + [2.0]})


def test_an_inconsistent_refit_gives_way_to_the_next_point():
    """Point 0's folds' models lack c in dC_L' (say: each fold dropped it); its refit keeps c: not the model scored.
    The next point's refit (a, b) is its folds' support: it is selected, point 0 in passed_over with why."""
    folds = {0: [sup("100", "010"), sup("100", "010")], 1: [sup("100", "010"), sup("100", "010")]}
    chosen = select_min_aic(_summary(2), TERMS, _data(), fold_supports=folds.__getitem__)
    assert chosen.hyperparameters["threshold_CL"] == 0.1 and not chosen.support[0, 2]
    (passed,) = chosen.metadata["passed_over"]
    assert passed["reason"] == "refit-support" and passed["refit_vs_folds"] == {"dCL": {"added": ["c"], "dropped": []}}
    assert "refit_support" not in chosen.metadata
    same = select_min_aic(_summary(2), TERMS, _data())  # without the check: the paper's refit of the best point
    assert same.hyperparameters["threshold_CL"] == 1e-4 and same.support[0, 2]


def test_a_consistent_refit_is_kept_as_before():
    folds = {0: [sup("101", "010"), sup("100", "010")]}  # c in one fold's dC_L': within the union
    chosen = select_min_aic(_summary(2), TERMS, _data(), fold_supports=folds.__getitem__)
    assert chosen.hyperparameters["threshold_CL"] == 1e-4 and "passed_over" not in chosen.metadata


@pytest.mark.parametrize("n", [3, MAX_PASSES + 3])
def test_no_consistent_refit_keeps_the_best_ranked_admissible_one_and_says_so(n):
    """Every point's folds claim (b, c) in dC_M' (the refits never have c there): none is consistent. The first
    admissible point is kept, its metadata says why; at most MAX_PASSES points are tried."""
    calls = []

    def folds(point: int) -> list[np.ndarray]:
        calls.append(point)
        return [sup("111", "011"), sup("111", "011")]

    chosen = select_min_aic(_summary(n), TERMS, _data(), fold_supports=folds)
    assert chosen.hyperparameters["threshold_CL"] == 1e-4
    assert chosen.metadata["refit_support"]["consistent"] is False
    assert chosen.metadata["refit_support"]["refit_vs_folds"]["dCM"]["dropped"] == ["c"]
    assert "passed_over" not in chosen.metadata  # the pass-overs that led back to it are not listed as passed
    assert len(calls) == min(n, MAX_PASSES + 1)


def test_the_cap_on_pass_overs_is_the_documented_25():
    """README ("if none of the first 25 admissible points is consistent, the best-ranked is kept"): each pass-over
    is one refit on all cases, so the cap bounds the cost."""
    assert MAX_PASSES == 25


def test_an_inadmissible_point_before_is_still_listed_when_none_is_consistent():
    def third(coef: np.ndarray) -> np.ndarray:  # the first point (keeps c) is "inadmissible"
        return (coef[:, 0, 2] != 0).astype(np.int64)

    chosen = select_min_aic(_summary(3), TERMS, _data(), inadmissible=third,
                            fold_supports=lambda p: [sup("111", "011")])
    assert chosen.hyperparameters["threshold_CL"] == 0.1
    assert [p["reason"] for p in chosen.metadata["passed_over"]] == ["rhp-pole", "rhp-pole"]
    assert chosen.metadata["refit_support"]["consistent"] is False


def test_the_refit_uses_each_equations_own_alpha():
    """A point with alpha_CL != alpha_CM (the per-equation alpha's points): the refit on all cases is STLSQ of each
    equation with its own alpha, checked against stlsq_gram run with that alpha for both (issue 33, blind set 3
    mutant 13: both equations refit with alpha_CL)."""
    from svgpipe.ident.sindy.stlsq import stlsq_gram

    rng = np.random.default_rng(5)
    theta = rng.standard_normal((400, 3))
    y = theta @ np.array([[1.0, 0.0], [0.5, 2.0], [0.0, 0.05]]) + 1e-3 * rng.standard_normal((400, 2))
    lsq = LsqData.from_arrays(theta, y)
    g, b = lsq.gram
    summary = pd.DataFrame({"normalize": [False], "threshold_CL": [0.03], "threshold_CM": [0.03], "alpha_CL": [0.0],
                            "alpha_CM": [300.0], "mean_aic_hat": [-10.0], "mean_d": [5.0]})
    chosen = select_min_aic(summary, TERMS, lsq)
    by_cl = stlsq_gram(g, b, [0.03, 0.03], [0.0, 0.0], normalize_columns=False, max_iter=20, lsq=lsq)
    by_cm = stlsq_gram(g, b, [0.03, 0.03], [300.0, 300.0], normalize_columns=False, max_iter=20, lsq=lsq)
    assert not np.array_equal(by_cl.support[1], by_cm.support[1])  # the alpha matters for dC_M' here
    np.testing.assert_array_equal(chosen.support[0], by_cl.support[0])
    np.testing.assert_array_equal(chosen.support[1], by_cm.support[1])
    np.testing.assert_allclose(chosen.coefficients[1], by_cm.coefficients[1], rtol=1e-12, atol=1e-15)
    assert chosen.hyperparameters["alpha_CM"] == 300.0
