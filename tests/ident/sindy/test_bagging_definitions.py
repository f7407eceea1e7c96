"""The bagged refits and the ``uncertainty`` block against their definitions typed in here (issue 33; mutmut on
ident/sindy/bagging.py), on small random data whose every case is known:

- a bag draws len(cases) cases with replacement from ``numpy.random.default_rng([seed, 26])`` (sorted draws), its
  least-squares data is the drawn cases' rows stacked (a case drawn twice enters twice), scaled per sample
  (divided by sqrt of the bag's sample count) for STLSQ; the thresholded coefficients are STLSQ's with the
  hyperparameters (zero off its support), the refits least squares on the given support;
- the block: z = Student's t quantile with n - 1 degrees of freedom times sqrt(n / (n - 1)) for n > 1 resampled
  cases, else the normal quantile; std with ddof 1 over the bags (zero for one bag); interval coef -+ z std;
  inclusion the fraction of bags with a non-zero thresholded coefficient."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm
from scipy.stats import t as student_t

from svgpipe.ident.sindy.bagging import bagged_coefficients, uncertainty_block
from svgpipe.ident.sindy.grid import case_lsq
from svgpipe.ident.sindy.stlsq import LsqData, stlsq_gram

N_TERMS = 4


def _cases(n_cases: int = 6, seed: int = 0) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Cases of different lengths: Theta (n_t, 4) and targets (n_t, 2) of a sparse truth plus noise."""
    rng = np.random.default_rng(seed)
    truth = np.array([[1.0, 0.0, -0.5, 0.02], [0.0, 2.0, 0.0, -0.3]])
    out = {}
    for i in range(n_cases):
        n_t = 40 + 7 * i
        theta = rng.standard_normal((n_t, N_TERMS)) * np.array([1.0, 3.0, 0.5, 10.0])
        out[f"c{i}"] = (theta, theta @ truth.T + 0.05 * rng.standard_normal((n_t, 2)))
    return out


def _typed_in(cases, hyper, support, n_bags, seed):
    """(thresholded, refits) from the definitions above, with the rows stacked by hand."""
    ids = sorted(cases)
    rng = np.random.default_rng([seed, 26])
    stl, ref = [], []
    for _ in range(n_bags):
        draw = [ids[i] for i in np.sort(rng.integers(0, len(ids), len(ids)))]
        theta = np.vstack([cases[c][0] for c in draw])
        y = np.vstack([cases[c][1] for c in draw])
        scale = 1.0 / math.sqrt(len(theta))
        alphas = [hyper.get("alpha_CL", hyper.get("alpha")), hyper.get("alpha_CM", hyper.get("alpha"))]
        res = stlsq_gram((scale * theta).T @ (scale * theta), (scale * theta).T @ (scale * y),
                         [hyper["threshold_CL"], hyper["threshold_CM"]], alphas,
                         normalize_columns=bool(hyper["normalize_columns"]), max_iter=int(hyper.get("max_iter", 20)),
                         lsq=LsqData.from_arrays(scale * theta, scale * y))
        stl.append(np.where(res.support, res.coefficients, 0.0))
        refit = np.zeros(support.shape)
        for i, row in enumerate(support):
            if row.any():
                refit[i, row] = np.linalg.lstsq(theta[:, row], y[:, i], rcond=None)[0]
        ref.append(refit)
    return np.stack(stl), np.stack(ref)


HYPER = {"threshold_CL": 0.1, "threshold_CM": 0.25, "alpha_CL": 1e-3, "alpha_CM": 1e-1, "normalize_columns": False,
         "max_iter": 20}
SUPPORT = np.array([[True, False, True, True], [False, True, False, True]])


@pytest.mark.parametrize("seed", [0, 3])
@pytest.mark.parametrize("hyper", [HYPER, {**HYPER, "normalize_columns": True, "alpha_CM": 3.0},
                                   {"threshold_CL": 1.0, "threshold_CM": 1.0, "alpha": 1e-3,
                                    "normalize_columns": False, "max_iter": 1}])  # (one iteration differs here)
def test_the_bags_are_the_drawn_cases_stacked(seed, hyper):
    cases = _cases()
    data = case_lsq(cases)
    rows = {c: len(th) for c, (th, _) in cases.items()}
    stl, ref = bagged_coefficients(data, rows, sorted(cases), hyper, SUPPORT, n_bags=12, seed=seed)
    want_stl, want_ref = _typed_in(cases, hyper, SUPPORT, 12, seed)
    assert stl.shape == ref.shape == (12, 2, N_TERMS)
    np.testing.assert_allclose(ref, want_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(stl, want_stl, rtol=1e-7, atol=1e-10)
    assert np.all(ref[:, ~SUPPORT] == 0.0)
    assert len({tuple(np.round(r.ravel(), 12)) for r in ref}) > 1  # the bags differ


def test_the_ridge_sees_the_per_sample_scale():
    """With a ridge the per-sample scaling changes STLSQ's answer (the data's Gram over N against alpha); the
    default is the scaled one, as the grid scales a fold."""
    cases = _cases()
    data, rows = case_lsq(cases), {c: len(th) for c, (th, _) in cases.items()}
    hyper = {**HYPER, "alpha_CL": 2.0, "alpha_CM": 2.0, "threshold_CL": 0.3}
    default, _ = bagged_coefficients(data, rows, sorted(cases), hyper, SUPPORT, n_bags=5)
    scaled, _ = bagged_coefficients(data, rows, sorted(cases), hyper, SUPPORT, n_bags=5, seed=0, per_sample=True)
    raw, _ = bagged_coefficients(data, rows, sorted(cases), hyper, SUPPORT, n_bags=5, seed=0, per_sample=False)
    np.testing.assert_array_equal(default, scaled)  # the defaults: seed 0, per sample
    assert not np.allclose(scaled, raw)


@pytest.mark.parametrize("n_cases", [None, 1, 2, 3, 16])
@pytest.mark.parametrize("level", [0.9, 0.95])
def test_the_block_is_its_formulas(n_cases, level):
    rng = np.random.default_rng(5)
    coef = rng.standard_normal((2, N_TERMS))
    refits = coef + 0.1 * rng.standard_normal((7, 2, N_TERMS))
    thresholded = np.where(rng.random((7, 2, N_TERMS)) < 0.6, 1.0, 0.0)  # exactly 1 where included
    block = uncertainty_block(coef, thresholded, refits, level=level, n_cases=n_cases)
    q = 0.5 + level / 2.0
    if n_cases is not None and n_cases > 1:
        z = student_t.ppf(q, n_cases - 1) * math.sqrt(n_cases / (n_cases - 1))
    else:
        z = norm.ppf(q)
    std = np.sqrt(((refits - refits.mean(axis=0)) ** 2).sum(axis=0) / (len(refits) - 1))
    assert block["z"] == pytest.approx(z, rel=1e-12)
    np.testing.assert_allclose(block["std"], std, rtol=1e-12)
    np.testing.assert_allclose(block["lower"], coef - z * std, rtol=1e-12)
    np.testing.assert_allclose(block["upper"], coef + z * std, rtol=1e-12)
    np.testing.assert_array_equal(block["inclusion"], thresholded.mean(axis=0))
    assert block["level"] == level and block["n_bags"] == 7 and np.array_equal(block["bags"], refits)
    assert block["method"] == "case bootstrap, 7 bags: STLSQ inclusion, support-refit normal interval"
    assert uncertainty_block(coef, thresholded, refits, method="mine")["method"] == "mine"


@pytest.mark.parametrize("n_bags", [1, 2])
def test_one_bag_has_no_spread_and_two_have_their_own(n_bags):
    coef = np.array([[1.0, 0.0], [0.0, -2.0]])
    refits = np.stack([coef + 0.1 * k for k in range(n_bags)])
    block = uncertainty_block(coef, refits, refits)
    want = np.zeros_like(coef) if n_bags == 1 else np.full_like(coef, 0.1 / math.sqrt(2.0))
    np.testing.assert_allclose(block["std"], want, rtol=1e-12, atol=1e-15)
    assert np.all(np.isfinite(block["lower"])) and np.all(np.isfinite(block["upper"]))


def test_the_default_is_the_documented_100_bags():
    """README / configs/demo.yaml (``bags: 100``) and N_BAGS' docstring: the std of a coefficient to ~7 %."""
    from svgpipe.ident.sindy.bagging import N_BAGS

    cases = _cases(3)
    data, rows = case_lsq(cases), {c: len(th) for c, (th, _) in cases.items()}
    stl, ref = bagged_coefficients(data, rows, sorted(cases), HYPER, SUPPORT)
    assert N_BAGS == 100 and len(stl) == len(ref) == 100
