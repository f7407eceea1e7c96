"""Tests for svgpipe.ident.lti.fit: ERA on the Jones Wagner function, OKID/ERA on a known LTI system, d2c
against scipy's c2d, the mismatch metrics, and the Fig.-9 diagnosis on the paper-like LPV truth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import cont2discrete

from svgpipe.ident.lti.fit import d2c, era, fit_lti, okid_markov, response_mismatch, simulate_lti
from svgpipe.ident.metrics import nrmse_per_column as nrmse
from svgpipe.physics.lpv import frozen_statespace
from svgpipe.synth.svg_truth import SVG_SCHEDULES, paper_like_svg_truth, svg_angle, synthetic_svg_case


def test_era_on_jones_wagner_markov_parameters():
    """docs/PHYSICS.md: phi(s) = 1 - 0.165 e^{-0.0455 s} - 0.335 e^{-0.3 s} is exactly 2nd order: impulse response
    0.5 delta(s) + 0.0075075 e^{-0.0455 s} + 0.1005 e^{-0.3 s}. Markov parameters Y_0 = 0.5, Y_k = h g(k h)."""
    h = 0.1  # in units of s (reduced time)
    k = np.arange(0, 401)
    Y = h * (0.165 * 0.0455 * np.exp(-0.0455 * k * h) + 0.335 * 0.3 * np.exp(-0.3 * k * h))
    Y[0] = 0.5
    res = era(Y, h, 2, hold="impulse")
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(res.A).real), [-0.3, -0.0455], rtol=1e-9)
    np.testing.assert_allclose(res.D, [[0.5]], rtol=1e-12)
    # the residues: C (sI - A)^{-1} B = 0.0075075/(s + 0.0455) + 0.1005/(s + 0.3)  ->  C B = 0.1080075
    np.testing.assert_allclose((res.C @ res.B).item(), 0.0075075 + 0.1005, rtol=1e-8)
    # Hankel singular values say 2: the third one is round-off
    assert res.hankel_sv[2] < 1e-12 * res.hankel_sv[0]
    assert era(Y, h, None, hold="impulse", sv_rel_tol=1e-8).order == 2


@pytest.mark.parametrize("hold,method", [("foh", "foh"), ("zoh", "zoh")])
def test_d2c_inverts_scipy_c2d(hold, method):
    A = np.array([[-8.0, 2.0], [-3.0, -30.0]])
    B = np.array([[1.0], [4.0]])
    C = np.array([[0.5, -0.2], [0.1, 0.3]])
    D = np.array([[0.05], [-0.02]])
    dt = 2e-3
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), dt, method=method)
    Ac, Bc, Cc, Dc = d2c(Ad, Bd, Cd, Dd, dt, hold)
    # scipy's foh realization uses other state coordinates: compare invariants (poles, D, DC gain)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Ac)), np.sort_complex(np.linalg.eigvals(A)),
                               rtol=1e-9)
    np.testing.assert_allclose(Dc, D, atol=1e-10)
    np.testing.assert_allclose(Cc @ np.linalg.solve(Ac, Bc), C @ np.linalg.solve(A, B), rtol=1e-9)


def test_d2c_rejects_negative_real_discrete_pole():
    with pytest.raises(ValueError, match="negative real axis"):
        d2c(np.array([[-0.5]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[0.0]]), 0.01)


def _known_lti_cases():
    A = np.array([[-12.0, 0.0], [0.0, -45.0]])
    B = np.array([[12.0], [45.0]])
    C = np.array([[-0.3, 0.15], [0.04, -0.02]])
    D = np.array([[0.05], [-0.01]])
    t = np.arange(0.0, 1.5, 1e-3)
    cases = []
    for name in ("fast_step", "slow_ramp", "small_steps"):
        u = svg_angle(t, SVG_SCHEDULES[name])
        # smooth the input a little (a 5 ms first-order lag) so that it is well represented linearly
        u = simulate_lti(np.array([[-200.0]]), np.array([[200.0]]), np.eye(1), np.zeros((1, 1)), t, u)[:, 0]
        cases.append((t, u, simulate_lti(A, B, C, D, t, u)))
    return (A, B, C, D), cases


def test_okid_era_recovers_a_known_lti_system():
    (A, B, C, D), cases = _known_lti_cases()
    # exact data (input linear between samples, 4th-order simulation): OKID/ERA + FOH d2c is exact too
    fit = fit_lti(cases, 2, n_observer=8, n_markov=120, refine=False)
    np.testing.assert_allclose(np.sort(fit.poles.real), [-45.0, -12.0], rtol=1e-6)
    np.testing.assert_allclose(fit.D, D, atol=1e-7)
    np.testing.assert_allclose(fit.C @ np.linalg.solve(fit.A, fit.B), C @ np.linalg.solve(A, B), rtol=1e-6)
    assert max(m.nrmse.max() for m in fit.mismatch) < 1e-6
    # order from the Hankel singular values, and from the Eq.-11 AIC over orders 1..4
    assert fit_lti(cases, "sv", n_observer=8, n_markov=120, sv_rel_tol=1e-5).order == 2
    assert fit_lti(cases, "aic", n_observer=8, n_markov=120, max_order=4).order == 2


def test_okid_markov_parameters_of_a_first_order_system():
    """y_k = 0.9 y_{k-1} + 0.5 u_{k-1} + 0.2 u_k: Y_0 = 0.2, Y_k = (0.5 + 0.9*0.2) 0.9^{k-1}."""
    rng = np.random.default_rng(0)
    u = rng.normal(size=400)
    y = np.zeros_like(u)
    for k in range(len(u)):
        y[k] = (0.9 * y[k - 1] + 0.5 * u[k - 1] if k else 0.0) + 0.2 * u[k]
    Y = okid_markov([(u, y)], n_observer=3, n_markov=10)[:, 0, 0]
    expected = np.r_[0.2, 0.68 * 0.9 ** np.arange(10)]
    np.testing.assert_allclose(Y, expected, atol=1e-10)


def test_response_mismatch_of_scaled_and_delayed_signal():
    t = np.arange(0.0, 2.0, 1e-3)
    y = np.exp(-((t - 0.8) / 0.1) ** 2)
    yhat = 0.8 * np.exp(-((t - 0.8 - 0.0234) / 0.1) ** 2)
    m = response_mismatch(t, y, yhat)
    np.testing.assert_allclose(m.amplitude_ratio, [0.8], rtol=1e-4)  # peaks sampled on the 1 ms grid
    np.testing.assert_allclose(m.lag_s, [0.0234], atol=1e-4)
    assert nrmse(y, y)[0] == 0.0
    assert nrmse(y, 0 * y)[0] == pytest.approx(1.0)


def test_lti_diagnosis_of_the_lpv_truth():
    """The paper's Fig. 9: an LTI model cannot follow the LPV system on all cases at once."""
    model = paper_like_svg_truth()
    t = np.arange(0.0, 2.0 + 1e-9, 2e-3)
    cases = []
    for name in ("slow_ramp", "fast_step", "mid_45", "small_steps"):
        tt, _, u, y = synthetic_svg_case(model, t, svg_angle(t, SVG_SCHEDULES[name]))
        cases.append((tt, u, y))
    fit = fit_lti(cases, 2, n_observer=10, n_markov=150)
    worst = max(m.nrmse.max() for m in fit.mismatch)
    mean = np.mean([m.nrmse for m in fit.mismatch])
    assert worst > 0.05  # clearly not an LTI system
    # ... but a fit: on average at least as good as the truth's own LTI part (frozen at p = 0), a feasible LTI
    # model of the same order; a fitter returning zeros (NRMSE 1) or -y (NRMSE 2) fails here
    A0, B0, C0, D0 = frozen_statespace(model, 0.0)
    frozen = np.mean([nrmse(y, simulate_lti(A0, B0, C0, D0, tt, u)) for tt, u, y in cases])
    assert mean < frozen, (mean, frozen)
    assert np.all(np.linalg.eigvals(fit.A).real < 0)
    for m in fit.mismatch:
        assert np.all(np.isfinite(m.lag_s)) and np.all(m.amplitude_ratio > 0)


def test_diagnosis_tries_another_realisation_when_one_has_no_continuous_equivalent():
    """fit_lti fails on the decimated data (the issue-12 crash); diagnose_lti falls back to the full rate and
    finds the true poles."""
    from nyquist_mode import TRUE_POLES as truth  # tests/support
    from nyquist_mode import nyquist_mode_cases

    from svgpipe.ident.lti.fit import diagnose_lti

    cases = nyquist_mode_cases()
    with pytest.raises(ValueError, match="negative real axis"):
        fit_lti(cases, 2, decimate=5, max_order=4, n_markov=100)
    diag = diagnose_lti(cases, 2, decimate=5, max_order=4, n_markov=100)
    assert diag.fit is not None and diag.attempts[-1] == "order 2, decimate 1: ok"
    assert all("negative real axis" in a for a in diag.attempts[:-1])
    np.testing.assert_allclose(diag.fit.poles, truth, rtol=1e-4)
    by_aic = diagnose_lti(cases, "aic", decimate=5, max_order=3, n_markov=100).fit
    assert by_aic is not None and by_aic.order == 2
    np.testing.assert_allclose(np.sort_complex(by_aic.poles), np.sort_complex(truth), rtol=1e-4)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_batched_state_responses_equal_the_lpv_simulation(n):
    """lti_state_responses (exact FOH through scipy.signal.lfilter, all columns at once) against simulate_lpv
    column by column; inputs that do not start at 0 (the free response of xi_0 = -G1 v_0) included."""
    from svgpipe.ident.lti.responses import lti_state_responses
    from svgpipe.physics.lpv import LpvModel, simulate_lpv

    rng = np.random.default_rng(n)
    t = np.arange(0.0, 0.4, 1e-3)
    A = rng.standard_normal((n, n)) * 30 - 40 * np.eye(n)
    b = rng.standard_normal(n)
    V = np.column_stack([np.sin(7 * t) + 0.3, rng.standard_normal(len(t)).cumsum() * 0.01, t**2])
    X = lti_state_responses(A, b, t, V)
    model = LpvModel.from_lti(A, b[:, None], np.eye(n), np.zeros((n, 1)))
    ref = np.stack([simulate_lpv(model, t, np.zeros(len(t)), V[:, j])[1] for j in range(V.shape[1])], axis=-1)
    np.testing.assert_allclose(X, ref, rtol=0, atol=1e-8 * np.max(np.abs(ref)))


def test_era_is_python_control_s_realization_bit_for_bit():
    """``era`` repeats ``control.eigensys_realization``'s operations without importing python-control: the same
    numbers to the last bit (the LPV fits start from these poles, and the model files must not change)."""
    import control

    from svgpipe.ident.lti.fit import order_from_singular_values

    rng = np.random.default_rng(7)
    A, B, C = np.diag([0.9, 0.95, 0.7]), rng.normal(size=(3, 1)), rng.normal(size=(2, 3))
    markov = np.array([rng.normal(size=(2, 1))] + [C @ np.linalg.matrix_power(A, k) @ B for k in range(60)])
    markov = markov + 1e-5 * rng.normal(size=markov.shape)
    size = (len(markov) - 1) // 2
    for order in (None, 2):
        ours = era(markov, 0.004, order)
        _, sv = control.eigensys_realization(np.transpose(markov, (1, 2, 0)), 1, m=size, n=size)
        r = order_from_singular_values(sv, 1e-3, 8) if order is None else order
        sysd, sv = control.eigensys_realization(np.transpose(markov, (1, 2, 0)), r, m=size, n=size)
        for ours_m, theirs in zip((ours.Ad, ours.Bd, ours.Cd, ours.Dd), (sysd.A, sysd.B, sysd.C, sysd.D),
                                  strict=True):
            assert np.array_equal(ours_m, np.asarray(theirs, dtype=float))
        assert np.array_equal(np.asarray(sv), ours.hankel_sv) and ours.order == r
