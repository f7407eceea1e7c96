"""The LQR baseline against control/lqr.py's module docstring, typed in here (issue 33; mutmut on
control/lqr.py): the design model's blocks (the gust a first-order Markov process, theta_(k+1) = v, the exact
Kuessner filter, the LPV model frozen at the scheduling value of theta_lin -- at rest: no rate, no motion --
discretised with the first-order hold, an angle input through its slope at theta_lin), the outputs (loads plus the
SVG's secant loads, h in m, theta), the cost typed in, the leaky fallback, the default theta_lin = theta_max / 3,
the state the gain acts on (u_g / u_inf), the counters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from svgpipe.control.lqr import GUST_TIME_SCALE, LEAK, MARGINAL, LqrController, linear_design_model
from svgpipe.control.svg import RATE_SIGNAL, SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings, Limits, Weights
from svgpipe.physics.discretize import foh
from svgpipe.synth.svg_truth import heave_coupled_svg_truth, paper_like_svg_truth
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
GM, REF = TRUTH.gust_model, TRUTH.reference
DT = 5e-3
THETA_LIN = 0.4


def _svgs():
    from svgpipe.physics.indicial import IndicialFunction

    heave = heave_coupled_svg_truth()
    jump = IndicialFunction("kuessner with phi0 = 0.2", (0.5, 0.3), (0.13, 1.0))
    return {
        "jump": SvgSubsystem(TRUTH.lpv, jump, REF),
        "pitch": SvgSubsystem(heave.model, SVG_SCHEDULING_FILTER, REF, signals=("z_K(theta_svg)", "theta"),
                              input=heave.input),
        "paper": SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF),
        "rate": SvgSubsystem(paper_like_svg_truth(), SVG_SCHEDULING_FILTER, REF, signals=(RATE_SIGNAL,),
                             input="z_K(theta_svg)"),
        "heave": SvgSubsystem(heave.model, SVG_SCHEDULING_FILTER, REF, signals=heave.scheduling, input=heave.input),
        "sine": SvgSubsystem(paper_like_svg_truth(), SVG_SCHEDULING_FILTER, REF, signals=("theta_svg",),
                             input="sin(theta_svg)"),
    }


def _p_lin(kind: str) -> np.ndarray:
    """The scheduling value at rest at theta_lin, typed in: z_K = theta (the filter passes a steady angle), the
    angle itself, no rate, the wing at rest."""
    return {"paper": [THETA_LIN], "jump": [THETA_LIN], "rate": [0.0], "heave": [THETA_LIN, 0.0],
            "pitch": [THETA_LIN, 0.0], "sine": [THETA_LIN]}[kind]


@pytest.mark.parametrize("kind", ["paper", "jump", "rate", "heave", "pitch", "sine"])
def test_the_design_models_blocks(kind):
    svg = _svgs()[kind]
    A, B, Cz, blocks = linear_design_model(GM, svg, DT, THETA_LIN, 1.7)
    g, w, xs, th = (blocks[k] for k in ("g", "w", "xs", "theta"))
    n = A.shape[0]
    assert th.stop == n and B.shape == (n, 1) and Cz.shape == (4, n)
    # the gust: u_g,(k+1) = exp(-dt / tau_g) u_g,k, nothing else
    want = np.zeros(n)
    want[g.start] = math.exp(-DT / 1.7)
    np.testing.assert_allclose(A[g.start], want, rtol=1e-14, atol=0)
    assert B[g.start, 0] == 0.0
    # the decision is the next angle
    np.testing.assert_array_equal(A[th.start], np.zeros(n))
    assert B[th.start, 0] == 1.0
    # the Kuessner filter of the angle
    e, c0, c1 = svg.filter_step(DT)
    np.testing.assert_allclose(A[w, w], np.diag(e), rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(A[w, th.start], c0, rtol=1e-14)
    np.testing.assert_allclose(B[w, 0], c1, rtol=1e-14)
    # the LPV model frozen at p*, first-order hold
    m = svg.multi
    p = np.asarray(_p_lin(kind))
    Ac = m.A0 + np.einsum("i,iab->ab", p, m.Ap)
    Bc = m.B0[:, 0] + m.Bp[:, :, 0].T @ p
    Phi, G0, G1 = foh(Ac, Bc[:, None], DT)
    np.testing.assert_allclose(A[xs, xs], Phi, rtol=1e-10, atol=1e-13)
    if kind == "sine":  # u = sin(theta) through its slope cos(theta_lin) at theta_lin, from the origin
        slope = math.cos(THETA_LIN)
        np.testing.assert_allclose(A[xs, th.start], G0[:, 0] * slope, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(B[xs, 0], G1[:, 0] * slope, rtol=1e-10, atol=1e-14)
    else:  # u = z_K = sum(w) + phi0 theta, at both ends of the step
        phi0 = svg.kuessner.phi0
        np.testing.assert_allclose(B[xs, 0], G1[:, 0] * (np.sum(c1) + phi0), rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(A[xs, th.start], G0[:, 0] * phi0 + G1[:, 0] * np.sum(c0), rtol=1e-10,
                                   atol=1e-14)
    # outputs: the wing's loads plus the SVG's secant loads C(p*) x_svg + D(p*) u; h = b (h / b); theta
    Cl = m.C0 + np.einsum("i,iab->ab", p, m.Cp)
    Dl = m.D0[:, 0] + m.Dp[:, :, 0].T @ p
    np.testing.assert_allclose(Cz[:2, xs], Cl, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Cz[0, :4], [0, 0, 0, 0], atol=0)
    assert Cz[0, 4] == 1.0 and Cz[1, 5] == 1.0 and Cz[2, 0] == REF.b and Cz[3, 1] == 1.0
    u_theta = math.cos(THETA_LIN) if kind == "sine" else svg.kuessner.phi0
    np.testing.assert_allclose(Cz[:2, th.start], Dl * u_theta, rtol=1e-12, atol=1e-15)
    if kind != "sine":
        np.testing.assert_allclose(Cz[:2, w], np.outer(Dl, np.ones(svg.n_w)), rtol=1e-12, atol=1e-15)


def _controller(kind: str = "paper", **kw) -> LqrController:
    return LqrController(GM, _svgs()[kind], ControllerSettings(dt=DT, weights=Weights(svg=0.01, svg_rate=1e-4),
                                                               **kw))


@pytest.mark.parametrize("kind", ["paper", "jump"])
def test_the_gain_is_the_lqr_of_the_documented_cost(kind):
    """dt [z' W z + w_svg (theta_k^2 + v^2) + w_svg_rate ((v - theta_k) / dt)^2], typed in as one quadratic form
    in (s, v), then python-control's dlqr."""
    import control

    ctrl = _controller(kind)
    w = ctrl.settings.weights
    assert GUST_TIME_SCALE == 2.0
    A, B, Cz, blocks = linear_design_model(GM, _svgs()[kind], DT, ctrl.theta_max / 3, 2.0)
    n = A.shape[0]
    it = blocks["theta"].start
    Z = np.zeros((4, n + 1))
    Z[:, :n] = Cz
    e_th, e_v = np.eye(n + 1)[it], np.eye(n + 1)[n]
    M = DT * (Z.T @ np.diag([w.dCL, w.dCM, w.h, w.theta]) @ Z + w.svg * (np.outer(e_th, e_th) + np.outer(e_v, e_v))
              + w.svg_rate * np.outer(e_v - e_th, e_v - e_th) / DT**2)
    assert np.max(np.abs(np.linalg.eigvals(A))) >= 1.0 - MARGINAL  # this gust model: a mode on the unit circle
    K, _, _ = control.dlqr(A * (1 - LEAK), B, M[:n, :n], M[n:, n:], M[:n, n:])  # so the leaky design
    np.testing.assert_allclose(ctrl.K, np.asarray(K)[0], rtol=1e-9, atol=1e-12)


def test_theta_lin_defaults_to_a_third_of_the_largest_angle():
    limits = Limits(theta_max_deg=60.0)
    np.testing.assert_array_equal(_controller(limits=limits).K, LqrController(
        GM, _svgs()["paper"], _controller(limits=limits).settings, theta_lin=math.radians(60.0) / 3).K)


def _small(rho: float) -> tuple[np.ndarray, ...]:
    A = np.array([[rho, 0.1], [0.0, 0.5]])
    return A, np.array([[0.0], [1.0]]), np.eye(2), np.array([[1.0]]), np.zeros((2, 1))


def test_a_design_on_the_unit_circle_is_leaky_and_a_failed_one_too(monkeypatch):
    """design_gain: a mode within MARGINAL of the unit circle -> the model A (1 - LEAK), always (not whatever
    round-off makes of an ill-posed Riccati equation); a stable model -> A itself, unless its Riccati solution
    fails."""
    import control

    from svgpipe.control.lqr import design_gain

    calls = []
    real = control.dlqr
    monkeypatch.setattr(control, "dlqr", lambda A, *a: calls.append(A.copy()) or real(A, *a))
    for rho in (1.0, 1.0 - 0.5 * MARGINAL):
        calls.clear()
        A, *rest = _small(rho)
        K = design_gain(A, *rest)
        assert len(calls) == 1 and np.array_equal(calls[0], A * (1 - LEAK))
        np.testing.assert_array_equal(K, np.asarray(real(A * (1 - LEAK), *rest)[0])[0])
    calls.clear()
    A, *rest = _small(0.9)
    np.testing.assert_array_equal(design_gain(A, *rest), np.asarray(real(A, *rest)[0])[0])
    assert len(calls) == 1 and np.array_equal(calls[0], A)

    def failing_once(A, *a):
        calls.append(A.copy())
        if len(calls) == 1:
            raise np.linalg.LinAlgError("ill-conditioned")
        return real(A, *a)

    calls.clear()
    monkeypatch.setattr(control, "dlqr", failing_once)
    K = design_gain(A, *rest)
    assert len(calls) == 2 and np.array_equal(calls[1], A * (1 - LEAK)) and np.all(np.isfinite(K))
    assert (LEAK, MARGINAL) == (1e-4, 1e-9)


def test_the_gain_acts_on_the_gust_over_u_inf_and_the_counters():
    """s = [x, u_g / u_inf, w, x_svg, theta]: a gain that reads the gust alone commands u_g / u_inf (limits wide
    open); one 'iteration' of zero per step; the timers."""
    import time

    ctrl = _controller(limits=Limits(theta_max_deg=90.0, rate_max_deg_per_s=1e7))
    assert ctrl.kind == LqrController.kind == "lqr" and ctrl.preview_steps == 1
    K = np.zeros_like(ctrl.K)
    K[ctrl.blocks["g"].start] = -1.0
    ctrl.K = K
    y = {"h": 0.0, "theta": 0.0, "h_dot": 0.0, "theta_dot": 0.0, "dCL": 0.0, "dCM": 0.0}
    t0 = time.perf_counter()
    cmds = [ctrl.step(y, [0.2 * REF.u_inf, 99.0]) for _ in range(3)]
    wall = time.perf_counter() - t0
    assert cmds == [pytest.approx(0.2, rel=1e-12)] * 3
    assert ctrl.stats.iterations == [0, 0, 0]
    assert all(0.0 <= t <= wall for t in ctrl.stats.step_times)
    assert all(0.0 <= t <= wall + 1e-3 for t in ctrl.stats.cpu_times)
