"""Potential-flow references: Lee et al. flutter speed and rigid-airfoil 1-cos gust peaks."""

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from scipy.signal import fftconvolve

from svgpipe.physics.indicial import KUESSNER_3TERM, KUESSNER_SEARS_SPARKS
from svgpipe.physics.potential_flow import (
    TypicalSection,
    flutter_speed,
    kuessner_exact,
    rigid_gust_lift,
    wagner_exact,
)
from svgpipe.physics.reference import Reference

H_OVER_B = [2, np.pi, 5, 10, 8 * np.pi, 50, 100]
EXACT_PEAK_RATIO = [0.462, 0.546, 0.634, 0.757, 0.881, 0.937, 0.968]  # docs/PHYSICS.md, exact Kuessner


def test_lee_price_wong_flutter_speed():
    u = flutter_speed(TypicalSection())  # mu=100, a=-1/2, x_a=0.25, r_a=0.5, omega_bar=0.2, zeta=0
    assert u == pytest.approx(6.2851, rel=1e-3)  # we get 6.28509 (2e-6 relative)


def peak_ratio(Hb: float, fn) -> float:
    s = np.linspace(0, 2 * Hb + 30, 30001)
    w = np.where(s <= 2 * Hb, 0.5 * (1 - np.cos(np.pi * s / Hb)), 0.0)
    return rigid_gust_lift(s, w, fn).max() / (2 * np.pi)


def test_rigid_1cos_peak_ratios_three_term_kuessner():
    got = np.array([peak_ratio(hb, KUESSNER_3TERM) for hb in H_OVER_B])
    # measured worst deviation from the exact-Kuessner ratios: 0.0103 (H/b = 2)
    np.testing.assert_allclose(got, EXACT_PEAK_RATIO, atol=0.011)


def test_rigid_1cos_peak_ratios_sears_sparks():
    got = np.array([peak_ratio(hb, KUESSNER_SEARS_SPARKS) for hb in H_OVER_B])
    # the 2-term fit is worse on long gusts: measured worst 0.029 (H/b = 50)
    np.testing.assert_allclose(got, EXACT_PEAK_RATIO, atol=0.03)


def test_quasi_steady_limits():
    assert peak_ratio(2000.0, KUESSNER_3TERM) == pytest.approx(1.0, abs=2e-3)
    ref = Reference()
    assert 2 * np.pi * ref.b / ref.u_inf == pytest.approx(0.159, abs=5e-4)  # Eq. 15


def test_exact_wagner_kuessner_match_physics_md():
    s = np.array([1.0, 2.0, 5.0, 10.0, 20.0])
    np.testing.assert_allclose(wagner_exact(s), [0.6006, 0.6693, 0.7882, 0.8750, 0.9367], atol=1e-4)
    np.testing.assert_allclose(kuessner_exact(s), [0.4167, 0.5508, 0.7388, 0.8561, 0.9312], atol=1e-4)
    assert wagner_exact(1e-4) == pytest.approx(0.5, abs=2e-3)  # phi(0+) = 1/2
    assert kuessner_exact(1e-6) == pytest.approx(0.0, abs=2e-3)


def test_rigid_1cos_peak_ratios_exact_kuessner():
    """Confirms the gust definition: exact Kuessner (tabulated, spline in sqrt(s)) reproduces docs/PHYSICS.md."""
    r = np.linspace(0, np.sqrt(230), 100)
    psi = CubicSpline(r, kuessner_exact(r**2))
    ds = 0.01
    for hb, expected in zip(H_OVER_B, EXACT_PEAK_RATIO, strict=True):
        s = np.arange(0, 2 * hb + 20, ds)
        w_dot = np.where(s <= 2 * hb, 0.5 * np.pi / hb * np.sin(np.pi * s / hb), 0.0)
        cl_ratio = fftconvolve(w_dot, psi(np.sqrt(s)))[: s.size] * ds  # int psi(s - sigma) w'(sigma) d sigma
        assert cl_ratio.max() == pytest.approx(expected, abs=1.5e-3)
