"""The feature library: Eq. 13 inputs against an independent solve_ivp of the filter ODEs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from svgpipe.ident.sindy.library import (
    TARGETS,
    case_features,
    eq13_inputs,
    feature_matrix,
    library_terms,
    negligible_columns,
)
from svgpipe.physics.reference import Reference
from svgpipe.physics.terms import BASE_INPUTS, DEFAULT_INPUTS, STATES, parse_term, term_name

REF = Reference()  # c = 3.54 m, u_inf = 70 m/s
B = 1.77
U = 70.0
# Jones' Wagner and Sears-Sparks' Kuessner functions, typed in from docs/PHYSICS.md (not from the code)
WAGNER = (0.5, (0.165, 0.335), (0.0455, 0.3))
KUESSNER = (0.0, (0.5, 0.5), (0.13, 1.0))


def _signals(t):
    w1, w2, th0, h0 = 9.0, 4.0, 0.02, 0.05
    ag, hg = 7.62, 13.9
    tg = 2 * hg / U  # gust duration (s) for 0 <= s_g <= 2H
    on = t <= tg
    wg = np.pi * U / hg
    return {
        "theta": th0 * np.sin(w1 * t),
        "theta_dot": th0 * w1 * np.cos(w1 * t),
        "theta_ddot": -th0 * w1**2 * np.sin(w1 * t),
        "h": h0 * (1 - np.cos(w2 * t)),
        "h_dot": h0 * w2 * np.sin(w2 * t),
        "h_ddot": h0 * w2**2 * np.cos(w2 * t),
        "u_g": np.where(on, ag / 2 * (1 - np.cos(wg * t)), 0.0),
        "u_g_dot": np.where(on, ag / 2 * wg * np.sin(wg * t), 0.0),
    }


def _filter_dot_reference(t, y, y_dot, fn):
    """d/dt of y * h for the indicial function fn = (phi0, A, beta), by solve_ivp of its states."""
    phi0, amps, betas = fn
    a = np.array(betas) * U / B
    c = np.array(amps) * a

    def rhs(tt, w):
        return -a * w + c * y(tt)

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(len(a)), t_eval=t, rtol=1e-11, atol=1e-14, method="LSODA",
                    max_step=1e-3)
    w = sol.y.T
    return phi0 * y_dot(t) + (-a * w + c * y(t)[:, None]).sum(axis=1)


def test_eq13_inputs_against_solve_ivp():
    t = np.linspace(0.0, 1.0, 4001)
    sig = _signals(t)
    out = eq13_inputs(t, sig, REF)
    assert tuple(out) == BASE_INPUTS
    s = _signals  # analytic signals at any time
    np.testing.assert_allclose(out["theta_dot"], sig["theta_dot"])
    np.testing.assert_allclose(out["h_ddot_b"], sig["h_ddot"] / B, rtol=1e-14)
    np.testing.assert_allclose(out["theta_ddot"], sig["theta_ddot"])
    np.testing.assert_allclose(out["ug_dot_uinf"], sig["u_g_dot"] / U, rtol=1e-14)
    cases = {
        "zW_dot_theta": (lambda x: s(x)["theta"], lambda x: s(x)["theta_dot"], WAGNER),
        "zW_dot_hdot_b": (lambda x: s(x)["h_dot"] / B, lambda x: s(x)["h_ddot"] / B, WAGNER),
        "zW_dot_theta_dot": (lambda x: s(x)["theta_dot"], lambda x: s(x)["theta_ddot"], WAGNER),
        "zK_dot_ug_uinf": (lambda x: s(x)["u_g"] / U, lambda x: s(x)["u_g_dot"] / U, KUESSNER),
    }
    for name, (y, yd, fn) in cases.items():
        ref = _filter_dot_reference(t, y, yd, fn)
        scale = np.abs(ref).max()
        assert scale > 0
        np.testing.assert_allclose(out[name], ref, atol=1e-5 * scale, err_msg=name)  # FOH filter: O(dt^2)


def test_missing_signal_and_shape():
    t = np.linspace(0.0, 0.1, 11)
    sig = _signals(t)
    del sig["u_g_dot"]
    with pytest.raises(KeyError, match="u_g_dot"):
        eq13_inputs(t, sig, REF)
    sig = _signals(t)
    sig["theta"] = sig["theta"][:-1]
    with pytest.raises(ValueError, match="theta"):
        eq13_inputs(t, sig, REF)


def test_library_terms():
    lin = library_terms()
    assert lin == STATES + DEFAULT_INPUTS  # Theta = [X, U], the default library
    assert library_terms(all_signals=True) == STATES + BASE_INPUTS  # every registered input
    assert set(BASE_INPUTS) - set(DEFAULT_INPUTS) == {"h_dddot_b", "theta_dddot"}  # the apparent-mass jerks
    assert library_terms(include_states=False) == DEFAULT_INPUTS
    assert library_terms(bias=True)[0] == "1"
    full = library_terms(degree=2)
    n = len(lin)
    assert len(full) == n + n * (n + 1) // 2
    assert len(library_terms(degree=2, cross_terms=False)) == 2 * n
    assert len(set(full)) == len(full)
    assert all(term_name(parse_term(x)) == x for x in full)  # canonical names
    assert "dCL*theta_dot" in full and "h_ddot_b^2" in full
    with pytest.raises(ValueError):
        library_terms(degree=3)


def test_feature_matrix_and_case_features():
    t = np.linspace(0.0, 0.5, 501)
    sig = _signals(t)
    sig.update(dCL=np.sin(t), dCM=0.1 * np.cos(t), dCL_dot=np.cos(t), dCM_dot=-0.1 * np.sin(t))
    terms = library_terms(degree=2, bias=True)
    theta, y = case_features(t, sig, REF, terms)
    inputs = eq13_inputs(t, sig, REF)
    assert theta.shape == (t.size, len(terms)) and y.shape == (t.size, 2)
    np.testing.assert_array_equal(theta[:, terms.index("1")], 1.0)
    np.testing.assert_allclose(theta[:, terms.index("dCL*theta_dot")], sig["dCL"] * sig["theta_dot"])
    np.testing.assert_allclose(theta[:, terms.index("zK_dot_ug_uinf^2")], inputs["zK_dot_ug_uinf"] ** 2)
    np.testing.assert_array_equal(y, np.column_stack([sig[k] for k in TARGETS]))
    assert feature_matrix(["dCM"], {"dCM": sig["dCM"]}).shape == (t.size, 1)


def test_negligible_columns():
    rng = np.random.default_rng(0)
    th = rng.standard_normal((100, 4)) * [1.0, 1e-3, 1.0, 1.0]
    th[:, 2] = 0.0
    th[:, 3] *= 1e-15
    assert negligible_columns(th, ["a", "b", "c", "d"]) == ["c", "d"]
    th[5, 0] = np.nan
    assert negligible_columns(th, ["a", "b", "c", "d"]) == ["a", "c", "d"]
