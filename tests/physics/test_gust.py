import numpy as np
import pytest

from svgpipe.physics.gust import gust_1cos, gust_H_from_k, gust_k_from_H
from svgpipe.physics.reference import Reference

REF = Reference()
# A_g = 7.62 m/s (EASA CS 25.345 approach gust) and Table 4 of the paper: docs/PHYSICS.md section 4


def test_table4_half_lengths():
    k = [0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 2.0]
    H = [111, 55.6, 27.8, 13.9, 9.27, 6.95, 5.56, 2.78]  # Table 4, 3 significant digits
    np.testing.assert_allclose(gust_H_from_k(np.array(k), REF), H, rtol=5e-3)
    np.testing.assert_allclose(gust_k_from_H(gust_H_from_k(np.array(k), REF), REF), k, rtol=1e-14)
    with pytest.raises(ValueError):
        gust_H_from_k(0.0, REF)


def test_1cos_shape():
    H = 13.9
    t0 = 0.1
    t = np.linspace(0, 1, 100001)
    ug, ugd = gust_1cos(t, amplitude=7.62, H=H, t0=t0, ref=REF)
    sg = REF.u_inf * (t - t0)
    assert np.all(ug[(sg < 0) | (sg > 2 * H)] == 0)
    i = np.argmax(ug)
    assert ug[i] == pytest.approx(7.62, rel=1e-8)
    assert sg[i] == pytest.approx(H, abs=REF.u_inf * 1e-5)
    np.testing.assert_allclose(ugd, np.gradient(ug, t), atol=1e-3 * np.abs(ugd).max())
    # apparent angle of attack at the peak of the EASA approach gust (A_g = 7.62 m/s), paper Sec. II.C: 6.21 deg
    assert np.degrees(np.arctan(ug.max() / REF.u_inf)) == pytest.approx(6.21, abs=5e-3)
    ug_m, _ = gust_1cos(t, amplitude=-7.62, H=H, t0=t0, ref=REF)
    np.testing.assert_array_equal(ug_m, -ug)


def test_validation_boundaries_and_messages():
    """k and H must be > 0: zero is rejected with a message naming the quantity, any positive value (also
    below 1) is accepted."""
    with pytest.raises(ValueError, match=r"^reduced frequency k must be > 0, got 0\.0$"):
        gust_H_from_k(0.0, REF)
    with pytest.raises(ValueError, match=r"^gust half length H must be > 0, got 0\.0$"):
        gust_k_from_H(0.0, REF)
    with pytest.raises(ValueError, match=r"^gust half length H must be > 0, got 0\.0$"):
        gust_1cos(np.zeros(3), amplitude=7.62, H=0.0, t0=0.0, ref=REF)
    assert gust_k_from_H(0.5, REF) == pytest.approx(np.pi * 1.77 / 0.5)
    assert gust_H_from_k(0.5, REF) == pytest.approx(np.pi * 1.77 / 0.5)
    ug, _ = gust_1cos(np.array([0.5 / 70.0 / 2]), amplitude=2.0, H=0.5, t0=0.0, ref=REF)  # a short gust, s_g = H/2
    assert ug[0] == pytest.approx(1.0)
