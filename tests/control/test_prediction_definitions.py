"""The MPC's prediction model against control/prediction.py's docstrings, typed in here (issue 33; mutmut on
control/prediction.py): what it refuses, with its exact message; the recursion equal to the condensed products; the
free response; the batched product; the motion gain per unit SVG load."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from svgpipe.control.prediction import WingPrediction
from svgpipe.synth.truth import resolve_truth

TRUTH = resolve_truth("paper-eq14")


@pytest.mark.parametrize("mode", ["free", "clamped"])
def test_the_wing_prediction_takes_a_free_or_clamped_model(mode):
    wing = WingPrediction(dataclasses.replace(TRUTH.gust_model, mode=mode), 0.01, 5)
    assert wing.O.shape == (5 * 4, wing.n_x)


def test_a_prescribed_model_is_refused_by_name():
    """A prescribed-motion model has no structure to predict the wing's motion with."""
    with pytest.raises(ValueError, match=r"^the prediction model needs a gust model in mode 'free' or 'clamped'$"):
        WingPrediction(dataclasses.replace(TRUTH.gust_model, mode="prescribed"), 0.01, 5)


def _biased_wing(N: int = 6, h: float = 0.01):
    """The Eq.-14 truth with a bias term "1" added (a constant load), so that g_b is not zero."""
    gm = TRUTH.gust_model
    m = gm.model
    biased = dataclasses.replace(m, terms=(*m.terms, "1"),
                                 coefficients=np.hstack([m.coefficients, [[0.02], [-0.01]]]))
    return WingPrediction(dataclasses.replace(gm, model=biased), h, N)


def test_the_recursion_is_the_condensed_products():
    """``response`` (the recursion) = O 0 + G_g g + G_y y + g_b (the condensed products) for k histories at once;
    k from whichever of g and y is given, 1 when neither."""
    wing = _biased_wing()
    N = wing.N
    assert np.max(np.abs(wing.gb)) > 1e-6  # the bias acts
    rng = np.random.default_rng(11)
    g, y = rng.normal(size=(N + 1, 2, 3)), rng.normal(size=(N + 1, 2, 3))
    condensed_g = np.stack([wing.Gg @ g[:, :, c].ravel() for c in range(3)], axis=1)
    condensed_y = np.stack([wing.Gy @ y[:, :, c].ravel() for c in range(3)], axis=1)
    tol = {"rtol": 1e-9, "atol": 1e-12}
    np.testing.assert_allclose(wing.response(g, y, True), condensed_g + condensed_y + wing.gb[:, None], **tol)
    np.testing.assert_allclose(wing.response(g, None, False), condensed_g, **tol)
    np.testing.assert_allclose(wing.response(None, y, False), condensed_y, **tol)
    only_bias = wing.response(None, None, True)
    assert only_bias.shape == (4 * N, 1)
    np.testing.assert_allclose(only_bias[:, 0], wing.gb, **tol)
    assert np.all(wing.response(None, None, False) == 0.0)


def test_the_free_response_is_the_state_the_gust_and_the_bias():
    """``free(x0, g)`` = O x0 + G_g g + g_b; O x0 the recursion x_(j+1) = Phi x_j from x0 seen through C_z."""
    wing = _biased_wing()
    rng = np.random.default_rng(5)
    x0, g = rng.normal(size=wing.n_x), rng.normal(size=(wing.N + 1, 2))
    x, rows = x0, []
    for _ in range(wing.N):
        x = wing.Phi @ x
        rows.append(wing.Cz @ x)
    np.testing.assert_allclose(wing.O @ x0, np.concatenate(rows), rtol=1e-9, atol=1e-12)
    want = np.concatenate(rows) + wing.response(g[:, :, None], None, True)[:, 0]
    np.testing.assert_allclose(wing.free(x0, g), want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(("r", "m", "c"), [(3, 1, 4), (1, 3, 4), (1, 1, 1), (2, 5, 3), (4, 1, 1)])
def test_the_batched_product_is_matmul(r, m, c):
    from svgpipe.control.prediction import _bmm

    rng = np.random.default_rng(r * 100 + m * 10 + c)
    a, b = rng.normal(size=(6, r, m)), rng.normal(size=(6, m, c))
    np.testing.assert_allclose(_bmm(a, b), a @ b, rtol=1e-13, atol=1e-15)


def test_the_motion_gain_is_the_wing_motion_per_unit_svg_load():
    """motion_gain's docstring: column 2 i + channel = [h, theta] at every grid point j = 0..N (rows 2 j + c) for a
    unit SVG load [dC_L, dC_M] at grid point i alone (inputs linear between grid points); row block 0 zero."""
    from svgpipe.control.prediction import motion_gain

    wing = _biased_wing(N=5)
    N = wing.N
    unit = np.zeros((N + 1, 2, 2 * (N + 1)))
    for i in range(N + 1):
        for ch in range(2):
            unit[i, ch, 2 * i + ch] = 1.0
    z = wing.response(None, unit, False).reshape(N, 4, 2 * (N + 1))[:, 2:4]  # (j - 1, [h, theta], column)
    want = np.concatenate([np.zeros((2, 2 * (N + 1))), z.reshape(2 * N, 2 * (N + 1))])
    np.testing.assert_allclose(motion_gain(wing), want, rtol=1e-9, atol=1e-13)


# --- SvgPrediction ---------------------------------------------------------------------------------------------

def _svg(signals=None, inp=None):
    from svgpipe.control.svg import SvgSubsystem
    from svgpipe.synth.svg_truth import paper_like_svg_truth
    from svgpipe.synth.truth import SVG_SCHEDULING_FILTER

    if signals is None:
        return SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, TRUTH.reference)
    return SvgSubsystem(paper_like_svg_truth(), SVG_SCHEDULING_FILTER, TRUTH.reference, signals=signals, input=inp)


def _rate_svg():
    """p = |theta_SVG'| alone, u = z_K(theta_SVG): one scheduling signal, two distinct names."""
    from svgpipe.control.svg import RATE_SIGNAL

    return _svg((RATE_SIGNAL,), "z_K(theta_svg)")


H, N = 0.01, 12
RNG = np.random.default_rng(21)
THETA = np.clip(np.cumsum(RNG.uniform(-0.1, 0.15, N + 1)), 0.0, 1.5)


@pytest.mark.parametrize("phi0", [0.0, 0.2])
def test_z_k_on_the_grid_is_the_kuessner_filter_run_step_by_step(phi0):
    """p_j = sum_i w_j,i + phi0 theta_j, w_j = e w_(j-1) + c0 theta_(j-1) + c1 theta_j (the docstring's recursion,
    from the filter state now w_0); with the Sears-Sparks function (phi0 = 0) and one that jumps at s = 0."""
    from svgpipe.control.prediction import SvgPrediction
    from svgpipe.control.svg import SvgSubsystem
    from svgpipe.physics.indicial import IndicialFunction

    kuessner = IndicialFunction("k", (0.5, 0.5 - phi0), (0.13, 1.0))
    svg = SvgSubsystem(TRUTH.lpv, kuessner, TRUTH.reference)
    assert svg.kuessner.phi0 == pytest.approx(phi0, abs=1e-15)
    svgp = SvgPrediction(svg, H, N, np.pi / 2)
    e, c0, c1 = svg.filter_step(H)
    w0 = RNG.normal(size=svg.n_w)
    theta = THETA + 0.1  # not zero now: phi0 theta_0 counts
    w, want = w0.copy(), [w0.sum() + phi0 * theta[0]]
    for j in range(1, N + 1):
        w = e * w + c0 * theta[j - 1] + c1 * theta[j]
        want.append(w.sum() + phi0 * theta[j])
    np.testing.assert_allclose(svgp.p_of(w0, theta), want, rtol=1e-12, atol=1e-15)


def test_the_signals_default_to_no_rate_now_and_no_motion():
    """``signals`` / ``nominal``: rate0 = 0 and motion zero when not given (docstrings)."""
    from svgpipe.control.prediction import SvgPrediction
    from svgpipe.control.svg import SvgSubsystem
    from svgpipe.synth.svg_truth import heave_coupled_svg_truth
    from svgpipe.synth.truth import SVG_SCHEDULING_FILTER

    truth = heave_coupled_svg_truth()
    heave = SvgSubsystem(truth.model, SVG_SCHEDULING_FILTER, TRUTH.reference, signals=truth.scheduling,
                         input=truth.input)
    for svg in (_rate_svg(), heave):
        svgp = SvgPrediction(svg, H, N, np.pi / 2, wing=WingPrediction(TRUTH.gust_model, H, N))
        w0, x0 = np.full(svg.n_w, 0.02), np.full(svg.n_x, 0.01)
        zero = np.zeros((N + 1, 2))
        np.testing.assert_array_equal(svgp.signals(w0, THETA), svgp.signals(w0, THETA, 0.0, zero))
        for a, b in zip(svgp.nominal(w0, x0, THETA)[:3], svgp.nominal(w0, x0, THETA, rate0=0.0, motion=zero)[:3],
                        strict=True):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("svg_of", [_svg, _rate_svg])
def test_the_banded_solve_is_the_forward_recursion(svg_of):
    """_solve: x_0 = rhs_0, x_(j+1) = Phi_j x_j + rhs_(j+1), for every column."""
    from svgpipe.control.prediction import SvgPrediction

    svgp = SvgPrediction(svg_of(), H, N, np.pi / 2)
    n = svgp.svg.n_x
    Phi = RNG.normal(scale=0.5, size=(N, n, n))
    rhs = RNG.normal(size=((N + 1) * n, 3))
    x = svgp._solve(Phi, rhs.copy()).reshape(N + 1, n, 3)
    r = rhs.reshape(N + 1, n, 3)
    want = [r[0]]
    for j in range(N):
        want.append(Phi[j] @ want[-1] + r[j + 1])
    np.testing.assert_allclose(x, np.array(want), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("svg_of", [_svg, _rate_svg])
def test_the_nominal_steps_are_the_frozen_maps_at_each_steps_midpoint(svg_of):
    """nominal: x_(j+1) = Phi_j x_j + Gam0_j B_j u_j + Gam1_j B_j u_(j+1), the maps and B at the step's midpoint
    signals -- the mean of its ends, the rate its own step's (theta_(j+1) - theta_j) / h --, y the model's loads."""
    from svgpipe.control.prediction import SvgPrediction
    from svgpipe.control.svg import RATE_SIGNAL

    svg = svg_of()
    svgp = SvgPrediction(svg, H, N, np.pi / 2)
    w0, x0 = RNG.normal(scale=0.05, size=svg.n_w), RNG.normal(scale=0.01, size=svg.n_x)
    S, x, y, (Phi, G0, G1) = svgp.nominal(w0, x0, THETA, rate0=2.0)
    names = list(svg.names)
    mid = np.empty((N, len(names)))
    for i, name in enumerate(names):
        mid[:, i] = S[1:, i] if name == RATE_SIGNAL else 0.5 * (S[:-1, i] + S[1:, i])
    if RATE_SIGNAL in names:
        np.testing.assert_allclose(S[1:, names.index(RATE_SIGNAL)], np.abs(np.diff(THETA)) / H, rtol=1e-12)
        assert S[0, names.index(RATE_SIGNAL)] == 2.0
    p_mid = mid[:, :-1]  # the scheduling signals (the last name is the input's)
    maps = svgp.frozen(p_mid)
    np.testing.assert_allclose(Phi, maps[:, 0], rtol=1e-12, atol=1e-15)
    m = svg.multi
    Bm = m.B0[:, 0][None] + p_mid @ m.Bp[:, :, 0]
    u = S[:, -1]
    want = [x0]
    for j in range(N):
        want.append(Phi[j] @ want[-1] + G0[j] @ (Bm[j] * u[j]) + G1[j] @ (Bm[j] * u[j + 1]))
    np.testing.assert_allclose(x, np.array(want), rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(y, svg.loads(x, S), rtol=1e-12, atol=1e-15)


def test_a_rate_scheduled_models_jacobian_is_the_derivative_of_its_prediction():
    """One scheduling signal (the rate) and another input (z_K): the general linearisation, not the paper's
    one-signal shortcut; against central differences of ``nominal``'s loads."""
    from svgpipe.control.prediction import SvgPrediction

    svgp = SvgPrediction(_rate_svg(), H, N, np.pi / 2)
    steps = 2.0 + 0.3 * np.arange(N)  # deg per step of 10 ms: rates 200-530 deg/s, none zero (differentiable)
    theta = np.radians(np.concatenate([[0.0], np.cumsum(steps)]))
    w0, x0 = np.full(svgp.svg.n_w, 0.02), np.full(svgp.svg.n_x, 0.01)
    y0, J = svgp.linearise(w0, x0, theta, rate0=1.0)
    assert J.shape == (2 * (N + 1), N)  # one column per free angle theta_1 .. theta_N
    eps, fd = 1e-6, np.zeros_like(J)
    for k in range(N):
        up, down = theta.copy(), theta.copy()
        up[k + 1] += eps
        down[k + 1] -= eps
        fd[:, k] = (svgp.nominal(w0, x0, up, rate0=1.0)[2]
                    - svgp.nominal(w0, x0, down, rate0=1.0)[2]).ravel() / (2 * eps)
    assert np.max(np.abs(J - fd)) < 1e-6 * np.max(np.abs(J))


def test_the_paper_forms_shortcut_equals_the_general_linearisation():
    from svgpipe.control.prediction import SvgPrediction

    svgp = SvgPrediction(_svg(), H, N, np.pi / 2)
    assert svgp._fast
    w0, x0 = np.full(svgp.svg.n_w, 0.02), np.full(svgp.svg.n_x, 0.01)
    basis = RNG.normal(size=(N, 4))
    y_fast, J_fast = svgp.linearise(w0, x0, THETA, basis)
    svgp._fast = False
    y_gen, J_gen = svgp.linearise(w0, x0, THETA, basis)
    np.testing.assert_allclose(y_fast, y_gen, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(J_fast, J_gen, rtol=1e-9, atol=1e-12)


def test_the_rate_limit_defaults_to_the_actuators():
    from svgpipe.control.prediction import SvgPrediction
    from svgpipe.models.controller_file import Limits

    assert SvgPrediction(_svg(), H, N, np.pi / 2).rate_max == Limits().rate_max
    assert SvgPrediction(_svg(), H, N, np.pi / 2, rate_max=3.5).rate_max == 3.5


def test_a_motion_scheduled_model_without_the_wing_is_refused_by_name():
    from svgpipe.control.prediction import SvgPrediction
    from svgpipe.control.svg import SvgSubsystem
    from svgpipe.synth.svg_truth import heave_coupled_svg_truth
    from svgpipe.synth.truth import SVG_SCHEDULING_FILTER

    truth = heave_coupled_svg_truth()
    svg = SvgSubsystem(truth.model, SVG_SCHEDULING_FILTER, TRUTH.reference, signals=truth.scheduling,
                       input=truth.input)
    assert svg.names == ("z_K(theta_svg)", "h", "z_K(theta_svg)")
    with pytest.raises(ValueError, match=r"^an LPV model scheduled on z_K\(theta_svg\), h needs the wing's "
                                         r"prediction$"):
        SvgPrediction(svg, H, N, np.pi / 2)


def _heave(motion: str = "h"):
    """The heave-coupled truth: p = (z_K, h); with ``motion = "theta"`` the same matrices scheduled on the pitch."""
    from svgpipe.control.prediction import SvgPrediction
    from svgpipe.control.svg import SvgSubsystem
    from svgpipe.synth.svg_truth import heave_coupled_svg_truth
    from svgpipe.synth.truth import SVG_SCHEDULING_FILTER

    truth = heave_coupled_svg_truth()
    assert truth.scheduling == ("z_K(theta_svg)", "h")
    svg = SvgSubsystem(truth.model, SVG_SCHEDULING_FILTER, TRUTH.reference, signals=("z_K(theta_svg)", motion),
                       input=truth.input)
    wing = WingPrediction(TRUTH.gust_model, H, N)
    x_wing = np.zeros(wing.n_x)
    x_wing[0], x_wing[1] = 0.01, 0.02
    free = wing.free(x_wing, np.zeros((N + 1, 2)))
    return SvgPrediction(svg, H, N, np.pi / 2, wing=wing), free


def test_the_free_motion_is_now_then_the_wings_h_and_theta_rows():
    svgp, free = _heave()
    m = svgp.free_motion(free, (0.003, -0.004))
    np.testing.assert_array_equal(m[0], [0.003, -0.004])
    np.testing.assert_array_equal(m[1:], free.reshape(N, 4)[:, 2:4])


@pytest.mark.parametrize("motion", ["h", "theta"])
def test_the_coupled_and_linearised_loads_default_to_rest_now_and_the_mpcs_one_pass(motion):
    """coupled_loads / linearise: rate0 = 0 and motion0 = (0, 0) when not given; linearise's motion_passes = 1
    (the MPC's setting, docstring)."""
    svgp, free = _heave(motion)
    w0, x0 = np.full(svgp.svg.n_w, 0.02), np.full(svgp.svg.n_x, 0.01)
    rest = {"rate0": 0.0, "motion0": (0.0, 0.0)}
    np.testing.assert_array_equal(svgp.coupled_loads(w0, x0, THETA, free),
                                  svgp.coupled_loads(w0, x0, THETA, free, **rest))
    for a, b in zip(svgp.linearise(w0, x0, THETA, free=free),
                    svgp.linearise(w0, x0, THETA, free=free, motion_passes=1, **rest), strict=True):
        np.testing.assert_array_equal(a, b)
    two = svgp.linearise(w0, x0, THETA, free=free, motion_passes=2, **rest)[1]
    assert not np.array_equal(two, svgp.linearise(w0, x0, THETA, free=free)[1])  # the passes count
    from svgpipe.control.prediction import SvgPrediction

    rate_svgp = SvgPrediction(_rate_svg(), H, N, np.pi / 2)
    wr, xr = w0[:rate_svgp.svg.n_w], x0[:rate_svgp.svg.n_x]
    np.testing.assert_array_equal(rate_svgp.coupled_loads(wr, xr, THETA, free),
                                  rate_svgp.coupled_loads(wr, xr, THETA, free, rate0=0.0))
    for a, b in zip(rate_svgp.linearise(w0[:rate_svgp.svg.n_w], x0[:rate_svgp.svg.n_x], THETA),
                    rate_svgp.linearise(w0[:rate_svgp.svg.n_w], x0[:rate_svgp.svg.n_x], THETA, rate0=0.0),
                    strict=True):
        np.testing.assert_array_equal(a, b)


def test_the_coupling_fixed_point_stops_when_the_loads_settle(monkeypatch):
    """coupled_loads: passes until y changes by at most tol -- a few here, far fewer than the 50 allowed -- and
    the loads it returns are the fixed point y = Y(theta, m_free + G_m y)."""
    svgp, free = _heave()
    w0, x0 = np.full(svgp.svg.n_w, 0.02), np.full(svgp.svg.n_x, 0.01)
    calls = []
    nominal = svgp.nominal
    monkeypatch.setattr(svgp, "nominal", lambda *a, **k: calls.append(1) or nominal(*a, **k))
    y = svgp.coupled_loads(w0, x0, THETA, free)
    assert 2 <= len(calls) <= 20
    motion = svgp.free_motion(free, (0.0, 0.0)) + (svgp.Gm @ y.ravel()).reshape(-1, 2)
    np.testing.assert_allclose(nominal(w0, x0, THETA, motion=motion)[2], y, rtol=0, atol=1e-12)


def test_a_motion_scheduled_linearisation_without_the_free_response_is_refused_by_name():
    svgp, _ = _heave()
    with pytest.raises(ValueError, match=r"^a model scheduled on the wing's motion needs the wing's free response$"):
        svgp.linearise(np.zeros(svgp.svg.n_w), np.zeros(svgp.svg.n_x), THETA)
