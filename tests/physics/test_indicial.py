"""Indicial functions and filters against closed forms, docs/PHYSICS.md values and scipy.signal.lsim."""

import numpy as np
import pytest
from scipy.signal import lsim

from svgpipe.physics.indicial import (
    KUESSNER_3TERM,
    KUESSNER_SEARS_SPARKS,
    WAGNER_JONES,
    IndicialFunction,
    foh_coefficients,
    indicial_filter,
    indicial_from_lists,
    jones_C,
    kuessner_filter,
    theodorsen,
    wagner_filter,
)
from svgpipe.physics.reference import Reference, reduced_time

REF = Reference()
FUNCTIONS = [WAGNER_JONES, KUESSNER_SEARS_SPARKS, KUESSNER_3TERM]


def closed_form(fn: IndicialFunction, s):
    return 1.0 - sum(a * np.exp(-r * s) for a, r in zip(fn.amplitudes, fn.rates, strict=True))


def test_approximations_against_exact_values_of_physics_md():
    """docs/PHYSICS.md lists the EXACT Wagner / Kuessner values (checked to 1e-4 against our Fourier inversion in
    test_potential_flow.py); the exponential fits deviate from them by their known fit errors."""
    s = np.array([1.0, 2.0, 5.0, 10.0, 20.0])
    phi_exact = np.array([0.6006, 0.6693, 0.7882, 0.8750, 0.9367])
    psi_exact = np.array([0.4167, 0.5508, 0.7388, 0.8561, 0.9312])
    # measured worst deviations at these points: Jones 0.0065, Sears-Sparks 0.040, 3-term 0.011
    np.testing.assert_allclose(WAGNER_JONES(s), phi_exact, atol=0.007)
    np.testing.assert_allclose(KUESSNER_SEARS_SPARKS(s), psi_exact, atol=0.041)
    np.testing.assert_allclose(KUESSNER_3TERM(s), psi_exact, atol=0.015)
    assert np.max(np.abs(KUESSNER_SEARS_SPARKS(s) - psi_exact)) > 0.03  # the 2-term fit is visibly worse
    # closed form of the approximations at the same points
    np.testing.assert_allclose(WAGNER_JONES(s), 1 - 0.165 * np.exp(-0.0455 * s) - 0.335 * np.exp(-0.3 * s),
                               rtol=1e-15)
    assert WAGNER_JONES.phi0 == pytest.approx(0.5)
    assert KUESSNER_SEARS_SPARKS.phi0 == pytest.approx(0.0)
    assert KUESSNER_3TERM.phi0 == pytest.approx(0.08)
    assert WAGNER_JONES(-1.0) == 0.0


@pytest.mark.parametrize("fn", FUNCTIONS, ids=lambda f: f.name)
@pytest.mark.parametrize("grid", ["uniform", "nonuniform"])
def test_step_response_equals_indicial_function(fn, grid):
    rng = np.random.default_rng(1)
    if grid == "uniform":
        t = np.arange(2001) * 1e-3
    else:
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(2e-4, 3e-3, 1500))])
    s = reduced_time(t, REF)
    z, z_dot = indicial_filter(fn, t, np.ones_like(t), REF, y_dot=np.zeros_like(t))
    np.testing.assert_allclose(z, closed_form(fn, s), rtol=0, atol=1e-10)
    # dz/dt of a step = dphi/ds * ds/dt (t > 0)
    dphi = sum(a * r * np.exp(-r * s) for a, r in zip(fn.amplitudes, fn.rates, strict=True)) * REF.time_scale
    np.testing.assert_allclose(z_dot, dphi, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("fn", FUNCTIONS, ids=lambda f: f.name)
def test_ramp_response_closed_form(fn):
    # y = t: z(t) = int_0^t phi(u sigma / b) d sigma = t - sum A_i (1 - exp(-a_i t)) / a_i
    t = np.linspace(0.0, 2.0, 801)
    z, z_dot = indicial_filter(fn, t, t, REF, y_dot=np.ones_like(t))
    a = np.asarray(fn.rates) * REF.time_scale
    expected = t - sum(A * (1 - np.exp(-ai * t)) / ai for A, ai in zip(fn.amplitudes, a, strict=True))
    np.testing.assert_allclose(z, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(z_dot, closed_form(fn, reduced_time(t, REF)), rtol=0, atol=1e-11)


@pytest.mark.parametrize("fn", FUNCTIONS, ids=lambda f: f.name)
def test_matches_lsim_of_statespace_for_piecewise_linear_input(fn):
    """scipy.signal.lsim with linear interpolation integrates the same LTI system exactly."""
    rng = np.random.default_rng(2)
    t = np.arange(600) * 2e-3
    y = np.cumsum(rng.normal(size=t.size)) * 0.1
    z, _ = wagner_filter(t, y, REF, fn=fn)
    A, B, C, D = fn.statespace(REF)
    _, z_ref, _ = lsim((A, B, C, D), y, t, interp=True)
    np.testing.assert_allclose(z, z_ref, rtol=0, atol=1e-10 * np.abs(y).max())


def test_two_dimensional_is_columnwise_and_y_dot_used():
    t = np.linspace(0, 1, 300)
    y = np.column_stack([np.sin(5 * t), t**2])
    z, zd = kuessner_filter(t, y, REF, fn=KUESSNER_3TERM)
    for j in range(2):
        zj, zdj = kuessner_filter(t, y[:, j], REF, fn=KUESSNER_3TERM)
        np.testing.assert_allclose(z[:, j], zj, rtol=1e-14, atol=0)
        np.testing.assert_allclose(zd[:, j], zdj, rtol=1e-14, atol=0)
    # the feed-through part of z_dot uses the given y_dot
    yd = np.column_stack([5 * np.cos(5 * t), 2 * t])
    _, zd_exact = kuessner_filter(t, y, REF, fn=KUESSNER_3TERM, y_dot=yd)
    _, zd_zero = kuessner_filter(t, y, REF, fn=KUESSNER_3TERM, y_dot=np.zeros_like(yd))
    np.testing.assert_allclose(zd_exact - zd_zero, KUESSNER_3TERM.phi0 * yd, rtol=1e-12, atol=1e-14)


def test_statespace_step_response():
    A, B, C, D = WAGNER_JONES.statespace(REF)
    t = np.linspace(0, 1, 50)
    _, z, _ = lsim((A, B, C, D), np.ones_like(t), t)
    np.testing.assert_allclose(z, closed_form(WAGNER_JONES, reduced_time(t, REF)), atol=1e-10)


def test_theodorsen_exact_values():
    # docs/PHYSICS.md, 5 decimals
    for k, c in [(0.1, 0.83192 - 0.17230j), (0.5, 0.59794 - 0.15071j), (1.0, 0.53943 - 0.10027j)]:
        v = theodorsen(k)
        assert abs(v.real - c.real) < 5e-6 and abs(v.imag - c.imag) < 5e-6
    # limits: C -> 1 as k -> 0, C -> 1/2 as k -> infinity
    assert abs(theodorsen(1e-6) - 1) < 1e-4
    assert abs(theodorsen(1e4) - 0.5) < 1e-4


def test_jones_closed_form_and_accuracy():
    k = np.linspace(1e-3, 5.0, 5001)
    p = 1j * k
    rational = (0.5 * p**2 + 0.2807575 * p + 0.01365) / (p**2 + 0.3455 * p + 0.01365)
    np.testing.assert_allclose(jones_C(k), rational, rtol=1e-13)
    # docs/PHYSICS.md prints 0.28076 (rounded): that form agrees to its digits
    printed = (0.5 * p**2 + 0.28076 * p + 0.01365) / (p**2 + 0.3455 * p + 0.01365)
    assert np.max(np.abs(jones_C(k) - printed)) < 1e-5
    # Jones vs exact Theodorsen: max |difference| 0.0145 (at k ~ 0.41) on (0, 5]
    err = np.abs(jones_C(k) - theodorsen(k))
    assert 0.010 < err.max() < 0.015
    assert 0.3 < k[err.argmax()] < 0.5


def test_invalid_indicial_function():
    with pytest.raises(ValueError):
        IndicialFunction("bad", (0.5,), (0.1, 0.2))
    with pytest.raises(ValueError):
        IndicialFunction("bad", (0.5,), (-0.1,))
    with pytest.raises(ValueError, match="strictly increasing"):
        indicial_filter(WAGNER_JONES, [0.0, 0.0, 1.0], [1.0, 1.0, 1.0], REF)


def _series(x: float, shift: int) -> float:
    """sum_{n >= 0} (-x)^n / (n + shift)!: (1 - e^-x)/x for shift 1, (x - 1 + e^-x)/x^2 for shift 2."""
    import math

    return math.fsum((-x) ** n / math.factorial(n + shift) for n in range(40))


@pytest.mark.parametrize("x", [1e-12, 1e-9, 5e-7, 1e-5, 5e-4, 9.9e-4, 1.1e-3, 0.1, 0.9])
def test_foh_coefficients_against_their_series(x):
    """The first-order-hold step of w' = -a w + v: e = exp(-x), g1 = h phi2(x), g0 = h phi1(x) - g1 with
    phi1 = (1 - e^-x)/x, phi2 = (x - 1 + e^-x)/x^2, x = a h; both branches (series below 1e-3, closed form
    above) to 1e-13 against the Taylor series summed exactly (40 terms, x < 1)."""
    h = 2e-3
    e, g0, g1 = foh_coefficients(np.asarray(x / h), np.asarray(h))
    np.testing.assert_allclose(e, np.exp(-x), rtol=1e-15)
    np.testing.assert_allclose(g1, h * _series(x, 2), rtol=1e-13)
    np.testing.assert_allclose(g0, h * (_series(x, 1) - _series(x, 2)), rtol=1e-13)


def test_foh_step_is_exact_for_a_linear_input():
    """w(h) of w' = -a w + v, w(0) = w0, v linear from v0 to v1 over h, in closed form."""
    a, h, w0, v0, v1 = 37.0, 4e-3, 0.3, -1.2, 2.5
    e, g0, g1 = foh_coefficients(np.asarray(a), np.asarray(h))
    slope = (v1 - v0) / h
    # particular solution of w' = -a w + v0 + slope t: w_p = (v0 - slope/a)/a + slope t / a
    wp = lambda t: (v0 - slope / a) / a + slope * t / a  # noqa: E731
    exact = wp(h) + (w0 - wp(0.0)) * np.exp(-a * h)
    assert e * w0 + g0 * v0 + g1 * v1 == pytest.approx(exact, rel=1e-14)


def test_single_sample_and_default_derivative():
    """One sample: z = phi0 y (the jump at t[0]), z_dot = phi0 y_dot + sum_i A_i a_i y (the lag states start
    to fill); without y_dot the derivative is numpy.gradient's (zero for one sample)."""
    lag = (0.165 * 0.0455 + 0.335 * 0.3) * 70.0 / 1.77 * 2.0  # sum_i A_i beta_i u_inf / b times y = 2
    z, zd = indicial_filter(WAGNER_JONES, [0.0], [2.0], REF)
    assert z.tolist() == [1.0] and zd[0] == pytest.approx(lag, rel=1e-14)
    z, zd = indicial_filter(WAGNER_JONES, [0.0], [2.0], REF, y_dot=[4.0])
    assert z.tolist() == [1.0] and zd[0] == pytest.approx(2.0 + lag, rel=1e-14)
    t = np.linspace(0.0, 0.1, 11)
    y = t**2
    _, zd_default = indicial_filter(WAGNER_JONES, t, y, REF)
    _, zd_given = indicial_filter(WAGNER_JONES, t, y, REF, y_dot=np.gradient(y, t))
    np.testing.assert_allclose(zd_default, zd_given, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match=r"^y must have shape \(n_t, \.\.\.\) matching t \(3,\), got \(2,\)$"):
        indicial_filter(WAGNER_JONES, [0.0, 1.0, 2.0], [1.0, 2.0], REF)


def test_nearly_uniform_grid_is_treated_as_uniform_and_a_jittered_one_is_not():
    """A ramp y = t is piecewise linear on any grid, so z = t - sum_i A_i (1 - e^{-a_i t}) / a_i exactly: on a
    grid with 1e-3 relative jitter (the general loop) and on one with 1e-13 (the uniform fast path)."""
    rng = np.random.default_rng(5)
    t = np.arange(400) * 1e-3
    a = np.array([0.058, 0.364, 2.42]) * 70.0 / 1.77
    amp = np.array([0.236, 0.513, 0.171])

    def exact(tt):
        return tt - sum(A * (1 - np.exp(-ai * tt)) / ai for A, ai in zip(amp, a, strict=True))

    t_j = t + np.r_[0.0, rng.uniform(-1e-6, 1e-6, t.size - 1)]  # 1e-3 of dt
    z_j, _ = indicial_filter(KUESSNER_3TERM, t_j, t_j, REF, y_dot=np.ones_like(t))
    np.testing.assert_allclose(z_j, exact(t_j), rtol=0, atol=1e-13)
    assert np.max(np.abs(exact(t_j) - exact(t))) > 1e-7  # the jitter matters
    t_tiny = t * (1 + 1e-13)
    z_tiny, _ = indicial_filter(KUESSNER_3TERM, t_tiny, t_tiny, REF, y_dot=np.ones_like(t))
    np.testing.assert_allclose(z_tiny, exact(t_tiny), rtol=0, atol=1e-13)


def test_theodorsen_limits_and_shapes():
    assert theodorsen(0.0) == 1.0 + 0j
    out = theodorsen(np.array([0.0, 0.1]))
    assert out.shape == (2,) and out[0] == 1.0 and abs(out[1] - (0.83192 - 0.17230j)) < 1e-5
    assert isinstance(theodorsen(0.5), complex) and isinstance(jones_C(0.5), complex)
    assert jones_C(np.array([0.5, 1.0])).shape == (2,)


def test_indicial_function_messages_and_lists():
    with pytest.raises(ValueError, match=r"^bad: 1 amplitudes but 2 rates$"):
        IndicialFunction("bad", (0.5,), (0.1, 0.2))
    with pytest.raises(ValueError, match=r"^bad: rates must be positive and finite$"):
        IndicialFunction("bad", (0.5,), (0.0,))
    with pytest.raises(ValueError, match=r"^bad: amplitudes must be finite$"):
        IndicialFunction("bad", (float("nan"),), (0.1,))
    fn = indicial_from_lists("mine", [0.165, 0.335], [0.0455, 0.3])
    assert fn == WAGNER_JONES.__class__("mine", (0.165, 0.335), (0.0455, 0.3))
    assert fn.n_states == 2 and fn.amplitudes == (0.165, 0.335) and isinstance(fn.rates[0], float)


def test_indicial_function_is_frozen_and_normalizes_its_constants():
    """Lists or ints given: stored as tuples of floats (hashable, comparable with the literature tuples)."""
    import dataclasses

    fn = IndicialFunction("x", [1, 0], [2, 3])  # type: ignore[arg-type]
    assert fn.amplitudes == (1.0, 0.0) and type(fn.amplitudes) is tuple and type(fn.amplitudes[0]) is float
    assert fn.rates == (2.0, 3.0) and type(fn.rates) is tuple and type(fn.rates[0]) is float
    assert hash(fn) == hash(IndicialFunction("x", (1.0, 0.0), (2.0, 3.0)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        fn.rates = (1.0,)  # type: ignore[misc]


def test_names_of_the_literature_functions():
    """The names written into model files next to the constants."""
    assert (WAGNER_JONES.name, KUESSNER_SEARS_SPARKS.name, KUESSNER_3TERM.name) == (
        "wagner_jones", "kuessner_sears_sparks", "kuessner_3term")


def test_a_grid_off_uniform_by_1e7_takes_the_general_path():
    """1e-7 relative jitter is far above the 1e-9 uniformity tolerance: the exact non-uniform recursion must be
    used (treated as uniform, z would be off by ~z' dt 1e-7 = 4e-11 here)."""
    t = np.arange(400) * 1e-3
    t_j = t + np.r_[0.0, 1e-10 * (-1.0) ** np.arange(t.size - 1)]
    a = np.array([0.13, 1.0]) * 70.0 / 1.77  # Sears-Sparks rates in 1/s
    exact = t_j - sum(0.5 * (1 - np.exp(-ai * t_j)) / ai for ai in a)  # ramp response, as above
    z, _ = indicial_filter(KUESSNER_SEARS_SPARKS, t_j, t_j, REF, y_dot=np.ones_like(t))
    np.testing.assert_allclose(z, exact, rtol=0, atol=1e-13)


def test_two_samples_default_derivative_is_the_slope():
    """With two samples numpy.gradient is the slope: z_dot = phi0 slope + sum_i (-a_i w_i + A_i a_i y)."""
    t, y = np.array([0.0, 0.01]), np.array([0.0, 1.0])
    _, zd = indicial_filter(WAGNER_JONES, t, y, REF)
    _, zd_given = indicial_filter(WAGNER_JONES, t, y, REF, y_dot=np.array([100.0, 100.0]))
    np.testing.assert_allclose(zd, zd_given, rtol=1e-14)
    assert zd[0] == pytest.approx(0.5 * 100.0, rel=1e-14)  # at t = 0: only the feed-through of the slope
    # and z itself: the ramp y = 100 t has z = 100 (t - sum_i A_i (1 - e^{-a_i t}) / a_i) (Jones' constants)
    z, _ = indicial_filter(WAGNER_JONES, t, y, REF)
    a = np.array([0.0455, 0.3]) * 70.0 / 1.77
    assert z[1] == pytest.approx(100 * (0.01 - sum(A * (1 - np.exp(-ai * 0.01)) / ai
                                                   for A, ai in zip((0.165, 0.335), a, strict=True))), rel=1e-13)


def test_decreasing_time_message():
    with pytest.raises(ValueError, match=r"^t must be strictly increasing$"):
        indicial_filter(WAGNER_JONES, [0.0, 2.0, 1.0], [1.0, 1.0, 1.0], REF)


def test_filter_is_time_invariant_on_a_grid_not_starting_at_zero():
    """Zero states at t[0], whatever t[0] is: the same samples on t + 5 s give the same z (uniform fast path)."""
    t = np.arange(300) * 1e-3
    y = np.sin(25 * t) + t
    z0, zd0 = indicial_filter(KUESSNER_3TERM, t, y, REF)
    z5, zd5 = indicial_filter(KUESSNER_3TERM, t + 5.0, y, REF)
    np.testing.assert_allclose(z5, z0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(zd5, zd0, rtol=0, atol=1e-9)


@pytest.mark.parametrize("uniform", [True, False])
def test_filter_sensitivities_are_the_derivatives_of_the_filter(uniform):
    """indicial_filter_sensitivities: (z, z') equal indicial_filter's, and their derivatives with respect to every
    amplitude and rate equal central differences of indicial_filter (the same discrete recursion) to 1e-6."""
    from svgpipe.physics.indicial import indicial_filter_sensitivities

    ref = Reference()
    t = np.linspace(0, 0.5, 301) if uniform else np.sort(np.random.default_rng(0).uniform(0, 0.5, 300))
    y = np.column_stack([np.sin(20 * t) ** 2, t * np.exp(-3 * t)])
    yd = np.gradient(y, t, axis=0)
    fn = IndicialFunction("f", (0.2, 0.5, 0.1), (0.04, 0.3, 2.0))
    z, zd, dz, dzd = indicial_filter_sensitivities(fn, t, y, ref, y_dot=yd)
    z0, zd0 = indicial_filter(fn, t, y, ref, y_dot=yd)
    np.testing.assert_allclose(z, z0, atol=1e-14)
    np.testing.assert_allclose(zd, zd0, atol=1e-12)
    p = np.array(fn.amplitudes + fn.rates)
    for k in range(6):
        h = 1e-6 * p[k]
        hi, lo = p.copy(), p.copy()
        hi[k] += h
        lo[k] -= h
        (a, ad), (b, bd) = (indicial_filter(IndicialFunction("f", tuple(q[:3]), tuple(q[3:])), t, y, ref, y_dot=yd)
                            for q in (hi, lo))
        np.testing.assert_allclose(dz[k], (a - b) / (2 * h), atol=1e-6 * np.abs(dz[k]).max())
        np.testing.assert_allclose(dzd[k], (ad - bd) / (2 * h), atol=1e-6 * np.abs(dzd[k]).max())
