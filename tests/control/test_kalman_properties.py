"""The Kalman estimator's measurement update matters (issue 33), metamorphically and against formulas typed in here.

- a noisy load measurement is smoothed by the Kalman estimator (tuned to that noise) and passed through as it is by
  the filter estimator;
- a load the design model does not know (a constant offset on the measurement) moves the Kalman estimate, and a
  wrong motion measurement moves its motion states: the update is not skipped;
- the gain is the steady-state Kalman gain of the H, Q, R of the module docstring (typed in here), and ``update``
  is x+ = Phi x + G0 u_prev + G1 u, x = x+ + K (y - loads_svg - H x+), step by step.
The closed-loop plant is the paper-eq14 truth (no identification)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from svgpipe.control.closed_loop import GustSpec
from svgpipe.control.estimation import FilterEstimator
from svgpipe.control.kalman import KalmanEstimator, KalmanNoise
from svgpipe.control.plant import CoupledPlant, rom_inputs
from svgpipe.control.svg import SvgStepper, SvgSubsystem
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
GM, REF = TRUTH.gust_model, TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
EQ16 = resolve_truth("paper-eq16").gust_model  # its filter states feed the loads, its u_g' enters the ROM
DT = 1e-3
SIGMA = 5e-3  # load measurement noise (10 x the default KalmanNoise.loads)


def _run(n_steps, *, noise=None, offset=None, corrupt_h=0.0, seed=0, theta_svg=None):
    """Both estimators on the truth plant in a 1-cos gust; the measurement corrupted by white load noise of std
    ``noise`` and/or a constant ``offset`` (dCL, dCM) from step 150 on, and ``corrupt_h`` m on h from step 150 on.
    Returns (filter estimates, Kalman estimates, true ROM states) (n_steps, n_x)."""
    rng = np.random.default_rng(seed)
    plant = CoupledPlant(GM, SVG, DT)
    gust = GustSpec(1.0, 1, t0=0.02)
    t = np.arange(n_steps) * DT
    ug, ugd = gust.signal(t, REF)
    th = np.zeros(n_steps) if theta_svg is None else theta_svg
    est, m_f = FilterEstimator(GM, DT), SvgStepper(SVG, DT)
    kal, m_k = KalmanEstimator(GM, DT, KalmanNoise(loads=noise or 5e-4)), SvgStepper(SVG, DT)
    plant.reset(ug[0], ugd[0])
    xf, xk, xt = [], [], []
    for n in range(n_steps):
        y = dict(plant.measure())
        if noise:
            y["dCL"] += noise * rng.normal()
            y["dCM"] += noise * rng.normal()
        if offset is not None and n >= 150:
            y["dCL"] += offset[0]
            y["dCM"] += offset[1]
        if n >= 150:
            y["h"] += corrupt_h
        xf.append(est.update(y, ug[n], m_f))
        xk.append(kal.update(y, ug[n], m_k, ugd[n]))
        xt.append(plant.rom.x[0, 0].copy())
        if n + 1 < n_steps:
            plant.step(th[n + 1], ug[n + 1], ugd[n + 1])
            m_f.step(th[n + 1])
            m_k.step(th[n + 1])
    return np.array(xf), np.array(xk), np.array(xt)


def test_a_noisy_load_measurement_is_smoothed_by_kalman_and_not_by_the_filter_estimator():
    xf, xk, xt = _run(400, noise=SIGMA)
    rms_f = np.sqrt(np.mean((xf[:, 4:6] - xt[:, 4:6]) ** 2, axis=0))
    rms_k = np.sqrt(np.mean((xk[:, 4:6] - xt[:, 4:6]) ** 2, axis=0))
    np.testing.assert_allclose(rms_f, SIGMA, rtol=0.15)  # the filter estimator takes the loads as measured
    assert np.all(rms_k < 0.3 * SIGMA)  # measured 0.15 and 0.08 sigma
    # and noise-free both track the truth (so the smoothing is not a lag of the estimate behind the loads), also
    # while the SVG deploys (its loads, from the controller's own SVG model, are taken off the measurement)
    ramp = np.radians(np.clip((np.arange(400) - 100) * 0.3, 0.0, 40.0))
    xf0, xk0, xt0 = _run(400, theta_svg=ramp)
    assert np.abs(xf0[:, 4:6] - xt0[:, 4:6]).max() < 1e-12
    assert np.abs(xk0[:, 4:6] - xt0[:, 4:6]).max() < 1e-6 * np.abs(xt0[:, 4]).max()


def test_a_load_the_model_does_not_know_moves_the_kalman_estimate():
    """Metamorphic: the same run with the measured loads offset by c from step 150 on. The filter estimator's
    load states move by exactly c; the Kalman estimate is pulled towards the measurement (the update is applied),
    by less than c (the model resists)."""
    c = np.array([0.02, -0.01])
    xf0, xk0, _ = _run(400)
    xf1, xk1, _ = _run(400, offset=c)
    np.testing.assert_allclose(xf1[150:, 4:6] - xf0[150:, 4:6], np.broadcast_to(c, (250, 2)), atol=1e-12)
    np.testing.assert_allclose(xk1[:150], xk0[:150], atol=1e-15)  # causal: nothing moves before the offset
    shift = np.mean(xk1[300:, 4:6] - xk0[300:, 4:6], axis=0)
    assert np.all(shift / c > 0.2) and np.all(shift / c < 1.0 + 1e-9)


def test_a_wrong_heave_measurement_moves_the_kalman_motion_state_of_a_free_wing():
    assert GM.mode == "free"
    _, xk0, _ = _run(300)
    _, xk1, _ = _run(300, corrupt_h=1e-3)
    dh = np.mean(xk1[250:, 0] - xk0[250:, 0]) * REF.b  # x[0] = h / b
    assert 0.1e-3 < dh <= 1e-3 * (1 + 1e-9)


def _typed_in_gain(kal: KalmanEstimator, noise: KalmanNoise) -> np.ndarray:
    """The steady-state Kalman gain for y = [h, theta, h', theta', dC_L, dC_M] = H x with x = [h/b, theta, h'/b,
    theta', dC_L, dC_M, lag states], Q = diag(process noise), R = diag(measurement noise), from the Riccati
    equation of the one-step predictor P = Phi (P - P H^T (H P H^T + R)^-1 H P) Phi^T + Q."""
    from scipy.linalg import solve_discrete_are

    n = kal.n
    H = np.zeros((6, n))
    for i, scale in enumerate((REF.b, 1.0, REF.b, 1.0, 1.0, 1.0)):
        H[i, i] = scale
    Q = np.diag([noise.process_other**2] * 4 + [noise.process_loads**2] * 2 + [noise.process_other**2] * (n - 6))
    R = np.diag([noise.h**2, noise.theta**2, noise.h_dot**2, noise.theta_dot**2, noise.loads**2, noise.loads**2])
    Phi = kal.Phi
    P = solve_discrete_are(Phi.T, H.T, Q, R)
    S = H @ P @ H.T + R
    riccati = Phi @ (P - P @ H.T @ np.linalg.solve(S, H @ P)) @ Phi.T + Q
    np.testing.assert_allclose(riccati, P, rtol=1e-6, atol=1e-7 * np.abs(P).max())  # the predictor's fixed point
    return P @ H.T @ np.linalg.inv(S)


@pytest.mark.parametrize("noise", [KalmanNoise(), KalmanNoise(h=3e-4, theta=2e-5, h_dot=5e-3, theta_dot=4e-3,
                                                              loads=2e-3, process_loads=5e-4, process_other=1e-5)])
@pytest.mark.parametrize("gm", [GM, EQ16], ids=["eq14", "eq16"])
def test_the_gain_is_the_steady_state_kalman_gain_of_the_documented_noise(noise, gm):
    """Both truths: the Eq.-14 model's first lag state (index 6) is unobservable (no load term reads it), so its
    process noise cannot show in the gain; the Eq.-16 model's can (a load process noise on it changes K by 7)."""
    kal = KalmanEstimator(gm, DT, noise)
    np.testing.assert_allclose(kal.K, _typed_in_gain(kal, noise), rtol=1e-6, atol=1e-9 * np.abs(kal.K).max())


@pytest.mark.parametrize("truth", [GM, EQ16], ids=["eq14", "eq16"])
@pytest.mark.parametrize("mode", ["free", "clamped"])
def test_update_is_the_predictor_corrector_recursion(mode, truth):
    """From the state ``reset`` leaves (rest, zero gust, zero u_g', SVG flush); the Eq.-16 truth's ROM reads u_g'
    (the Eq.-14 one does not), so the initial input's u_g' shows."""
    gm = truth if mode == "free" else replace(truth, mode="clamped")
    kal = KalmanEstimator(gm, DT)
    svg = SvgStepper(SVG, DT)
    rng = np.random.default_rng(3)
    x, u_prev = np.zeros(kal.n), rom_inputs(REF.u_inf, 0.0, 0.0, np.zeros(2))
    for n in range(30):
        if n:
            svg.step(np.radians(2.0 * n))  # SVG loads that change every step
        y = dict(zip(("h", "theta", "h_dot", "theta_dot", "dCL", "dCM"), rng.normal(scale=1e-2, size=6), strict=True))
        ug, ugd = rng.normal(), rng.normal(scale=10.0)
        got = kal.update(y, ug, svg, ugd)
        loads = svg.loads()
        u = np.zeros_like(u_prev)
        u[0], u[1], u[2:4], u[9] = ug / REF.u_inf, ugd / REF.u_inf, loads, 1.0
        xp = kal.Phi @ x + kal.G0 @ u_prev + kal.G1 @ u
        motion = [y["h"], y["theta"], y["h_dot"], y["theta_dot"]] if mode == "free" else [0.0] * 4
        meas = np.array([*motion, y["dCL"] - loads[0], y["dCM"] - loads[1]])
        hx = np.array([REF.b * xp[0], xp[1], REF.b * xp[2], xp[3], xp[4], xp[5]])
        x = xp + kal.K @ (meas - hx)
        u_prev = u
        np.testing.assert_allclose(got, x, rtol=1e-12, atol=1e-15)
    got[0] = 1e9  # a copy: the estimator's state is not the caller's array
    assert kal.x[0] != 1e9
    kal.reset()
    assert not kal.x.any()


def test_update_without_the_gust_rate_takes_it_as_zero():
    a, b = KalmanEstimator(EQ16, DT), KalmanEstimator(EQ16, DT)
    svg = SvgStepper(SVG, DT)
    y = {"h": 1e-3, "theta": 2e-4, "h_dot": 0.0, "theta_dot": 0.0, "dCL": 0.01, "dCM": -0.002}
    for ug in (0.5, 1.0, 1.5):
        np.testing.assert_array_equal(a.update(y, ug, svg), b.update(y, ug, svg, 0.0))
    assert not np.array_equal(b.update(y, 2.0, svg, 0.0), a.update(y, 2.0, svg, 5.0))  # and u_g' does matter


def test_the_default_noise_levels_and_their_immutability():
    """The levels the MPC's Kalman option is tuned with (SI); a frozen value object."""
    import dataclasses

    nz = KalmanNoise()
    assert dataclasses.astuple(nz) == (1e-4, 1e-5, 1e-3, 1e-3, 5e-4, 1e-3, 1e-6)
    with pytest.raises(dataclasses.FrozenInstanceError):
        nz.loads = 1.0  # type: ignore[misc]
    # the default estimator is the one with these levels
    np.testing.assert_array_equal(KalmanEstimator(GM, DT).K, KalmanEstimator(GM, DT, nz).K)
