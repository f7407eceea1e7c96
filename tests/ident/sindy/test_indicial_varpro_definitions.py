"""indicial_varpro's equation error against its definitions typed in here (issue 33; mutmut on
ident/sindy/indicial_varpro.py, whose own tests compare it with the library and with finite differences):

- the residual of an equation is the case-weighted integral-form least-squares residual: per case and equation the
  weight 1 / (||y_e|| sqrt(2 n_cases)) (0 for a case whose target is identically zero), xi the least-squares
  coefficients of the weighted columns;
- the filtered inputs take the MEASURED derivative of their signal (the table's column) when there is one, scaled as
  their term says (1/b for h'/b, 1/u_inf for u_g/u_inf); products of unfiltered inputs use their measured values;
- a case's time starts at 0 whatever its first sample; non-uniform grids are filtered one case at a time;
- a function that no selected column uses has a zero Jacobian; the product rule holds for powers of the other
  factors;
- ``cubic`` sets the cubic hold and keeps a function that has it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from svgpipe.ident.sindy.indicial_varpro import FILTERED, UNFILTERED, EquationError, cubic
from svgpipe.ident.sindy.library import case_features
from svgpipe.physics.indicial import IndicialFunction
from svgpipe.physics.reference import Reference

REF = Reference()
K = IndicialFunction("k", (0.3, 0.4, 0.3), (0.05, 0.3, 1.5))
W = IndicialFunction("w", (0.2, 0.3), (0.05, 0.4))
FNS = {"wagner": W, "kuessner": K}


def _signals(n_cases=3, t0=0.0, dt=2e-3, n=300, zero_dcm_case=None, step=None, offset=0.0):
    rng = np.random.default_rng(4)
    out = {}
    for c in range(n_cases):
        t = t0 + (np.arange(n) * dt if step is None else np.cumsum(np.r_[0.0, step(n - 1)]))
        s = t - t0

        def f(w, ph, s=s):
            return np.sin(w * s + ph) * np.exp(-s)

        sig = {"t": t, "theta": 0.1 * f(5 + c, 0.1), "h_dot": f(3, c), "u_g": 5 * f(7, c * 0.3),
               "dCL": f(4, c) + 0.01 * rng.normal(size=n), "dCM": 0.0 * s if c == zero_dcm_case else f(6, c)}
        sig["theta_dot"] = np.gradient(sig["theta"], t)
        for name, of in (("theta_ddot", "theta_dot"), ("h_ddot", "h_dot"), ("u_g_dot", "u_g")):
            sig[name] = np.gradient(sig[of], t)
        for name in ("theta_dot", "h_ddot", "theta_ddot", "u_g_dot"):  # measured derivatives, not np.gradient's
            sig[name] = sig[name] + offset
        if c == 2:
            sig["dCM"] = 1e-3 * sig["dCM"]  # a case whose target's norm is below 1
        out[c] = sig
    return out


def _weighted_lstsq(error, cols):
    """(r, xi) typed in: per equation, rows of every case scaled by 1 / (||y_e|| sqrt(2 n)), least squares."""
    n = len(error.cases)
    r, xi = [], np.zeros((2, len(error.terms)))
    for e in range(2):
        on = [m for m, j in enumerate(error.columns) if error.support[e, j]]
        w = [0.0 if not np.any(c.y[:, e]) else 1.0 / (np.linalg.norm(c.y[:, e]) * np.sqrt(2.0 * n))
             for c in error.cases]
        b = np.concatenate([c.y[:, e] * wc for c, wc in zip(error.cases, w, strict=True)])
        if not on:
            r.append(b)
            continue
        a = np.concatenate([c[:, on] * wc for c, wc in zip(cols, w, strict=True)])
        sol = np.linalg.lstsq(a, b, rcond=None)[0]
        xi[e, [error.columns[m] for m in on]] = sol
        r.append(b - a @ sol)
    return np.concatenate(r), xi


TERMS = ["dCL", "dCM", "theta_dot", "zW_dot_theta", "zW_dot_hdot_b", "zW_dot_theta_dot", "zK_dot_ug_uinf",
         "ug_dot_uinf", "theta_dot*ug_dot_uinf", "h_ddot_b*dCL", "zK_dot_ug_uinf*zW_dot_theta^2"]


@pytest.mark.parametrize("zero", [None, 1])
def test_the_residual_and_coefficients_are_the_weighted_least_squares(zero):
    import warnings

    signals = _signals(zero_dcm_case=zero)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a zero target is weighted 0 without a division by zero
        error = EquationError(signals, REF, TERMS, np.ones((2, len(TERMS)), bool))
    assert 0.0 < np.linalg.norm(error.cases[2].y[:, 1]) < 1.0
    r, xi, _ = error(FNS, [])
    cols, _ = error._columns(FNS, [])
    want_r, want_xi = _weighted_lstsq(error, cols)
    np.testing.assert_allclose(r, want_r, rtol=1e-7, atol=1e-10 * np.abs(want_r).max())
    np.testing.assert_allclose(xi, want_xi, rtol=1e-6, atol=1e-9 * np.abs(want_xi).max())
    if zero is not None:
        assert error.weights[zero, 1] == 0.0 and error.weights[zero, 0] > 0.0


def test_the_columns_are_the_librarys_on_every_term_kind_and_time_origin():
    """Every filtered input, products of unfiltered and filtered ones, a case that starts at t = 5 s, and a
    non-uniform grid (one filter pass per case): the columns of the library's integral form (cubic hold)."""
    rng = np.random.default_rng(0)
    for signals in (_signals(t0=5.0), _signals(2, step=lambda m: 2e-3 * (1.0 + 0.3 * rng.random(m)), offset=0.37)):
        error = EquationError(signals, REF, TERMS, np.ones((2, len(TERMS)), bool))
        cols, _ = error._columns(FNS, [])
        for c, sig in signals.items():
            shifted = {**sig, "t": sig["t"] - sig["t"][0]}
            theta, y = case_features(shifted["t"], shifted, REF, TERMS, wagner=cubic(W), kuessner=cubic(K),
                                     formulation="integral")
            np.testing.assert_allclose(cols[c], theta, rtol=1e-9, atol=1e-11 * np.abs(theta).max())
            np.testing.assert_array_equal(error.cases[c].y, y)


def test_the_filtered_inputs_take_the_measured_derivative_scaled_by_their_term():
    """The table's derivative columns are offset from np.gradient on purpose: the inputs must be those columns."""
    signals = _signals(1)
    sig = signals[0]
    for name in ("theta_dot", "h_ddot", "theta_ddot", "u_g_dot"):
        sig[name] = sig[name] + 0.37
    terms = ["zW_dot_theta", "zW_dot_hdot_b", "zW_dot_theta_dot", "zK_dot_ug_uinf"]
    error = EquationError(signals, REF, terms, np.ones((2, 4), bool))
    scale = {0.0: 1.0, 1.0: 1.0 / REF.b, 2.0: 1.0 / REF.u_inf}
    assert set(error.filtered) == set(terms) == set(FILTERED)
    r, xi, jac = error(FNS, ["wagner", "kuessner"])  # one case: its own filter pass
    assert r.size == error.n_residuals and set(jac) == {"wagner", "kuessner"}
    for name in terms:
        kind, y, yd, code = FILTERED[name]
        got_y, got_yd = error.cases[0].inputs[name]
        np.testing.assert_array_equal(got_y, sig[y] * scale[code])
        np.testing.assert_array_equal(got_yd, sig[yd] * scale[code])
    assert FILTERED == {"zW_dot_theta": ("wagner", "theta", "theta_dot", 0.0),
                        "zW_dot_hdot_b": ("wagner", "h_dot", "h_ddot", 1.0),
                        "zW_dot_theta_dot": ("wagner", "theta_dot", "theta_ddot", 0.0),
                        "zK_dot_ug_uinf": ("kuessner", "u_g", "u_g_dot", 2.0)}
    assert UNFILTERED == {"theta_dot": ("theta_dot", 0.0), "h_ddot_b": ("h_ddot", 1.0),
                          "theta_ddot": ("theta_ddot", 0.0), "ug_dot_uinf": ("u_g_dot", 2.0)}


def test_products_of_unfiltered_inputs_use_their_measured_scaled_values():
    signals = _signals(1)
    error = EquationError(signals, REF, ["theta_dot*ug_dot_uinf", "h_ddot_b*dCL"], np.ones((2, 2), bool))
    fixed, sig = error.cases[0].fixed, signals[0]
    np.testing.assert_array_equal(fixed["ug_dot_uinf"], sig["u_g_dot"] * (1.0 / REF.u_inf))
    np.testing.assert_array_equal(fixed["h_ddot_b"], sig["h_ddot"] * (1.0 / REF.b))
    np.testing.assert_array_equal(fixed["theta_dot"], sig["theta_dot"])
    assert "theta_ddot" not in fixed  # not a factor of any selected term


def test_unfiltered_linear_terms_alone_are_integrated_exactly():
    signals = _signals(2)
    terms = ["theta_dot", "ug_dot_uinf"]
    error = EquationError(signals, REF, terms, np.ones((2, 2), bool))
    cols, _ = error._columns(FNS, [])
    for c, sig in signals.items():
        theta, _ = case_features(sig["t"], sig, REF, terms, wagner=W, kuessner=K, formulation="integral")
        np.testing.assert_allclose(cols[c], theta, rtol=1e-12, atol=1e-14)


def test_a_function_no_selected_column_uses_has_a_zero_jacobian():
    signals = _signals(2)
    error = EquationError(signals, REF, ["dCL", "zW_dot_theta"], np.ones((2, 2), bool))
    r, _, jac = error(FNS, ["wagner", "kuessner"])
    assert jac["kuessner"].shape == (r.size, 2 * K.n_states) and not jac["kuessner"].any()
    assert jac["wagner"].shape == (r.size, 2 * W.n_states) and jac["wagner"].any()
    lift_only = EquationError(signals, REF, ["dCL", "zW_dot_theta"], np.array([[True, True], [False, False]]))
    r, xi, jac = lift_only(FNS, ["wagner", "kuessner"])  # an empty dC_M equation: its rows have no derivative
    half = r.size // 2
    assert jac["wagner"].shape == (r.size, 2 * W.n_states) and jac["kuessner"].shape == (r.size, 2 * K.n_states)
    assert not jac["wagner"][half:].any() and not xi[1].any()


def test_the_product_rule_with_a_power_of_the_other_factor():
    """d/d(Kuessner) of z_K' (z_W')^2 is (dz_K') (z_W')^2, and d/d(Wagner) of z_W'(theta) z_W'(h'/b) the sum of
    both factors' terms: central differences of the residual agree."""
    signals = _signals(2)
    terms = ["zK_dot_ug_uinf*zW_dot_theta^2", "zW_dot_theta*zW_dot_hdot_b", "dCL"]
    error = EquationError(signals, REF, terms, np.array([[True, False, True], [False, True, True]]))
    _, _, jac = error(FNS, ["kuessner", "wagner"])
    for kind, fn in (("kuessner", K), ("wagner", W)):
        p = np.array(fn.amplitudes + fn.rates)
        n = fn.n_states
        for k in range(2 * n):
            h = 1e-6 * p[k]
            res = []
            for sgn in (1, -1):
                q = p.copy()
                q[k] += sgn * h
                res.append(error(FNS | {kind: IndicialFunction("x", tuple(q[:n]), tuple(q[n:]))}, [])[0])
            fd = (res[0] - res[1]) / (2 * h)
            assert np.abs(fd - jac[kind][:, k]).max() < 1e-5 * np.abs(fd).max(), (kind, k)


def test_cubic_sets_the_cubic_hold_and_keeps_a_function_that_has_it():
    linear = replace(W, hold="linear")
    assert cubic(linear).hold == "cubic" and cubic(linear).amplitudes == W.amplitudes
    already = replace(W, hold="cubic")
    assert cubic(already) is already


def test_an_empty_lift_equation_and_no_wagner_term_still_fit_the_moment_by_kuessner():
    signals = _signals(2)
    error = EquationError(signals, REF, ["dCL", "zK_dot_ug_uinf"], np.array([[False, False], [True, True]]))
    r, xi, jac = error(FNS, ["wagner", "kuessner"])
    cols, _ = error._columns(FNS, [])
    want_r, want_xi = _weighted_lstsq(error, cols)
    assert r.size == error.n_residuals and not xi[0].any() and xi[1].all()
    np.testing.assert_allclose(xi, want_xi, rtol=1e-6)
    half = r.size // 2
    assert not jac["wagner"].any() and not jac["kuessner"][:half].any() and jac["kuessner"][half:].any()
