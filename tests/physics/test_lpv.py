"""Tests for svgpipe.physics.lpv: simulation scheme against solve_ivp, frozen-p algebra, serialization."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp
from scipy.signal import lsim

from svgpipe.physics.lpv import (
    LpvModel,
    MultiLpvModel,
    affine_recurrence,
    batched_expm,
    frozen_poles_zeros,
    frozen_spectral_abscissa,
    frozen_statespace,
    is_frozen_stable,
    lpv_from_dict,
    lpv_to_dict,
    simulate_lpv,
    transform_lpv,
)
from svgpipe.synth.svg_truth import CONVECTIVE_TIME, SVG_SCHEDULES, paper_like_svg_truth, svg_angle, synthetic_svg_case


def _reference_solution(model: LpvModel, t, p, u, x0=None):
    """solve_ivp (DOP853, rtol 1e-12) of the same ODE with p and u linear between samples, integrated one
    sample interval at a time so that the integrator never steps across a kink of the interpolated input."""
    x = np.zeros((len(t), model.n_x))
    x[0] = np.zeros(model.n_x) if x0 is None else x0
    for k in range(len(t) - 1):
        t0, t1 = t[k], t[k + 1]
        dp, du = (p[k + 1] - p[k]) / (t1 - t0), (u[k + 1] - u[k]) / (t1 - t0)

        def rhs(tau, xx, k=k, t0=t0, dp=dp, du=du):
            pk = p[k] + dp * (tau - t0)
            uk = u[k] + du * (tau - t0)
            return (model.A0 + pk * model.A1) @ xx + (model.B0[:, 0] + pk * model.B1[:, 0]) * uk

        sol = solve_ivp(rhs, (t0, t1), x[k], method="DOP853", rtol=1e-12, atol=1e-15)
        x[k + 1] = sol.y[:, -1]
    y = x @ model.C0.T + p[:, None] * (x @ model.C1.T) + u[:, None] @ model.D0.T + (p * u)[:, None] @ model.D1.T
    return y, x


def _smooth_input(t):
    """A Kuessner-filtered fast deployment (p = u in rad), computed with scipy.signal.lsim (independent)."""
    theta = svg_angle(t, SVG_SCHEDULES["fast_step"])
    r = 70.0 / 1.77
    sys = (np.diag([-0.13 * r, -r]), np.array([[0.065 * r], [0.5 * r]]), np.array([[1.0, 1.0]]), [[0.0]])
    _, z, _ = lsim(sys, theta, t, interp=True)
    return z


def test_batched_expm_matches_scipy_including_scaling():
    rng = np.random.default_rng(1)
    M = rng.normal(size=(50, 4, 4)) * rng.choice([0.01, 0.3, 5.0, 40.0], size=(50, 1, 1))
    ours = batched_expm(M)
    ref = np.stack([scipy.linalg.expm(m) for m in M])
    rel = np.abs(ours - ref).max(axis=(1, 2)) / np.abs(ref).max(axis=(1, 2))
    assert rel.max() < 1e-12


def test_affine_recurrence_matches_loop():
    rng = np.random.default_rng(2)
    K, n = 777, 3
    Phi = 0.9 * np.eye(n) + 0.05 * rng.normal(size=(K, n, n))
    g = rng.normal(size=(K, n))
    x0 = rng.normal(size=n)
    x = np.empty((K + 1, n))
    x[0] = x0
    for k in range(K):
        x[k + 1] = Phi[k] @ x[k] + g[k]
    np.testing.assert_allclose(affine_recurrence(Phi, g, x0), x, rtol=1e-11, atol=1e-11)


def test_simulate_matches_solve_ivp_uniform_grid():
    model = paper_like_svg_truth()
    t = np.arange(0.0, 0.4 + 5e-4, 1e-3)
    p = _smooth_input(t)
    y, x = simulate_lpv(model, t, p, p)
    y_ref, x_ref = _reference_solution(model, t, p, p)
    scale = np.abs(y_ref).max(axis=0)
    assert np.max(np.abs(y - y_ref) / scale) < 2e-9  # measured 4e-10 at h = 1 ms (4th order)
    assert np.max(np.abs(x - x_ref)) / np.abs(x_ref).max() < 1e-8


def test_simulate_nonuniform_grid_and_x0_and_fourth_order():
    model = paper_like_svg_truth()
    rng = np.random.default_rng(3)
    t = np.unique(np.concatenate([[0.0, 0.3], rng.uniform(0, 0.3, 200)]))
    p = 1.2 * np.sin(7.0 * t) ** 2
    u = np.cos(5.0 * t)
    x0 = np.array([0.3, -0.2])
    y, _ = simulate_lpv(model, t, p, u, x0=x0)
    y_ref, _ = _reference_solution(model, t, p, u, x0=x0)
    assert np.max(np.abs(y - y_ref)) / np.abs(y_ref).max() < 1e-6

    # the scheme is 4th order for the ODE whose p and u are linear between the given samples: keep one
    # piecewise-linear input (knots every 10 ms) and refine the step by inserting interpolated samples
    tk = np.arange(0.0, 0.4 + 1e-9, 0.01)
    pk, uk = 1.5 * np.sin(9.0 * tk) ** 2, np.cos(13.0 * tk)

    def y_end(refine):
        tt = np.linspace(0.0, 0.4, (len(tk) - 1) * refine + 1)
        yy, _ = simulate_lpv(model, tt, np.interp(tt, tk, pk), np.interp(tt, tk, uk))
        return yy[-1]

    ref = y_end(64)
    e1, e2 = np.abs(y_end(1) - ref).max(), np.abs(y_end(2) - ref).max()
    assert e1 < 1e-5 * np.abs(ref).max()  # even at h = 10 ms ~ T2 / 4
    assert 12.0 < e1 / e2 < 20.0, e1 / e2  # ~2^4


def test_frozen_zeros_of_truth_match_closed_form():
    """G_i = -K/(1 + T1 s) + A s/(1 + T2 s): zeros are the roots of A T1 s^2 + (A - K T2) s - K."""
    K = np.array([0.27, -0.05])
    a = np.array([0.4, -0.08])
    T1, T2, p0, (c1, c2) = 5 * CONVECTIVE_TIME, 1.5 * CONVECTIVE_TIME, np.deg2rad(20.0), (-0.2, 0.3)
    model = paper_like_svg_truth()
    ps = np.array([0.0, 0.1, 0.25, 0.5, 1.0, np.pi / 2])
    for fr in frozen_poles_zeros(model, ps):
        T1p, T2p = T1 / (1 + c1 * fr.p), T2 / (1 + c2 * fr.p)
        np.testing.assert_allclose(np.sort(fr.poles.real), np.sort([-1 / T1p, -1 / T2p]), rtol=1e-12)
        for i in range(2):
            A = a[i] * (fr.p - p0) * T2p
            expected = np.roots([A * T1p, A - K[i] * T2p, -K[i]]).astype(complex)
            assert len(fr.zeros[i]) == 2
            for z in expected:  # same multiset of roots
                assert np.min(np.abs(fr.zeros[i] - z)) < 1e-7 * abs(z)
            assert fr.rhp_zero(i) == (fr.p > p0)


def test_truth_is_paper_like():
    model = paper_like_svg_truth()
    t = np.arange(0.0, 2.0 + 5e-4, 1e-3)
    # steady full deployment
    A, B, C, D = frozen_statespace(model, np.pi / 2)
    dc = (D - C @ np.linalg.solve(A, B)).ravel() * np.pi / 2
    assert -0.5 <= dc[0] <= -0.3
    assert 0.0 < abs(dc[1]) < abs(dc[0]) / 3
    # fast full deployment: adverse (positive) lift first; slow ramp: no lift rise at all
    _, _, _, y_fast = synthetic_svg_case(model, t, svg_angle(t, SVG_SCHEDULES["fast_step"]))
    _, _, _, y_slow = synthetic_svg_case(model, t, svg_angle(t, SVG_SCHEDULES["slow_ramp"]))
    early = (t > 0.1) & (t < 0.3)
    assert y_fast[early, 0].max() > 0.01
    assert y_slow[:, 0].max() <= 1e-9
    # time constants of a few convective times
    poles = np.linalg.eigvals(model.A0).real
    assert np.all((-1 / poles > CONVECTIVE_TIME) & (-1 / poles < 10 * CONVECTIVE_TIME))


def test_frozen_stability():
    model = paper_like_svg_truth()
    assert is_frozen_stable(model, 0.0, np.pi / 2)
    # A1 that moves the slow pole to the right: -7.9 + 6 p crosses zero at p ~ 1.3 rad
    A1 = np.array(model.A1)
    A1[0, 0] = 6.0
    unstable = LpvModel(model.A0, A1, model.B0, model.B1, model.C0, model.C1, model.D0, model.D1)
    assert is_frozen_stable(unstable, 0.0, 1.0)
    assert not is_frozen_stable(unstable, 0.0, np.pi / 2)
    ps = np.linspace(0, 2, 5)
    expected = [np.linalg.eigvals(unstable.A0 + p * A1).real.max() for p in ps]
    np.testing.assert_allclose(frozen_spectral_abscissa(unstable, ps), expected, rtol=1e-12)


def test_dict_round_trip_and_validation():
    model = paper_like_svg_truth()
    d = json.loads(json.dumps(lpv_to_dict(model)))
    assert set(d) == {"A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1"}
    assert d["B0"] == [[float(v)] for v in model.B0.ravel()]  # lists of rows
    back = lpv_from_dict(d)
    for key in d:
        np.testing.assert_array_equal(getattr(back, key), getattr(model, key))
    with pytest.raises(KeyError):
        lpv_from_dict({k: v for k, v in d.items() if k != "D1"})
    with pytest.raises(ValueError, match="C1"):
        LpvModel(model.A0, model.A1, model.B0, model.B1, model.C0, np.zeros((2, 3)), model.D0, model.D1)


def test_transform_keeps_input_output_behaviour():
    model = paper_like_svg_truth()
    T = np.array([[2.0, 0.3], [-0.1, 0.7]])
    t = np.arange(0, 0.5, 1e-3)
    p = _smooth_input(t)
    y1, _ = simulate_lpv(model, t, p, p)
    y2, _ = simulate_lpv(transform_lpv(model, T), t, p, p)
    np.testing.assert_allclose(y2, y1, atol=1e-12)


# --------------------------------------------------------------------------------------------------
# several scheduling signals (MultiLpvModel)
# --------------------------------------------------------------------------------------------------


def _two_signal_model() -> MultiLpvModel:
    base = paper_like_svg_truth()
    rng = np.random.default_rng(5)
    A2 = 0.5 * np.diag(np.diag(base.A0))
    return MultiLpvModel(base.A0, np.stack([base.A1, A2]), base.B0, np.stack([base.B1, 0.1 * base.B0]), base.C0,
                         np.stack([base.C1, rng.normal(size=(2, 2))]), base.D0, np.stack([base.D1, [[0.3], [0.1]]]))


def test_multi_model_views_and_validation():
    truth = paper_like_svg_truth()
    multi = truth.as_multi()
    assert multi.n_p == 1 and truth.n_p == 1
    for key in ("A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1"):
        np.testing.assert_array_equal(getattr(multi.single(), key), getattr(truth, key))
    np.testing.assert_array_equal(multi.Ap[0], truth.A1)
    with pytest.raises(ValueError, match="exactly one"):
        _two_signal_model().single()
    with pytest.raises(ValueError, match="Cp"):
        MultiLpvModel(truth.A0, np.zeros((2, 2, 2)), truth.B0, np.zeros((2, 2, 1)), truth.C0, np.zeros((1, 2, 2)),
                      truth.D0, np.zeros((2, 2, 1)))
    lti = MultiLpvModel.from_lti(truth.A0, truth.B0, truth.C0, truth.D0)
    assert lti.n_p == 0
    t = np.arange(0.0, 0.3, 1e-3)
    y_lti, _ = simulate_lpv(lti, t, np.zeros((len(t), 0)), np.sin(9 * t))
    y_ref, _ = simulate_lpv(LpvModel.from_lti(truth.A0, truth.B0, truth.C0, truth.D0), t, np.zeros(len(t)),
                            np.sin(9 * t))
    np.testing.assert_array_equal(y_lti, y_ref)


def test_two_signal_simulation_matches_solve_ivp():
    model = _two_signal_model()
    t = np.arange(0.0, 0.3 + 5e-4, 1e-3)
    P = np.column_stack([_smooth_input(t), 0.04 * np.sin(31.0 * t)])  # z_K-like angle and a heave-like signal
    u = P[:, 0]
    y, _ = simulate_lpv(model, t, P, u)

    def rhs(tau, x):
        pk = np.array([np.interp(tau, t, P[:, 0]), np.interp(tau, t, P[:, 1])])
        A = model.A0 + np.tensordot(pk, model.Ap, axes=1)
        B = model.B0 + np.tensordot(pk, model.Bp, axes=1)
        return A @ x + B[:, 0] * np.interp(tau, t, u)

    sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(2), t_eval=t, method="DOP853", rtol=1e-11, atol=1e-14,
                    max_step=1e-3)
    x = sol.y.T
    C = model.C0[None] + np.einsum("ki,iab->kab", P, model.Cp)
    D = model.D0[None] + np.einsum("ki,iab->kab", P, model.Dp)
    y_ref = np.einsum("kab,kb->ka", C, x) + D[:, :, 0] * u[:, None]
    assert np.max(np.abs(y - y_ref)) / np.abs(y_ref).max() < 1e-6  # solve_ivp steps across the input's kinks


def test_one_signal_model_is_the_multi_model_with_one_signal():
    truth = paper_like_svg_truth()
    t = np.arange(0.0, 0.4, 1e-3)
    p = _smooth_input(t)
    y1, x1 = simulate_lpv(truth, t, p, p)
    y2, x2 = simulate_lpv(truth.as_multi(), t, p[:, None], p)
    np.testing.assert_array_equal(y1, y2)
    # a second signal that repeats the first with the same blocks is the first with doubled blocks
    m = truth.as_multi()
    dup = MultiLpvModel(m.A0, np.concatenate([m.Ap, m.Ap]), m.B0, np.concatenate([m.Bp, m.Bp]), m.C0,
                        np.concatenate([m.Cp, m.Cp]), m.D0, np.concatenate([m.Dp, m.Dp]))
    doubled = LpvModel(truth.A0, 2 * truth.A1, truth.B0, 2 * truth.B1, truth.C0, 2 * truth.C1, truth.D0, 2 * truth.D1)
    np.testing.assert_allclose(simulate_lpv(dup, t, np.column_stack([p, p]), p)[0],
                               simulate_lpv(doubled, t, p, p)[0], rtol=1e-12, atol=1e-14)


def test_frozen_stability_of_a_model_without_scheduling_signals():
    """n_p = 0 (an LTI candidate of the LPV search, issue 27): the one frozen A is A0; a stable and an unstable A0."""
    m = _two_signal_model()
    lti = MultiLpvModel(m.A0, m.Ap[:0], m.B0, m.Bp[:0], m.C0, m.Cp[:0], m.D0, m.Dp[:0])
    assert lti.n_p == 0 and np.linalg.eigvals(m.A0).real.max() < 0
    assert is_frozen_stable(lti, [], [])
    shift = np.linalg.eigvals(m.A0).real.max() - 0.1  # moves the slowest pole to +0.1 1/s
    bad = MultiLpvModel(m.A0 - shift * np.eye(len(m.A0)), m.Ap[:0], m.B0, m.Bp[:0], m.C0, m.Cp[:0], m.D0, m.Dp[:0])
    assert not is_frozen_stable(bad, [], [])
    assert not is_frozen_stable(lti, [], [], margin=1e6)


def test_multi_frozen_analysis_and_serialization():
    model = _two_signal_model()
    A, B, C, D = frozen_statespace(model, [0.7, -0.02])
    np.testing.assert_allclose(A, model.A0 + 0.7 * model.Ap[0] - 0.02 * model.Ap[1], rtol=1e-14)
    np.testing.assert_allclose(D, model.D0 + 0.7 * model.Dp[0] - 0.02 * model.Dp[1], rtol=1e-14)
    (fr,) = frozen_poles_zeros(model, [[0.7, -0.02]])
    assert fr.p == 0.7 and fr.p_vector == (0.7, -0.02)
    np.testing.assert_allclose(np.sort(fr.poles.real), np.sort(np.linalg.eigvals(A).real), rtol=1e-12)
    assert is_frozen_stable(model, [0.0, -0.05], [np.pi / 2, 0.05])
    assert not is_frozen_stable(model, [0.0, -5.0], [np.pi / 2, 0.05])  # A2 = 0.5 diag(A0): unstable for p2 < -2
    assert frozen_spectral_abscissa(model, np.array([[0.0, -3.0]]))[0] > 0
    d = json.loads(json.dumps(lpv_to_dict(model)))
    assert sorted(d) == sorted(f"{b}{i}" for b in "ABCD" for i in range(3))
    back = lpv_from_dict(d)
    assert isinstance(back, MultiLpvModel)
    for key in ("A0", "Ap", "B0", "Bp", "C0", "Cp", "D0", "Dp"):
        np.testing.assert_array_equal(getattr(back, key), getattr(model, key))
    with pytest.raises(ValueError, match="from_lti"):
        lpv_to_dict(MultiLpvModel.from_lti(model.A0, model.B0, model.C0, model.D0))
    np.testing.assert_allclose(transform_lpv(model, np.diag([2.0, 0.5])).Cp, model.Cp * [2.0, 0.5], rtol=1e-14)


def test_affine_recurrence_with_columns_and_short_runs():
    rng = np.random.default_rng(4)
    for K in (0, 1, 2, 17, 1000):
        Phi = 0.95 * np.eye(2) + 0.05 * rng.normal(size=(K, 2, 2))
        g = rng.normal(size=(K, 2, 3))
        x0 = rng.normal(size=(2, 3))
        x = np.empty((K + 1, 2, 3))
        x[0] = x0
        for k in range(K):
            x[k + 1] = Phi[k] @ x[k] + g[k]
        np.testing.assert_allclose(affine_recurrence(Phi, g, x0), x, rtol=1e-11, atol=1e-11)
