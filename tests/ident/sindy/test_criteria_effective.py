"""The effective-sample criteria of svgpipe.ident.sindy.criteria (aic-eff, aicc-eff, bic-eff) and their wiring into the
grid's scoring: effective sample counts against theory, scores against hand computations."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.ident.sindy.criteria import (
    CRITERIA,
    aic_hat,
    criterion_score,
    criterion_scores,
    effective_sample_count,
    reference_samples,
    residual_statistics,
    resolution_floor,
)
from svgpipe.ident.sindy.grid import GridModel, GridResult, grid_points
from svgpipe.ident.sindy.scores import score_supports
from svgpipe.ident.sindy.simulator import EvalCase


def test_effective_samples_of_white_noise_is_about_n():
    rng = np.random.default_rng(0)
    for n in (500, 4000):
        counts = [effective_sample_count(rng.standard_normal(n)) for _ in range(20)]
        assert 0.85 * n < np.mean(counts) <= n


@pytest.mark.parametrize("rho", [0.5, 0.9])
def test_effective_samples_of_ar1_matches_theory(rho):
    """AR(1): rho_k = rho^k, so n / (1 + 2 sum rho^2k) = n (1 - rho^2) / (1 + rho^2)."""
    rng = np.random.default_rng(1)
    n = 20000
    e = rng.standard_normal(n + 1000)
    x = np.empty_like(e)
    x[0] = e[0]
    for i in range(1, e.size):
        x[i] = rho * x[i - 1] + e[i]
    x = x[1000:]
    theory = n * (1 - rho**2) / (1 + rho**2)
    assert effective_sample_count(x) == pytest.approx(theory, rel=0.12)


def test_effective_samples_of_smooth_and_oscillating_errors_are_few():
    t = np.linspace(0.0, 1.0, 4000)
    # a sinusoid is two numbers (amplitude and phase), a smooth bump about one, a bias one
    assert effective_sample_count(np.sin(2 * np.pi * 21 * t)) < 6
    assert effective_sample_count(np.exp(-((t - 0.4) / 0.1) ** 2)) < 20
    assert effective_sample_count(np.full(4000, 0.3)) < 3
    assert effective_sample_count(np.zeros(10)) == 10.0
    # white noise on top of a smooth error: in between, growing with the noise share
    rng = np.random.default_rng(2)
    smooth = np.exp(-((t - 0.4) / 0.1) ** 2)
    noise = rng.standard_normal(t.size)
    mixed = [effective_sample_count(smooth + a * noise) for a in (0.01, 0.1, 1.0)]
    assert mixed[0] < mixed[1] < mixed[2] < 4000


def test_residual_statistics_by_hand():
    t = np.linspace(0.0, 2.0, 2001)
    x1 = np.column_stack([np.sin(3 * t), 0.2 * np.cos(t)])
    x2 = np.column_stack([t, -t**2])
    xh1 = x1 * np.array([0.9, 0.5])  # relative errors 0.01 and 0.25 exactly
    xh2 = x2 * np.array([0.8, 1.0])  # 0.04 and 0
    st = residual_statistics([t, t], [x1, x2], [xh1, xh2])
    np.testing.assert_allclose(st[0], [(0.01 + 0.04) / 2, 0.25 / 2], rtol=1e-12)
    assert st[1, 0] == pytest.approx(effective_sample_count(0.1 * x1[:, 0]) + effective_sample_count(0.2 * x2[:, 0]))
    np.testing.assert_array_equal(st[2], resolution_floor([t, t], [x1, x2]))
    bad = xh2.copy()
    bad[3, 1] = np.nan
    st = residual_statistics([t, t], [x1, x2], [xh1, bad], floor=[1.0, 2.0])
    assert np.isinf(st[0]).all() and (st[1] == 0).all() and list(st[2]) == [1.0, 2.0]
    with pytest.raises(ValueError):
        residual_statistics(t, [np.zeros((2001, 2))], [np.ones((2001, 2))])


def test_resolution_floor_of_a_sinusoid():
    """x = sin(w t): x'' = -w^2 x, so delta = dt^2 w^2 / 12 exactly (up to the SG derivative's accuracy)."""
    dt, w = 1e-3, 40.0  # well inside the 11-sample cubic fit's pass band
    t = np.arange(0.0, 1.0, dt)
    x = np.column_stack([np.sin(w * t), 0.1 * np.sin(2 * w * t)])
    np.testing.assert_allclose(resolution_floor(t, [x]), [(dt**2 * w**2 / 12) ** 2, (dt**2 * 4 * w**2 / 12) ** 2],
                               rtol=0.03)
    assert (resolution_floor(t[:5], [x[:5]]) == 0).all()


def test_criterion_scores_by_hand():
    # three models, two states: errors, effective samples and the (shared) floor per state
    stats = np.array([
        [[1e-3, 1e-2], [50.0, 40.0], [1e-6, 2e-6]],
        [[5e-4, 2e-2], [900.0, 30.0], [1e-6, 2e-6]],    # the best in state 0: reference n_0 = 900
        [[2e-3, 5e-3], [10.0, 700.0], [1e-6, 2e-6]],    # the best in state 1: reference n_1 = 700
    ])
    d = np.array([[1, 1], [2, 1], [1, 3]])
    np.testing.assert_array_equal(reference_samples(stats), [900.0, 700.0])
    n = np.array([900.0, 700.0])
    fit = (n * np.log(stats[:, 0] + stats[:, 2])).sum(axis=1)
    np.testing.assert_allclose(criterion_scores("aic-eff", stats, d), fit + 2 * d.sum(axis=1))
    np.testing.assert_allclose(criterion_scores("bic-eff", stats, d), fit + (d * np.log(n)).sum(axis=1))
    aicc = fit + (2 * d + 2 * d * (d + 1) / (n - d - 1)).sum(axis=1)
    np.testing.assert_allclose(criterion_scores("aicc-eff", stats, d), aicc)
    # a given reference replaces the fold's own; AICc's room is clipped at one sample
    np.testing.assert_allclose(criterion_scores("aicc-eff", stats, d, reference=[3.0, 3.0]),
                               (3.0 * np.log(stats[:, 0] + stats[:, 2])).sum(axis=1)
                               + (2 * d + 2 * d * (d + 1) / np.maximum(3.0 - d - 1, 1.0)).sum(axis=1))
    # a non-finite model: +inf, and it is not the reference
    stats[1, 0, 0] = np.inf
    scores = criterion_scores("bic-eff", stats, d)
    assert np.isinf(scores[1]) and np.isfinite(scores[[0, 2]]).all()
    np.testing.assert_array_equal(reference_samples(stats), [50.0, 700.0])
    with pytest.raises(ValueError):
        criterion_scores("eq11", stats, d)


def test_criterion_score_of_one_model():
    t = np.linspace(0.0, 1.0, 501)
    x = np.column_stack([np.sin(4 * t), 0.3 * t])
    xh = x * np.array([0.9, 0.95])
    assert criterion_score("eq11", t, [x], [xh], [1, 2]) == aic_hat(t, [x], [xh], 3)
    st = residual_statistics(t, [x], [xh])
    eps = st[0] + st[2]
    value = criterion_score("bic-eff", t, [x], [xh], [1, 2], reference=[100.0, 80.0])
    assert value == pytest.approx(100 * np.log(eps[0]) + 80 * np.log(eps[1]) + np.log(100) + 2 * np.log(80))
    assert set(CRITERIA) == {"eq11", "aic-eff", "aicc-eff", "bic-eff"}
    with pytest.raises(ValueError):
        criterion_score("hqic", t, [x], [xh], [1, 2])


class ScaledCopies:
    """A simulator returning x * (1 - coefficient[0, 0]) for every case (no ROM), picklable."""

    def __call__(self, coefficients, cases):
        c = np.asarray(coefficients)[:, 0, 0]
        return [(1 - c)[:, None, None] * case.x[None] for case in cases], np.zeros((c.size, len(cases)), bool)


def test_score_supports_scores_each_fold_with_its_reference():
    """The grid's scoring with an effective-sample criterion equals criterion_scores on the fold's residual
    statistics with the fold's reference (the effective samples of its best model per state, found chunk by
    chunk); chunking does not change it; eq11 stays Eq. 11."""
    t = np.linspace(0.0, 1.0, 401)
    rng = np.random.default_rng(4)
    cases = [EvalCase(f"c{i}", t, np.column_stack([np.sin((3 + i) * t) + 0.01 * rng.standard_normal(t.size),
                                                   0.2 * np.cos(t)])) for i in range(2)]
    models = []
    for k, e in enumerate([0.3, 0.1, 0.05, 0.02]):
        coef = np.zeros((2, 3))
        coef[0, 0] = e
        sup = np.zeros((2, 3), bool)
        sup[0, : k % 3 + 1] = True
        sup[1, 0] = True
        models.append(GridModel(sup, coef))
    pts = grid_points([0.1], [1e-3], normalize=(True,), per_equation=False)
    grid = GridResult(("a", "b", "c"), pts[["normalize", "alpha_CL", "alpha_CM", "threshold_CL", "threshold_CM"]],
                      np.zeros((1, 1), np.int64), (tuple(models),), np.ones((1, 1), bool))
    sim = ScaledCopies()
    for chunk in (1, 3, 256):
        scores = score_supports(grid, [cases], sim, chunk_size=chunk, criterion="bic-eff")
        xhat, _ = sim(np.stack([m.coefficients for m in models]), cases)
        stats = np.stack([residual_statistics([c.t for c in cases], [c.x for c in cases], [xh[m] for xh in xhat])
                          for m in range(len(models))])
        d = np.array([m.support.sum(axis=1) for m in models])
        np.testing.assert_allclose(scores.aic_hat[0], criterion_scores("bic-eff", stats, d))
        np.testing.assert_allclose(scores.reference[0], reference_samples(stats))
        np.testing.assert_allclose(scores.stats[0][:, [0, 2]], stats[:, [0, 2]])  # counts: only the best's
    eq11 = score_supports(grid, [cases], sim, criterion="eq11")
    assert eq11.stats is None and eq11.reference is None
    np.testing.assert_allclose(eq11.aic_hat[0], [aic_hat(t, [c.x for c in cases], [xh[m] for xh in xhat],
                                                          models[m].d) for m in range(len(models))])
