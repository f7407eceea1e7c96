"""The integral-form equation error of indicial_varpro: its columns are the library's integral form, its Jacobian
(full Golub-Pereyra, product terms by the product rule) the central differences of its residual."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.ident.sindy.indicial_varpro import EquationError, cubic
from svgpipe.ident.sindy.library import case_features
from svgpipe.physics.indicial import IndicialFunction
from svgpipe.physics.reference import Reference

TERMS = ["dCL", "dCM", "theta_dot", "zW_dot_theta", "zW_dot_hdot_b", "zK_dot_ug_uinf", "ug_dot_uinf",
         "dCL*zK_dot_ug_uinf", "zW_dot_theta^2"]
K = IndicialFunction("k", (0.3, 0.4, 0.3), (0.05, 0.3, 1.5))
W = IndicialFunction("w", (0.2, 0.3), (0.05, 0.4))


@pytest.fixture(scope="module")
def problem():
    ref = Reference()
    rng = np.random.default_rng(1)
    signals = {}
    t = np.arange(0, 0.6, 2e-3)
    for c in range(3):
        def f(w, ph):
            return np.sin(w * t + ph) * np.exp(-t)

        sig = {"t": t, "theta": f(5 + c, 0.1), "h_dot": f(3, c), "u_g": 5 * f(7, c * 0.3),
               "dCL": f(4, c) + 0.1 * rng.normal(size=t.size), "dCM": f(6, c)}
        sig["theta_dot"] = np.gradient(sig["theta"], t)
        for name, of in (("theta_ddot", "theta_dot"), ("h_ddot", "h_dot"), ("u_g_dot", "u_g")):
            sig[name] = np.gradient(sig[of], t)
        signals[c] = sig
    sup = np.ones((2, len(TERMS)), bool)
    sup[1, 7] = False
    return ref, signals, EquationError(signals, ref, TERMS, sup)


def test_columns_are_the_library_integral_form(problem):
    """... with the cubic hold, which the fit's filters use (and the grid's features with the fitted functions)."""
    ref, signals, error = problem
    cols, _ = error._columns({"wagner": W, "kuessner": K}, [])
    for c, sig in signals.items():
        theta, y = case_features(sig["t"], sig, ref, TERMS, wagner=cubic(W), kuessner=cubic(K), formulation="integral")
        np.testing.assert_allclose(cols[c], theta, atol=1e-12 * np.abs(theta).max())
        np.testing.assert_array_equal(error.cases[c].y, y)


def test_jacobian_is_the_derivative_of_the_projected_residual(problem):
    _, _, error = problem
    r, xi, jac = error({"wagner": W, "kuessner": K}, ["wagner", "kuessner"])
    assert r.size == error.n_residuals and xi.shape == (2, len(TERMS)) and xi[1, 7] == 0.0
    for kind, fn in (("wagner", W), ("kuessner", K)):
        p = np.array(fn.amplitudes + fn.rates)
        n = fn.n_states
        for k in range(2 * n):
            h = 1e-6 * p[k]
            hi, lo = p.copy(), p.copy()
            hi[k] += h
            lo[k] -= h
            res = [error({"wagner": W, "kuessner": K} | {kind: IndicialFunction("x", tuple(q[:n]), tuple(q[n:]))},
                         [])[0] for q in (hi, lo)]
            fd = (res[0] - res[1]) / (2 * h)
            assert np.abs(fd - jac[kind][:, k]).max() < 1e-5 * np.abs(fd).max(), (kind, k)


def test_one_filter_pass_over_all_cases_equals_one_per_case():
    """Cases of different lengths on one step are filtered side by side, zero-padded (the filters are causal); the
    residual, coefficients and Jacobian equal those of one filter pass per case (the path of other grids)."""
    ref = Reference()
    signals = {}
    for c, n in enumerate((300, 180, 240)):
        t = np.arange(n) * 2e-3
        sig = {"t": t, "theta": np.sin((5 + c) * t), "h_dot": np.cos(3 * t + c), "u_g": 5 * np.sin(7 * t) * t,
               "dCL": np.sin(4 * t + c), "dCM": np.cos(6 * t) * t}
        sig["theta_dot"] = np.gradient(sig["theta"], t)
        for name, of in (("theta_ddot", "theta_dot"), ("h_ddot", "h_dot"), ("u_g_dot", "u_g")):
            sig[name] = np.gradient(sig[of], t)
        signals[c] = sig
    sup = np.ones((2, len(TERMS)), bool)
    stacked = EquationError(signals, ref, TERMS, sup)
    per_case = EquationError(signals, ref, TERMS, sup)
    per_case._stacks = {"wagner": None, "kuessner": None}
    a = stacked({"wagner": W, "kuessner": K}, ["wagner", "kuessner"])
    b = per_case({"wagner": W, "kuessner": K}, ["wagner", "kuessner"])
    assert stacked._stacks["wagner"] is not None
    np.testing.assert_allclose(a[0], b[0], rtol=0, atol=1e-12 * np.abs(b[0]).max())
    np.testing.assert_allclose(a[1], b[1], rtol=1e-9, atol=1e-12)
    for kind in ("wagner", "kuessner"):
        np.testing.assert_allclose(a[2][kind], b[2][kind], rtol=0, atol=1e-10 * np.abs(b[2][kind]).max())
