"""The integral (derivative-free) form: exact running integrals, the same Xi as the derivative form, and the
fast grid path equal to pysindy's STLSQ on the integral-form data."""

from __future__ import annotations

import warnings

import numpy as np
import pysindy as ps
import pytest
from scipy.integrate import solve_ivp
from threadpoolctl import threadpool_limits

from svgpipe.ident.sindy.folds import Fold
from svgpipe.ident.sindy.grid import case_lsq, fold_lsq, stlsq_grid
from svgpipe.ident.sindy.integral_form import (
    INTEGRAL_TARGETS,
    integral_column_name,
    integral_features,
    integrated_inputs,
    running_integral,
)
from svgpipe.ident.sindy.library import TARGETS, case_features, eq13_inputs, library_terms, targets_of
from svgpipe.ident.sindy.stlsq import LsqData
from svgpipe.physics.reference import Reference
from svgpipe.physics.term_registry import EQ13_INPUTS, input_signals

EQ13 = EQ13_INPUTS  # the paper's inputs (the term registry may hold more)
REF = Reference()
B, U = 1.77, 70.0


def _motion(t, phase=0.0, scale=1.0):
    """Smooth motion starting at rest (t^3 onsets) and a 1-cos gust; analytic derivatives."""
    w1, w2 = 9.0 + phase, 4.0
    env = 1.0 - np.exp(-((t / 0.1) ** 3))
    denv = 3 * t**2 / 0.1**3 * np.exp(-((t / 0.1) ** 3))
    d2env = (6 * t / 0.1**3 - 9 * t**4 / 0.1**6) * np.exp(-((t / 0.1) ** 3))
    th = scale * 0.02 * env * np.sin(w1 * t)
    th_d = scale * 0.02 * (denv * np.sin(w1 * t) + env * w1 * np.cos(w1 * t))
    th_dd = scale * 0.02 * (d2env * np.sin(w1 * t) + 2 * denv * w1 * np.cos(w1 * t) - env * w1**2 * np.sin(w1 * t))
    h = scale * 0.05 * env * np.sin(w2 * t) ** 2
    h_d = scale * 0.05 * (denv * np.sin(w2 * t) ** 2 + env * w2 * np.sin(2 * w2 * t))
    h_dd = scale * 0.05 * (d2env * np.sin(w2 * t) ** 2 + 2 * denv * w2 * np.sin(2 * w2 * t)
                           + env * 2 * w2**2 * np.cos(2 * w2 * t))
    hg, t0 = 13.9, 0.05
    tg = 2 * hg / U
    on = (t >= t0) & (t <= t0 + tg)
    wg = np.pi * U / hg
    ug = np.where(on, 7.62 / 2 * (1 - np.cos(wg * (t - t0))), 0.0)
    ugd = np.where(on, 7.62 / 2 * wg * np.sin(wg * (t - t0)), 0.0)
    return {"h": h, "h_dot": h_d, "h_ddot": h_dd, "theta": th, "theta_dot": th_d, "theta_ddot": th_dd,
            "u_g": scale * ug, "u_g_dot": scale * ugd}


def test_running_integral_is_the_trapezoidal_rule_from_zero():
    t = np.array([0.0, 0.1, 0.3, 0.4])
    x = np.column_stack([np.ones(4), t, t**2])
    out = running_integral(x, t)
    np.testing.assert_allclose(out[:, 0], t)  # exact for constants and linear functions
    np.testing.assert_allclose(out[:, 1], t**2 / 2)
    # t^2 by hand: trapezoids 0.5*0.1*(0+0.01), 0.5*0.2*(0.01+0.09), 0.5*0.1*(0.09+0.16)
    np.testing.assert_allclose(out[:, 2], np.cumsum([0.0, 0.0005, 0.01, 0.0125]))
    with pytest.raises(ValueError):
        running_integral(np.ones(3), t)


def test_exact_integrals_match_quadrature_of_the_derivative_form_columns():
    """Each integrated Eq. 13 input equals the integral of its derivative-form column (the filter ODEs
    and the motion integrated here by solve_ivp, independently of the package's filters)."""
    t = np.arange(0.0, 0.6 + 1e-12, 2e-4)
    sig = _motion(t)
    exact = integrated_inputs(t, sig, REF)
    deriv = eq13_inputs(t, sig, REF)
    assert set(exact) == {s.name for s in input_signals() if s.integral is not None} >= set(EQ13)
    fine = running_integral(np.column_stack([deriv[k] for k in exact]), t)
    for j, name in enumerate(exact):
        scale = np.max(np.abs(fine[:, j]))
        assert scale > 0
        # the trapezoidal rule of the derivative-form column converges to the exact integral at O(dt^2)
        np.testing.assert_allclose(exact[name], fine[:, j], atol=2e-4 * scale, err_msg=name)
        assert exact[name][0] == 0.0
    np.testing.assert_allclose(exact["theta_dot"], sig["theta"] - sig["theta"][0])
    np.testing.assert_allclose(exact["h_ddot_b"], (sig["h_dot"] - sig["h_dot"][0]) / B)

    # z_W(theta) from the filter ODE (Jones: phi0 = 0.5, A = (0.165, 0.335), beta = (0.0455, 0.3))
    a = np.array([0.0455, 0.3]) * U / B
    c = np.array([0.165, 0.335]) * a

    def rhs(tt, w):
        return -a * w + c * np.interp(tt, t, sig["theta"])

    sol = solve_ivp(rhs, (0, t[-1]), np.zeros(2), t_eval=t, rtol=1e-10, atol=1e-14, max_step=1e-3)
    z = 0.5 * sig["theta"] + sol.y.sum(axis=0)
    np.testing.assert_allclose(exact["zW_dot_theta"], z - z[0], atol=1e-7 * np.max(np.abs(z)))


def test_case_features_integral_form_has_the_same_coefficients():
    """A model x' = Theta Xi integrated exactly from rest: the derivative form regresses x' and the integral
    form x on I[Theta], both give Xi back (states in the library: the feedback terms are trapezoidal)."""
    t = np.arange(0.0, 0.8 + 1e-12, 5e-4)
    sig = _motion(t)
    terms = library_terms()
    xi = np.zeros((2, len(terms)))
    xi[0, [terms.index("dCL"), terms.index("h_ddot_b"), terms.index("zK_dot_ug_uinf")]] = [-3.0, -0.0992, 6.21]
    xi[1, [terms.index("dCM"), terms.index("zW_dot_hdot_b"), terms.index("zK_dot_ug_uinf")]] = [-5.0, -0.0485, 1.64]
    inputs = eq13_inputs(t, sig, REF)
    u = np.column_stack([inputs[k] for k in terms[2:]])

    def rhs(tt, x):
        ui = np.array([np.interp(tt, t, u[:, j]) for j in range(u.shape[1])])
        return xi[:, :2] @ x + xi[:, 2:] @ ui

    sol = solve_ivp(rhs, (0, t[-1]), np.zeros(2), t_eval=t, rtol=1e-11, atol=1e-14, max_step=2e-4)
    x = sol.y.T
    sig.update(dCL=x[:, 0], dCM=x[:, 1], dCL_dot=(xi[:, :2] @ x.T + xi[:, 2:] @ u.T)[0],
               dCM_dot=(xi[:, :2] @ x.T + xi[:, 2:] @ u.T)[1])
    th_i, y_i = case_features(t, sig, REF, terms, formulation="integral")
    th_d, y_d = case_features(t, sig, REF, terms, formulation="derivative")
    np.testing.assert_array_equal(y_i, x)
    np.testing.assert_array_equal(y_d[:, 0], sig["dCL_dot"])
    np.testing.assert_allclose(th_i[:, terms.index("dCL")], running_integral(x[:, 0], t))
    for th, y in ((th_i, y_i), (th_d, y_d)):
        coef = np.linalg.lstsq(th, y, rcond=None)[0].T
        sup = xi != 0
        np.testing.assert_allclose(coef[sup], xi[sup], rtol=2e-3)
    assert targets_of("integral") == INTEGRAL_TARGETS and targets_of("derivative") == TARGETS
    assert integral_column_name("theta_dot") == "int:theta_dot"
    with pytest.raises(ValueError):
        case_features(t, sig, REF, terms, formulation="weak")


def test_integral_features_needs_an_exact_integral_for_every_linear_input():
    t = np.linspace(0.0, 1.0, 11)
    cols = np.ones((11, 2))
    out = integral_features(["dCL", "theta_dot"], t, cols, {"theta_dot": np.arange(11.0)})
    np.testing.assert_allclose(out[:, 0], t)
    np.testing.assert_allclose(out[:, 1], np.arange(11.0))
    with pytest.raises(ValueError):
        integral_features(["dCL", "theta_dot"], t, cols, {})


def _pysindy(x, y, threshold, alpha, normalize):
    opt = ps.STLSQ(threshold=threshold, alpha=alpha, normalize_columns=normalize, unbias=True)
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")
        opt.fit(x, y)
    return opt.coef_


@pytest.mark.parametrize("normalize", [False, True])
def test_fast_grid_on_integral_features_equals_pysindy(normalize):
    """One Gram per fold (the grid's path, per-sample scaling as the stage uses it) on integral-form data
    of several noisy cases equals pysindy.STLSQ on the stacked, equally scaled arrays at every point."""
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 0.5 + 1e-12, 1e-3)
    terms = library_terms()
    features = {}
    for c in range(4):
        sig = _motion(t, phase=0.7 * c, scale=1.0 + 0.3 * c)
        inputs = eq13_inputs(t, sig, REF)
        u = np.column_stack([inputs[k] for k in EQ13])
        x = running_integral(u @ np.array([[0.0, -0.0992, 0.0, 0.0, 0.0, 0.0, 0.0, 6.21],
                                           [0.0, 0.0, 0.0, 0.0, -0.0485, 0.0, 0.0, 1.64]]).T, t)
        x = x + 5e-4 * rng.standard_normal(x.shape)
        sig.update(dCL=x[:, 0], dCM=x[:, 1])
        features[f"c{c}"] = case_features(t, sig, REF, terms, formulation="integral")
    fold = Fold(train=("c0", "c1", "c3"), eval=("c2",))
    data = case_lsq(features)
    lsq = fold_lsq(data, fold.train)
    n = sum(features[c][0].shape[0] for c in fold.train)
    scaled = LsqData(lsq.factor / np.sqrt(n), lsq.n_terms)
    thresholds = np.logspace(-4, 1, 11)
    alphas = np.array([1e-8, 1e-4])
    grid = stlsq_grid([scaled], terms, thresholds, alphas, normalize=(normalize,), per_equation=False)
    th = np.vstack([features[c][0] for c in fold.train]) / np.sqrt(n)
    y = np.vstack([features[c][1] for c in fold.train]) / np.sqrt(n)
    supports = set()
    for k, row in grid.points.iterrows():
        ours = grid.models[0][grid.model_index[0, k]].coefficients
        ref = _pysindy(th, y, row["threshold_CL"], row["alpha_CL"], normalize)
        np.testing.assert_array_equal(ours != 0, ref != 0)
        sup = ref != 0
        np.testing.assert_allclose(ours[sup], ref[sup], rtol=1e-7)
        supports.add((ref != 0).tobytes())
    assert len(supports) >= 4  # the grid crosses several supports
