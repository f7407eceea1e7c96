"""library.indicial fit: the exact Wagner and Kuessner functions, the constrained parameterization, and the
variable-projection fit recovering a known indicial function from simulated gust loads."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import hankel2, j0, j1

from svgpipe.ident.sindy.indicial_fit import (
    END_VALUES,
    exact_approximation,
    fit_indicial,
    from_parameters,
    n_parameters,
    parameter_jacobian,
    refine_indicial,
    resolved_rates,
    to_parameters,
    uses_filter,
)
from svgpipe.ident.sindy.simulator import CoupledRomSimulator, EvalCase
from svgpipe.physics.gust import gust_1cos, gust_H_from_k
from svgpipe.physics.indicial import (
    KUESSNER_3TERM,
    KUESSNER_SEARS_SPARKS,
    WAGNER_JONES,
    IndicialFunction,
    kuessner_exact,
    wagner_exact,
)
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.physics.structure import paper_structure

# PHYSICS.md's exact values (computed there by quadrature, 4 digits)
WAGNER_TABLE = {1: 0.6006, 2: 0.6693, 5: 0.7882, 10: 0.8750, 20: 0.9367}
KUESSNER_TABLE = {1: 0.4167, 2: 0.5508, 5: 0.7388, 10: 0.8561, 20: 0.9312}


def _fourier_step(response, s):
    """Independent reference: (2/pi) int_0^inf Re H(k) / k sin(k s) dk (QAWF on the oscillatory tail)."""
    def f(k):
        return np.real(response(k)) / k

    head = quad(lambda k: f(k) * np.sin(k * s) if k > 0 else s, 0.0, 1.0, limit=200)[0]
    tail = quad(f, 1.0, np.inf, weight="sin", wvar=s, limlst=200)[0]
    return 2.0 / np.pi * (head + tail)


def _theodorsen(k):
    return hankel2(1, k) / (hankel2(1, k) + 1j * hankel2(0, k))


def _sears_le(k):  # Sears' function, gust front at the leading edge at s = 0
    return ((j0(k) - 1j * j1(k)) * _theodorsen(k) + 1j * j1(k)) * np.exp(-1j * k)


def test_exact_functions_against_the_table_and_a_fourier_integral():
    s = np.array(sorted(WAGNER_TABLE), dtype=float)
    w, k = wagner_exact(s), kuessner_exact(s)
    np.testing.assert_allclose(w, [WAGNER_TABLE[x] for x in WAGNER_TABLE], atol=1.5e-4)
    np.testing.assert_allclose(k, [KUESSNER_TABLE[x] for x in KUESSNER_TABLE], atol=1e-4)
    for si in (0.3, 3.0, 12.0):
        assert wagner_exact(si) == pytest.approx(_fourier_step(_theodorsen, si), abs=2e-6)
        assert kuessner_exact(si) == pytest.approx(_fourier_step(_sears_le, si), abs=2e-6)
    assert wagner_exact(1e-3) == pytest.approx(0.5, abs=2e-3)  # phi(0+) = 1/2
    small = kuessner_exact(np.array([1e-6, 1e-4, 1e-2]))  # psi(0) = 0, rising like sqrt(s)
    assert small[0] < 1e-3 and np.all(np.diff(small) > 0)
    assert float(wagner_exact(2.0)) == pytest.approx(WAGNER_TABLE[2], abs=1e-4) and np.ndim(wagner_exact(2.0)) == 0
    assert wagner_exact(400.0) == pytest.approx(1.0, abs=3e-3) and kuessner_exact(400.0) == pytest.approx(1.0, abs=3e-3)
    assert wagner_exact(0.0) == 0.0 and kuessner_exact(-1.0) == 0.0


def test_parameters_round_trip_and_keep_the_end_values():
    for fn, phi0 in ((WAGNER_JONES, 0.5), (KUESSNER_SEARS_SPARKS, 0.0)):
        p = to_parameters(fn, phi0)
        assert p.size == n_parameters(2, phi0) == 3
        back = from_parameters(p, 2, phi0, fn.name)
        np.testing.assert_allclose(back.amplitudes, fn.amplitudes, rtol=1e-12)
        np.testing.assert_allclose(back.rates, fn.rates, rtol=1e-12)
    rng = np.random.default_rng(0)
    for _ in range(20):
        f = from_parameters(rng.normal(0, 3, 5), 3, 0.0, "k")
        assert f.phi0 == pytest.approx(0.0, abs=1e-15) and min(f.amplitudes) > 0 and f(1e9) == pytest.approx(1.0)
    free = to_parameters(KUESSNER_3TERM, None)
    assert free.size == n_parameters(3, None) == 6
    assert from_parameters(free, 3, None, "k").phi0 == pytest.approx(KUESSNER_3TERM.phi0, rel=1e-12)
    with pytest.raises(ValueError):
        to_parameters(KUESSNER_3TERM, 0.0)  # its psi(0) is 0.08, not the physical 0


def test_exact_approximation_is_the_classical_for_two_terms_and_close_for_three():
    assert exact_approximation("wagner", 2) is WAGNER_JONES
    assert exact_approximation("kuessner", 2) is KUESSNER_SEARS_SPARKS
    s = np.linspace(0.05, 20.0, 60)
    for kind, exact in (("wagner", wagner_exact), ("kuessner", kuessner_exact)):
        fn = exact_approximation(kind, 3)
        assert fn.phi0 == pytest.approx(END_VALUES[kind], abs=1e-12)
        classical = WAGNER_JONES if kind == "wagner" else KUESSNER_SEARS_SPARKS
        err3 = np.abs(fn(s) - exact(s)).max()
        assert err3 < np.abs(classical(s) - exact(s)).max() and err3 < 0.02


def test_fit_indicial_recovers_a_step_response():
    """The outer problem alone: the residual is the step response's difference to a 3-term target."""
    s = np.geomspace(0.02, 40.0, 300)

    def residual(w, k):
        return k(s) - KUESSNER_3TERM(s), np.zeros((2, 1))

    free = fit_indicial(residual, fit=["kuessner"], n_terms={"kuessner": 3}, ends={"kuessner": None},
                        max_nfev=200)
    assert free.fitted == ("kuessner",) and free.error_end < 1e-12 < free.error_start
    np.testing.assert_allclose(free.kuessner(s), KUESSNER_3TERM(s), atol=1e-6)
    held = fit_indicial(residual, fit=["kuessner"], n_terms={"kuessner": 3}, max_nfev=200)
    assert held.kuessner.phi0 == pytest.approx(0.0, abs=1e-12)  # the physical psi(0) is kept
    assert held.error_end < held.error_start
    assert held.wagner is WAGNER_JONES  # not fitted: the classical one
    none = fit_indicial(residual, fit=[], n_terms={})
    assert none.fitted == () and none.kuessner is KUESSNER_SEARS_SPARKS


def test_uses_filter():
    terms = ["dCL", "zW_dot_theta", "zK_dot_ug_uinf", "dCL*zK_dot_ug_uinf"]
    sup = np.zeros((2, 4), bool)
    sup[1, 1] = True
    assert uses_filter(terms, sup, "wagner") and not uses_filter(terms, sup, "kuessner")
    sup[0, 3] = True
    assert uses_filter(terms, sup, "kuessner")


K_OUTSIDE = IndicialFunction("k_outside", (0.30, 0.42, 0.28), (0.035, 0.22, 1.6))
"""A 3-term Kuessner function of our own (psi(0) = 0): not the library's Sears-Sparks, not KUESSNER_3TERM, not the
start (the 3-term approximation of the exact function)."""


def _clamped_signals(kuessner, gain, ks=(0.1, 0.2, 0.6, 1.5), noise=0.0):
    """Clamped wing, loads dC' = xi z_K'(u_g/u_inf) (xi = gain (2 pi, pi/2)) simulated through the coupled ROM."""
    ref = Reference()
    dt = 2e-3
    truth = np.array([[gain * 2 * np.pi], [gain * np.pi / 2]])
    terms = ["zK_dot_ug_uinf"]
    rng = np.random.default_rng(0)
    signals, cases = {}, []
    for i, k in enumerate(ks):
        sign = 1 if i % 2 == 0 else -1
        t = np.arange(0.0, 0.05 + 2 * gust_H_from_k(k, ref) / ref.u_inf + 0.3, dt)
        ug, ugd = gust_1cos(t, amplitude=sign * 7.62, H=gust_H_from_k(k, ref), t0=0.05, ref=ref)
        forcing = CaseForcing(t=t, u_g=np.asarray(ug), u_g_dot=np.asarray(ugd))
        rom = CoupledRomSimulator(tuple(terms), paper_structure(), ref, {"mode": "clamped", "kuessner": kuessner})
        xhat, _ = rom(truth[None], [EvalCase("c", t, np.zeros((t.size, 2)), forcing)])
        x = xhat[0][0] + noise * rng.normal(size=(t.size, 2))
        z = np.zeros_like(t)
        signals[f"k{k}"] = {"t": t, "dCL": x[:, 0], "dCM": x[:, 1], "u_g": np.asarray(ug), "u_g_dot": np.asarray(ugd),
                            "h_dot": z, "h_ddot": z, "theta": z, "theta_dot": z, "theta_ddot": z}
        cases.append(EvalCase(f"k{k}", t, x, forcing))
    return ref, terms, truth, signals, cases


def test_parameter_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    for n, phi0 in ((3, 0.0), (2, 0.5), (3, None)):
        p = rng.normal(0, 1, n_parameters(n, phi0))
        d_amp, d_rate = parameter_jacobian(p, n, phi0)
        for j in range(p.size):
            dp = np.zeros_like(p)
            dp[j] = 1e-6
            hi, lo = from_parameters(p + dp, n, phi0, "x"), from_parameters(p - dp, n, phi0, "x")
            np.testing.assert_allclose((np.array(hi.amplitudes) - lo.amplitudes) / 2e-6, d_amp[:, j], atol=1e-8)
            np.testing.assert_allclose((np.array(hi.rates) - lo.rates) / 2e-6, d_rate[:, j], atol=1e-8)


def test_resolved_rates_bound_the_time_constants_by_the_data():
    lo, hi = resolved_rates([0.5, 2.0], 2e-3, 40.0)
    assert lo == pytest.approx(1.0 / 80.0) and hi == pytest.approx(12.5)
    assert resolved_rates([1e6], 1e-9, 40.0) == (1e-4, 1e2)


def test_refine_recovers_the_kuessner_function_of_clamped_gust_loads():
    """Clamped wing, loads from dC' = xi z_K'(u_g/u_inf) with the 3-term Kuessner function through the
    coupled ROM: variable projection from the exact-theory start gives the function and xi back."""
    ref, terms, truth, signals, _ = _clamped_signals(KUESSNER_3TERM, 0.9, ks=(0.2, 0.6, 1.5))
    sup = np.ones((2, 1), bool)
    calls = []
    fit = refine_indicial(sup, terms, signals, ref, n_terms={"wagner": 2, "kuessner": 3},
                          ends={"wagner": 0.5, "kuessner": None}, max_nfev=80,
                          progress=lambda done, to_do: calls.append((done, to_do)))
    assert fit.fitted == ("kuessner",) and fit.record["jacobian"] == "exact"
    s = np.linspace(0.0, 20.0, 401)
    assert np.abs(fit.kuessner(s) - KUESSNER_3TERM(s)).max() < 2e-3
    np.testing.assert_allclose(fit.coefficients, truth, rtol=2e-3)
    assert fit.error_end < 1e-3 * fit.error_start
    assert isinstance(fit.wagner, IndicialFunction) and fit.wagner is WAGNER_JONES
    assert calls and calls[-1] == (fit.record["evaluations"], 80)
    assert [c[0] for c in calls] == list(range(1, len(calls) + 1))


@pytest.mark.parametrize("noise", [0.0, 5e-4])
def test_steady_gain_of_an_outside_kuessner_function_within_one_percent(noise):
    """psi(inf) = 1 by the form, so the coefficient of z_K' is the steady lift slope: on a clamped truth whose
    Kuessner function is 3-term and outside the library (a slow mode of time constant ~29 semichords), the
    fitted coefficient is the truth's 2 pi x 0.98 within 1 % (the fixed Sears-Sparks function: far off)."""
    ref, terms, truth, signals, _ = _clamped_signals(K_OUTSIDE, 0.98, noise=noise)
    sup = np.ones((2, 1), bool)
    fit = refine_indicial(sup, terms, signals, ref, n_terms={"wagner": 2, "kuessner": 3})
    assert fit.coefficients[0, 0] == pytest.approx(truth[0, 0], rel=0.01)
    assert fit.coefficients[1, 0] == pytest.approx(truth[1, 0], rel=0.01)
    lo, hi = fit.record["rate_bounds"]
    assert all(lo <= r <= hi for r in fit.kuessner.rates) and fit.kuessner.phi0 == pytest.approx(0.0, abs=1e-12)
    fixed = refine_indicial(sup, terms, signals, ref, n_terms={"kuessner": 2}, max_nfev=1)  # fitted from Sears-Sparks
    assert fixed.error_start > 10 * fit.error_end


def test_refine_fits_through_a_product_with_a_filtered_factor():
    """The support holds a product with a filtered factor: the exact Jacobian (product rule) drives the fit to
    the truth's function as well."""
    ref, terms, truth, signals, _ = _clamped_signals(K_OUTSIDE, 0.98, ks=(0.2, 0.6, 1.5))
    for sig in signals.values():  # add a small quadratic gust-load term to the truth's dC_L
        from svgpipe.physics.indicial import kuessner_filter

        _, zk = kuessner_filter(sig["t"] - sig["t"][0], sig["u_g"] / ref.u_inf, ref, y_dot=sig["u_g_dot"] / ref.u_inf,
                                fn=K_OUTSIDE)
        from svgpipe.ident.sindy.integral_form import running_integral

        sig["dCL"] = sig["dCL"] + 30.0 * running_integral(zk ** 2, sig["t"])
    terms2 = ["zK_dot_ug_uinf", "zK_dot_ug_uinf^2"]
    sup = np.array([[True, True], [True, False]])
    fit = refine_indicial(sup, terms2, signals, ref, n_terms={"wagner": 2, "kuessner": 3}, max_nfev=100)
    assert fit.coefficients[0, 0] == pytest.approx(truth[0, 0], rel=0.01)
    assert fit.coefficients[0, 1] == pytest.approx(30.0, rel=0.02)
    s = np.linspace(0.0, 30.0, 301)
    assert np.abs(fit.kuessner(s) - K_OUTSIDE(s)).max() < 5e-3
