"""The condensed QP against control/qp.py's module docstring, typed in here (issue 33; mutmut on control/qp.py):
the angle linear between the knots from theta_0, the cost h sum_j [w_dCL dCL_j^2 + w_dCM dCM_j^2 + w_h h_j^2 +
w_theta theta_j^2 + w_svg theta_SVG,j^2 + w_svg_rate ((theta_SVG,j - theta_SVG,j-1) / h)^2], its expansion
1/2 v' P v + q' v + const, and the limits 0 <= v_k <= theta_max, |v_k - v_(k-1)| <= rate_max B h (v_0 = theta_0)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from svgpipe.control.qp import CondensedQp
from svgpipe.models.controller_file import Limits, Weights


def knot_line(v: np.ndarray, theta0: float, N: int, B: int) -> np.ndarray:
    """theta at grid points 0..N: theta_0, then linear from v_(k-1) to v_k over grid points (k-1) B .. k B."""
    knots = np.concatenate([[theta0], v])
    out = [theta0]
    for j in range(1, N + 1):
        k = (j - 1) // B + 1  # the knot this grid point runs towards
        f = (j - (k - 1) * B) / B
        out.append((1.0 - f) * knots[k - 1] + f * knots[k])
    return np.array(out)


def cost_typed_in(z: np.ndarray, theta: np.ndarray, w: Weights, h: float) -> float:
    zz = z.reshape(-1, 4)
    total = 0.0
    for j in range(1, len(theta)):
        dCL, dCM, hh, th = zz[j - 1]
        rate = (theta[j] - theta[j - 1]) / h
        total += h * (w.dCL * dCL**2 + w.dCM * dCM**2 + w.h * hh**2 + w.theta * th**2 + w.svg * theta[j] ** 2
                      + w.svg_rate * rate**2)
    return total


WEIGHTS = st.builds(Weights, dCL=st.floats(0.1, 5.0), dCM=st.floats(0.1, 5.0), h=st.floats(0.1, 20.0),
                    theta=st.floats(0.1, 5.0), svg=st.floats(1e-4, 1.0), svg_rate=st.floats(1e-6, 1e-2))


@settings(max_examples=60, deadline=None)
@given(K=st.integers(1, 6), B=st.integers(1, 4), h=st.floats(1e-3, 0.05), w=WEIGHTS, seed=st.integers(0, 10**6))
def test_the_expansion_is_the_cost_typed_in(K, B, h, w, seed):
    """For any z = c + S v: cost(z, theta(v)) = 1/2 v' P v + q' v + cost(c, theta(0)), theta linear between the
    knots; ``cost`` is the same sum."""
    N = K * B
    qp = CondensedQp(N, B, h, w, Limits())
    rng = np.random.default_rng(seed)
    S, c = rng.normal(size=(4 * N, K)), rng.normal(size=4 * N)
    v, theta0 = rng.uniform(0.0, 1.0, K), float(rng.uniform(0.0, 1.0))
    theta = qp.grid_angles(v, theta0)
    np.testing.assert_allclose(theta, knot_line(v, theta0, N, B), rtol=1e-12, atol=1e-15)
    full = cost_typed_in(c + S @ v, theta, w, h)
    assert qp.cost(c + S @ v, theta) == pytest.approx(full, rel=1e-10)
    P, q = qp.pq(S, c, theta0)
    const = cost_typed_in(c, qp.grid_angles(np.zeros(K), theta0), w, h)
    assert 0.5 * v @ P @ v + q @ v + const == pytest.approx(full, rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(P, P.T, rtol=1e-12, atol=1e-14)


def test_the_grid_of_one_knot_period():
    """B = 2, N = 4: theta = (t0, (t0 + v1) / 2, v1, (v1 + v2) / 2, v2)."""
    qp = CondensedQp(4, 2, 0.01, Weights(), Limits())
    np.testing.assert_allclose(qp.grid_angles(np.array([0.4, 0.8]), 0.2), [0.2, 0.3, 0.4, 0.6, 0.8], rtol=1e-14)


@pytest.mark.parametrize(("theta_max_deg", "rate_deg", "B", "h"), [(90.0, 900.0, 2, 0.01), (30.0, 60.0, 1, 0.004),
                                                                   (45.0, 300.0, 3, 0.02)])
def test_the_limits_are_the_box_and_the_knots_rate_from_theta0(theta_max_deg, rate_deg, B, h):
    limits = Limits(theta_max_deg=theta_max_deg, rate_max_deg_per_s=rate_deg)
    K = 4
    qp = CondensedQp(K * B, B, h, Weights(), limits)
    rate_knot = math.radians(rate_deg) * B * h
    tmax = math.radians(theta_max_deg)
    assert qp.rate_knot == pytest.approx(rate_knot, rel=1e-14) and qp.theta_max == pytest.approx(tmax, rel=1e-14)
    assert qp.K == K and qp.N == K * B and qp.B == B and qp.h == h
    A, lo, hi = qp.constraints()
    A = A.toarray()
    assert A.shape == (2 * K - 1, K)
    np.testing.assert_array_equal(A[:K], np.eye(K))  # the box of every knot
    for r in range(K - 1):  # v_(r+2) - v_(r+1)
        want = np.zeros(K)
        want[r], want[r + 1] = -1.0, 1.0
        np.testing.assert_array_equal(A[K + r], want)
    np.testing.assert_allclose(lo[1:K], 0.0)
    np.testing.assert_allclose(hi[1:K], tmax, rtol=1e-14)
    np.testing.assert_allclose(lo[K:], -rate_knot, rtol=1e-14)
    np.testing.assert_allclose(hi[K:], rate_knot, rtol=1e-14)
    assert (lo[0], hi[0]) == pytest.approx((0.0, min(tmax, rate_knot)), rel=1e-14)  # from theta_0 = 0
    for theta0 in (0.0, 0.5 * rate_knot, 0.5 * tmax, tmax):
        assert qp.first_bounds(theta0) == pytest.approx(
            (max(0.0, theta0 - rate_knot), min(tmax, theta0 + rate_knot)), rel=1e-14, abs=1e-15)


def test_a_horizon_of_part_of_a_knot_is_refused():
    with pytest.raises(ValueError, match=r"^N = 5 must be a multiple of B = 2$"):
        CondensedQp(5, 2, 0.01, Weights(), Limits())


def test_the_cost_weights_each_signal_by_its_own_weight():
    """One unit of each output at one grid point costs h times its weight; one unit of SVG angle held from
    theta_0 costs h w_svg per grid point and no rate."""
    h, N = 0.01, 3
    w = Weights(dCL=2.0, dCM=3.0, h=5.0, theta=7.0, svg=11.0, svg_rate=13.0)
    qp = CondensedQp(N, 1, h, w, Limits())
    for i, wi in enumerate((w.dCL, w.dCM, w.h, w.theta)):
        z = np.zeros(4 * N)
        z[4 + i] = 1.0
        assert qp.cost(z, np.zeros(N + 1)) == pytest.approx(h * wi, rel=1e-14)
    assert qp.cost(np.zeros(4 * N), np.ones(N + 1)) == pytest.approx(N * h * w.svg, rel=1e-14)
    ramp = np.arange(N + 1) * h  # 1 rad/s
    assert qp.cost(np.zeros(4 * N), ramp) == pytest.approx(h * (w.svg * np.sum(ramp[1:] ** 2) + N * w.svg_rate),
                                                           rel=1e-12)
