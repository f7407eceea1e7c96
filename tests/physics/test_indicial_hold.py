"""The cubic hold of the indicial filters: fourth order where the linear hold is second, the same filter on any
grid, and exact sensitivities (central differences of the filter itself)."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.physics.indicial import IndicialFunction, indicial_filter, indicial_filter_sensitivities
from svgpipe.physics.indicial_hold import hermite_coefficients, spline_slopes
from svgpipe.physics.reference import Reference

REF = Reference()
AMPS, RATES = (0.09, 0.24, 0.17), (0.03, 0.21, 0.9)


def signal(t: np.ndarray) -> np.ndarray:
    """A free wing's pitch-like signal: a 125 rad/s decaying oscillation on a ramp."""
    return np.sin(125.0 * t) * np.exp(-2.0 * t) + 0.3 * t


def error(hold: str, dt: float) -> float:
    fine = np.arange(0.0, 0.6, 1e-5)
    reference = indicial_filter(IndicialFunction("w", AMPS, RATES, hold="cubic"), fine, signal(fine), REF)[0]
    t = np.arange(0.0, 0.6, dt)
    idx = np.round(t / 1e-5).astype(int)
    z = indicial_filter(IndicialFunction("w", AMPS, RATES, hold=hold), fine[idx], signal(fine[idx]), REF)[0]
    return float(np.abs(z - reference[idx]).max())


def test_cubic_hold_is_fourth_order_linear_second():
    lin = [error("linear", dt) for dt in (2e-3, 1e-3)]
    cub = [error("cubic", dt) for dt in (2e-3, 1e-3)]
    assert 3.5 < lin[0] / lin[1] < 4.5  # second order
    assert cub[0] / cub[1] > 12.0  # fourth order
    assert cub[0] < 1e-3 * lin[0]  # at omega dt = 0.25: the linear hold's 5e-4 against 3e-7


def test_coefficients_reduce_to_the_exact_step_of_a_cubic():
    """w' = -a w + v with v a cubic: the Hermite step equals the closed-form solution of the ODE."""
    a, h = 37.0, 2e-3
    e, g0, g1, gd0, gd1 = hermite_coefficients(a, h)
    v = np.polynomial.Polynomial([0.3, -2.0, 50.0, 4000.0])  # v(tau), tau in [0, h]
    # exact: w(h) = int_0^h exp(-a (h - tau)) v(tau) dtau, by a fine trapezoid
    tau = np.linspace(0.0, h, 200001)
    exact = np.trapezoid(np.exp(-a * (h - tau)) * v(tau), tau)
    step = g0 * v(0.0) + g1 * v(h) + gd0 * v.deriv()(0.0) + gd1 * v.deriv()(h)
    assert step == pytest.approx(exact, rel=1e-9)
    assert e == pytest.approx(np.exp(-a * h))


def test_spline_slopes_exact_for_a_cubic_and_short_records():
    t = np.sort(np.random.default_rng(0).uniform(0, 1, 12))
    y = 1 + t - 2 * t**2 + 3 * t**3
    np.testing.assert_allclose(spline_slopes(t, y), 1 - 4 * t + 9 * t**2, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(spline_slopes(t[:3], y[:3]), np.gradient(y[:3], t[:3]))


@pytest.mark.parametrize("uniform", [True, False])
def test_cubic_sensitivities_are_the_filters_derivatives(uniform):
    t = np.arange(0.0, 0.4, 2e-3)
    if not uniform:
        t = np.sort(np.concatenate([t, t[:-1] + 7e-4]))
    y = np.column_stack([signal(t), np.cos(30.0 * t) * t])
    fn = IndicialFunction("w", AMPS, RATES, hold="cubic")
    z, z_dot, dz, dz_dot = indicial_filter_sensitivities(fn, t, y, REF)
    z0, zd0 = indicial_filter(fn, t, y, REF)
    np.testing.assert_allclose(z, z0, atol=1e-14)
    np.testing.assert_allclose(z_dot, zd0, atol=1e-12)
    p = np.array(AMPS + RATES)
    for i in range(6):
        eps = 1e-6 * p[i]
        up, dn = p.copy(), p.copy()
        up[i] += eps
        dn[i] -= eps
        zp, zdp = indicial_filter(IndicialFunction("w", up[:3], up[3:], hold="cubic"), t, y, REF)
        zm, zdm = indicial_filter(IndicialFunction("w", dn[:3], dn[3:], hold="cubic"), t, y, REF)
        np.testing.assert_allclose(dz[i], (zp - zm) / (2 * eps), atol=1e-7 * np.abs(dz[i]).max())
        np.testing.assert_allclose(dz_dot[i], (zdp - zdm) / (2 * eps), atol=1e-7 * np.abs(dz_dot[i]).max())


def test_unknown_hold_is_refused():
    with pytest.raises(ValueError, match="hold"):
        IndicialFunction("w", AMPS, RATES, hold="quadratic")
