"""Properties of the integral form (issue 33), for random smooth motions and gusts (hypothesis): every running
integral starts at 0; the exact antiderivatives are the signals' changes since t0 (theta_dot -> theta - theta(t0),
...); each integrated Eq. 13 input is the quadrature of the derivative-form input of the library built from the
analytic derivatives; the map is linear in the signals; ``integral_features`` takes the exact column for a linear
input and the trapezoidal running integral (typed in here) for every other term."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.ident.sindy.integral_form import integral_features, integrated_inputs, running_integral
from svgpipe.ident.sindy.library import eq13_inputs
from svgpipe.physics.indicial import KUESSNER_3TERM
from svgpipe.physics.reference import Reference
from svgpipe.physics.terms import BASE_INPUTS

REF = Reference()
FAST = settings(max_examples=12, deadline=None)


def _trapz_running(y, t):
    out = [0.0]
    for k in range(1, len(t)):
        out.append(out[-1] + 0.5 * (y[k] + y[k - 1]) * (t[k] - t[k - 1]))
    return np.array(out)


def _signals(t, p):
    """Motion and gust as sums of sinusoids (the analytic derivatives), non-zero at t0."""
    (a1, w1, f1), (a2, w2, f2), (ag, wg, fg) = p
    h = a1 * np.sin(w1 * t + f1)
    th = a2 * np.cos(w2 * t + f2)
    ug = ag * np.sin(wg * t + fg)
    return {"h_dot": a1 * w1 * np.cos(w1 * t + f1), "h_ddot": -a1 * w1**2 * np.sin(w1 * t + f1),
            "theta": th, "theta_dot": -a2 * w2 * np.sin(w2 * t + f2), "theta_ddot": -a2 * w2**2 * np.cos(w2 * t + f2),
            "u_g": ug, "u_g_dot": ag * wg * np.cos(wg * t + fg), "h": h}


params = st.tuples(*[st.tuples(st.floats(0.01, 1.0), st.floats(2.0, 40.0), st.floats(0.0, 6.3))] * 3)


@FAST
@given(p=params)
def test_integrated_inputs_are_the_quadrature_of_the_derivative_form_inputs(p):
    dt = 2e-4
    t = np.arange(0.0, 0.4, dt)
    sig = _signals(t, p)
    got = integrated_inputs(t, sig, REF, kuessner=KUESSNER_3TERM)
    deriv = eq13_inputs(t, sig, REF, kuessner=KUESSNER_3TERM)
    assert list(got) == list(BASE_INPUTS)
    for name in BASE_INPUTS:
        want = _trapz_running(deriv[name], t)
        scale = max(np.abs(want).max(), 1e-12)
        assert got[name][0] == 0.0
        np.testing.assert_allclose(got[name], want, rtol=0, atol=2e-3 * scale, err_msg=name)
    # the exact antiderivatives, to round-off
    np.testing.assert_allclose(got["theta_dot"], sig["theta"] - sig["theta"][0], atol=1e-15)
    np.testing.assert_allclose(got["h_ddot_b"], (sig["h_dot"] - sig["h_dot"][0]) / REF.b, atol=1e-12)
    np.testing.assert_allclose(got["theta_ddot"], sig["theta_dot"] - sig["theta_dot"][0], atol=1e-12)
    np.testing.assert_allclose(got["ug_dot_uinf"], _trapz_running(sig["u_g_dot"] / REF.u_inf, t), atol=1e-14)


@FAST
@given(p=params, q=params, c=st.floats(-3.0, 3.0))
def test_the_integrated_inputs_are_linear_in_the_signals(p, q, c):
    t = np.arange(0.0, 0.1, 1e-3)
    s1, s2 = _signals(t, p), _signals(t, q)
    mix = {k: c * s1[k] + s2[k] for k in s1}
    i1, i2, im = (integrated_inputs(t, s, REF) for s in (s1, s2, mix))
    for name in BASE_INPUTS:
        np.testing.assert_allclose(im[name], c * i1[name] + i2[name], rtol=1e-9,
                                   atol=1e-12 * (1 + np.abs(im[name]).max()), err_msg=name)


def test_each_filtered_input_comes_from_its_own_signal():
    """Wrong-column guard: only theta moves -> only the theta terms move; likewise h' and theta' and u_g."""
    t = np.arange(0.0, 0.2, 1e-3)
    zero = np.zeros_like(t)
    base = dict.fromkeys(("h_dot", "theta", "theta_dot", "u_g", "u_g_dot"), zero)
    moved = {"theta": {"theta_dot", "zW_dot_theta"}, "h_dot": {"h_ddot_b", "zW_dot_hdot_b"},
             "theta_dot": {"theta_ddot", "zW_dot_theta_dot"}, "u_g": {"zK_dot_ug_uinf"}, "u_g_dot": {"ug_dot_uinf"}}
    for signal, terms in moved.items():
        out = integrated_inputs(t, base | {signal: np.sin(30 * t) + 0.5}, REF)
        assert {k for k, v in out.items() if np.abs(v).max() > 0} == terms, signal


@FAST
@given(seed=st.integers(0, 10_000), n=st.integers(2, 60), m=st.integers(1, 3))
def test_running_integral_is_the_trapezoidal_rule_on_any_grid(seed, n, m):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(1e-3, 1e-1, n))
    x = rng.normal(size=(n, m))
    got = running_integral(x, t)
    for j in range(m):
        np.testing.assert_allclose(got[:, j], _trapz_running(x[:, j], t), rtol=1e-12, atol=1e-15)
    a, b = rng.normal(size=2)
    line = running_integral(a + b * t, t)  # exact for a linear integrand
    np.testing.assert_allclose(line, a * (t - t[0]) + b / 2 * (t**2 - t[0] ** 2), rtol=1e-9, atol=1e-12)
    assert np.all(running_integral(np.ones((1, 2)), t[:1]) == 0.0)
    with pytest.raises(ValueError, match="samples"):
        running_integral(x[:-1], t)


def test_integral_features_take_the_exact_columns_and_integrate_the_rest():
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(1e-3, 2e-3, 50))
    terms = ["dCL", "theta_dot", "1", "dCM*zK_dot_ug_uinf", "zK_dot_ug_uinf", "dCM"]
    cols = rng.normal(size=(50, len(terms)))
    exact = {"theta_dot": rng.normal(size=50), "zK_dot_ug_uinf": rng.normal(size=50)}
    out = integral_features(terms, t, cols, exact)
    for j, term in enumerate(terms):
        want = exact[term] if term in exact else _trapz_running(cols[:, j], t)
        np.testing.assert_allclose(out[:, j], want, rtol=1e-12, atol=1e-15, err_msg=term)
    with pytest.raises(ValueError, match="no exact integral"):
        integral_features(["theta_dot", "h_ddot_b"], t, cols[:, :2], {"theta_dot": exact["theta_dot"]})
    with pytest.raises(ValueError, match="do not match"):
        integral_features(terms[:2], t, cols, exact)


def test_the_names_the_library_relies_on():
    from svgpipe.ident.sindy.integral_form import (
        ANTIDERIVATIVES,
        FORMULATIONS,
        INTEGRAL_REQUIRED_SIGNALS,
        INTEGRAL_TARGETS,
        integral_column_name,
    )

    assert FORMULATIONS == ("integral", "derivative")
    assert INTEGRAL_TARGETS == ("dCL", "dCM")
    assert INTEGRAL_REQUIRED_SIGNALS == ("h_dot", "theta", "theta_dot", "u_g", "u_g_dot")
    assert set(ANTIDERIVATIVES) == set(BASE_INPUTS)
    assert integral_column_name("dCL*theta_dot") == "int:dCL*theta_dot"
    t = np.arange(0.0, 0.05, 1e-3)
    sig = dict.fromkeys(INTEGRAL_REQUIRED_SIGNALS, np.ones_like(t))
    with pytest.raises(KeyError):
        integrated_inputs(t, {k: v for k, v in sig.items() if k != "u_g_dot"}, REF)


def test_the_antiderivatives_and_the_messages_in_full():
    """The table the module docstring prints (what each Eq. 13 input integrates to) and the bad-input messages."""
    from svgpipe.ident.sindy.integral_form import ANTIDERIVATIVES

    assert ANTIDERIVATIVES == {
        "theta_dot": "theta", "h_ddot_b": "h_dot/b", "theta_ddot": "theta_dot", "zW_dot_theta": "z_W(theta)",
        "zW_dot_hdot_b": "z_W(h_dot/b)", "zW_dot_theta_dot": "z_W(theta_dot)",
        "ug_dot_uinf": "trapezoidal integral of u_g'/u_inf (the ROM's first-order hold)",
        "zK_dot_ug_uinf": "z_K(u_g/u_inf)", "h_dddot_b": "h_ddot/b", "theta_dddot": "theta_ddot"}
    t = np.arange(0.0, 0.05, 1e-3)
    with pytest.raises(ValueError, match=r"^x has \(49,\) samples, t has \(50,\)$"):
        running_integral(np.ones((49, 3)), t)
    with pytest.raises(ValueError, match=r"^derivative-form columns \(50, 2\) do not match 1 terms$"):
        integral_features(["dCL"], t, np.ones((50, 2)), {})
    with pytest.raises(KeyError, match=r"^'signals missing for the integral form: u_g_dot'$"):
        integrated_inputs(t, dict.fromkeys(("h_dot", "theta", "theta_dot", "u_g"), t), REF)
