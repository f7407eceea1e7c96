"""STLSQ from Gram matrices against pysindy 2.1.0's STLSQ (the reference implementation)."""

from __future__ import annotations

import warnings

import numpy as np
import pysindy as ps
import pytest
from threadpoolctl import threadpool_limits

from svgpipe.ident.sindy.stlsq import LsqData, gram, least_squares_gram, refit_support, stlsq_batch, stlsq_gram


def _dataset(n: int = 1500, p: int = 10, seed: int = 1, collinear: float = 0.0):
    """Regression with column scales over 6 decades, correlated columns and two sparse equations whose
    coefficients differ by orders of magnitude (as dC_L/dt and dC_M/dt do)."""
    rng = np.random.default_rng(seed)
    scales = 10.0 ** rng.uniform(-3, 3, p)
    base = rng.standard_normal((n, p))
    base[:, 3] += 0.8 * base[:, 2]
    base[:, 6] += 0.5 * base[:, 5] - 0.3 * base[:, 1]
    if collinear:  # near-dependent columns, like theta'' and z_W'(theta') in the Eq. 13 library
        base[:, 8] = base[:, 7] + collinear * base[:, 8]
    x = base * scales
    xi = np.zeros((2, p))
    xi[0, [1, 4, 7]] = [2.0, -0.5, 0.01]
    xi[1, [0, 4, 9]] = [0.3, 1.5, -4.0]
    xi = xi / scales
    y = x @ xi.T + 0.05 * rng.standard_normal((n, 2))
    return x, y


def _pysindy(x, y, threshold, alpha, normalize):
    opt = ps.STLSQ(threshold=threshold, alpha=alpha, normalize_columns=normalize, unbias=True)
    # one BLAS thread: small problems, and threads oversubscribe a loaded 2-core machine badly
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")
        opt.fit(x, y)
    return opt.coef_, opt.ind_


def _assert_same(ours_coef, ours_sup, ref_coef, ref_ind):
    np.testing.assert_array_equal(ours_sup, ref_ind)
    np.testing.assert_array_equal(ours_coef != 0, ref_coef != 0)
    sup = ref_coef != 0
    rel = np.abs(ours_coef[sup] - ref_coef[sup]) / np.abs(ref_coef[sup])
    assert rel.max(initial=0.0) < 1e-8


@pytest.mark.parametrize(("normalize", "collinear"), [(False, 0.0), (True, 0.0), (True, 1e-4)])
def test_parity_with_pysindy_over_a_grid(normalize, collinear):
    x, y = _dataset(collinear=collinear)
    g, b = gram(x, y)
    lsq = LsqData.from_arrays(x, y)
    if collinear:
        assert np.linalg.cond(x / np.linalg.norm(x, axis=0)) > 1e4  # Gram-only refit would lose ~1e-8
    thresholds = np.logspace(-4, 1, 13)
    alphas = np.logspace(-8, 0, 9)
    tt, aa = (v.ravel() for v in np.meshgrid(thresholds, alphas, indexing="ij"))
    res = stlsq_batch(g, b, tt, aa, normalize_columns=normalize, lsq=lsq)
    supports = set()
    for k in range(tt.size):
        ref_coef, ref_ind = _pysindy(x, y, tt[k], aa[k], normalize)
        _assert_same(res.coefficients[k], res.support[k], ref_coef, ref_ind)
        supports.add(res.support[k].tobytes())
    assert len(supports) >= 8  # the grid really crosses many supports (the test is not vacuous)


def test_raw_collinear_grid_same_supports_and_exact_least_squares():
    """Raw (unnormalized) columns over 6 decades AND near-collinear: the problem's condition number is
    ~1e10 and pysindy's own refit (lstsq on the raw columns) loses up to all digits of the smallest
    coefficients, so coefficient parity with it is meaningless there. Supports still agree at every point,
    and our coefficients equal the least-squares solution computed on equilibrated columns."""
    x, y = _dataset(collinear=1e-4)
    g, b = gram(x, y)
    lsq = LsqData.from_arrays(x, y)
    n = np.linalg.norm(x, axis=0)
    thresholds = np.logspace(-4, 1, 13)
    alphas = np.logspace(-8, 0, 5)
    tt, aa = (v.ravel() for v in np.meshgrid(thresholds, alphas, indexing="ij"))
    res = stlsq_batch(g, b, tt, aa, normalize_columns=False, lsq=lsq)
    for k in range(tt.size):
        _, ref_ind = _pysindy(x, y, tt[k], aa[k], False)
        np.testing.assert_array_equal(res.support[k], ref_ind)
        for e in range(2):
            s = res.support[k, e]
            if s.any():
                exact = np.linalg.lstsq(x[:, s] / n[s], y[:, e], rcond=None)[0] / n[s]
                np.testing.assert_allclose(res.coefficients[k, e, s], exact, rtol=1e-9)


def test_per_equation_thresholds_equal_separate_pysindy_fits():
    x, y = _dataset(seed=3)
    g, b = gram(x, y)
    lsq = LsqData.from_arrays(x, y)
    for normalize in (False, True):
        for thr in ([1e-3, 0.5], [0.3, 1e-2], [2.0, 0.0]):
            ours = stlsq_gram(g, b, thr, 1e-4, normalize_columns=normalize, lsq=lsq)
            for e in range(2):
                ref_coef, ref_ind = _pysindy(x, y[:, [e]], thr[e], 1e-4, normalize)
                _assert_same(ours.coefficients[e], ours.support[e], ref_coef[0], ref_ind[0])


def test_shared_threshold_scalar_equals_batch_point():
    x, y = _dataset(seed=4)
    g, b = gram(x, y)
    one = stlsq_gram(g, b, 0.05, 1e-3, normalize_columns=False)
    ref_coef, ref_ind = _pysindy(x, y, 0.05, 1e-3, False)
    _assert_same(one.coefficients, one.support, ref_coef, ref_ind)
    assert one.converged.all() and (one.n_iter >= 1).all()


def test_everything_thresholded_away_gives_zero_like_pysindy():
    x, y = _dataset(seed=5)
    g, b = gram(x, y)
    res = stlsq_gram(g, b, 1e12, 1e-3)
    ref_coef, _ = _pysindy(x, y, 1e12, 1e-3, False)
    assert not res.support.any() and not ref_coef.any()
    np.testing.assert_array_equal(res.coefficients, 0.0)


def test_refit_and_least_squares_match_lstsq():
    x, y = _dataset(seed=6)
    g, b = gram(x, y)
    rng = np.random.default_rng(0)
    sup = rng.random((2, x.shape[1])) < 0.5
    n = np.linalg.norm(x, axis=0)  # the reference solves on equilibrated columns (scale-invariant)
    for lsq, rtol in ((None, 1e-9), (LsqData.from_arrays(x, y), 1e-11)):
        coef = refit_support(g, b, sup, lsq=lsq)
        for e in range(2):
            s = sup[e]
            ref = np.linalg.lstsq(x[:, s] / n[s], y[:, e], rcond=None)[0]
            _assert_close_normwise(coef[e, sup[e]] * n[s], ref, rtol)
            assert not coef[e, ~sup[e]].any()
        full = least_squares_gram(g, b, lsq=lsq)
        ref = np.linalg.lstsq(x / n, y, rcond=None)[0].T
        for e in range(2):
            _assert_close_normwise(full[e] * n, ref[e], rtol)


def _assert_close_normwise(actual: np.ndarray, desired: np.ndarray, rtol: float) -> None:
    """Equal to ``rtol`` of the solution's largest entry, in the equilibrated variables: the accuracy a
    backward-stable solve promises (a per-entry rtol on a coefficient 1e-6 of the largest fails on the BLAS's
    rounding, 2e-16 absolute, from one machine to the next)."""
    np.testing.assert_allclose(actual, desired, rtol=rtol, atol=rtol * np.abs(desired).max())


def test_lsq_data_combines_like_stacked_data():
    x, y = _dataset(n=300, seed=7)
    parts = [LsqData.from_arrays(x[i:i + 100], y[i:i + 100]) for i in (0, 100, 200)]
    whole = LsqData.combine(parts)
    g, b = gram(x, y)
    np.testing.assert_allclose(whole.gram[0], g, rtol=1e-12, atol=1e-12 * np.abs(g).max())
    np.testing.assert_allclose(whole.gram[1], b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
    # fewer rows than columns: the factor is padded to a square
    small = LsqData.from_arrays(x[:3], y[:3])
    assert small.factor.shape == (12, 12) and small.r.shape == (10, 10) and small.z.shape == (10, 2)


def test_non_convergence_is_flagged():
    # one iteration cannot settle a support that must shrink in several steps
    x, y = _dataset(seed=2)
    g, b = gram(x, y)
    res = stlsq_gram(g, b, 0.3, 1e-6, max_iter=1)
    full = stlsq_gram(g, b, 0.3, 1e-6, max_iter=20)
    assert full.converged.all()
    changed = (res.support != full.support).any(axis=1)
    # an equation whose support was still changing after its only iteration is not converged
    assert (~res.converged >= changed).all()
    assert (~res.converged).any()


def test_bad_arguments():
    g, b = gram(*_dataset(n=50))
    with pytest.raises(ValueError):
        stlsq_gram(g, b, -1.0, 0.1)
    with pytest.raises(ValueError):
        stlsq_batch(g, b, np.ones((3, 3)), [0.1, 0.1, 0.1])
    with pytest.raises(ValueError):
        stlsq_gram(g[:3], b, 0.1, 0.1)


def test_without_unbias_the_ridge_coefficients_match_pysindy():
    x, y = _dataset(seed=8)
    g, b = gram(x, y)
    for normalize in (False, True):
        for thr, alpha in ((1e-3, 1e-2), (0.05, 10.0), (0.5, 1e-5)):
            ours = stlsq_gram(g, b, thr, alpha, normalize_columns=normalize, unbias=False)
            opt = ps.STLSQ(threshold=thr, alpha=alpha, normalize_columns=normalize, unbias=False)
            with warnings.catch_warnings(), threadpool_limits(1):
                warnings.simplefilter("ignore")
                opt.fit(x, y)
            np.testing.assert_array_equal(ours.support, opt.ind_)
            np.testing.assert_allclose(ours.coefficients, opt.coef_, rtol=1e-8, atol=0)


def test_per_equation_alphas_equal_separate_pysindy_fits():
    """alphas (n_points, n_targets): each target is pysindy's STLSQ with its own threshold and alpha."""
    x, y = _dataset()
    thr = np.array([[0.05, 0.2], [0.01, 0.01]])
    al = np.array([[1e-4, 10.0], [1.0, 0.0]])
    for normalize in (False, True):
        res = stlsq_batch(x.T @ x, x.T @ y, thr, al, normalize_columns=normalize)
        for k in range(2):
            for e in range(2):
                ref_coef, ref_ind = _pysindy(x, y[:, [e]], thr[k, e], al[k, e], normalize)
                _assert_same(res.coefficients[k, [e]], res.support[k, [e]], ref_coef, ref_ind)
    one = stlsq_gram(x.T @ x, x.T @ y, [0.05, 0.2], [1e-4, 10.0])
    res = stlsq_batch(x.T @ x, x.T @ y, thr[:1], al[:1])
    np.testing.assert_array_equal(one.coefficients, res.coefficients[0])
    with pytest.raises(ValueError, match="alphas shape"):
        stlsq_batch(x.T @ x, x.T @ y, [0.1], np.ones((1, 3)))
