"""control/svg.py against its docstrings (issue 33): the definitions typed in independently of the module.

The angle signals and their derivatives; the subsystem's refusals (exact messages), identity semantics and
y = C(p) x + D(p) u on any [p, u] (batched); z_K = sum(w) + phi0 theta with a phi0 that is not zero; the signal
ranges under the SVG limits; the first-order-hold maps against their integrals (quadrature); the table of
:class:`FrozenSteps` against linear interpolation between its nodes, clipped outside; which step maps
:func:`step_maps` chooses and their 5 % margins; the stepper from rest, its Kuessner states against the batch
filter, its rate, and its midpoint-frozen steps against the Magnus steps (second order in dt).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from lpv_kinds import KINDS, model
from scipy.integrate import quad_vec
from scipy.linalg import expm

from svgpipe.control.svg import (
    ANGLE_SIGNALS,
    RATE_SIGNAL,
    DirectSteps,
    FrozenSteps,
    SvgStepper,
    SvgSubsystem,
    _foh_maps,
    angle_function,
    step_maps,
)
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES, kuessner_filter
from svgpipe.physics.lpv import LpvModel
from svgpipe.physics.reference import Reference
from svgpipe.physics.svg_coupling import MOTION_SIGNALS, PAPER_SIGNAL, SCHEDULING_SIGNALS

REF = Reference()
H = 0.01


def sub(kind: str, kuessner=KUESSNER_SEARS_SPARKS) -> SvgSubsystem:
    m, signals, inp = model(kind)
    return SvgSubsystem(m, kuessner, REF, signals, inp)


def foh_by_quadrature(A: np.ndarray, h: float) -> np.ndarray:
    """[Phi, Gam0, Gam1] of x' = A x + v, v linear from v0 to v1 over h: x1 = Phi x0 + Gam0 v0 + Gam1 v1,
    from x1 = e^(A h) x0 + int_0^h e^(A (h - tau)) (v0 (1 - tau/h) + v1 tau/h) dtau."""
    G1 = quad_vec(lambda tau: expm(A * (h - tau)) * tau / h, 0.0, h, epsabs=1e-14, epsrel=1e-12)[0]
    F = quad_vec(lambda tau: expm(A * (h - tau)), 0.0, h, epsabs=1e-14, epsrel=1e-12)[0]
    return np.stack([expm(A * h), F - G1, G1])


def steep_model() -> LpvModel:
    """One signal, 2 states, A strongly curved in p over [0.2, 1.4] (so linear interpolation between 5 nodes
    differs visibly from the maps)."""
    A0 = np.array([[-5.0, 40.0], [-40.0, -5.0]])
    A1 = np.array([[-30.0, 60.0], [-60.0, -30.0]])
    B = np.array([[1.0], [0.5]])
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    return LpvModel(A0, A1, B, 0.3 * B, C, 0.1 * C, np.zeros((2, 1)), np.zeros((2, 1)))


# --- the angle signals -------------------------------------------------------------------------------------


def test_the_angle_signals_values_and_derivatives():
    assert ANGLE_SIGNALS == ("theta_svg", "theta_svg^2", "sin(theta_svg)")
    assert RATE_SIGNAL == "|theta_svg'|" and RATE_SIGNAL in SCHEDULING_SIGNALS
    theta = np.linspace(0.1, 1.5, 8)
    typed = {"theta_svg": theta, "theta_svg^2": theta**2, "sin(theta_svg)": np.sin(theta)}
    eps = 1e-6
    for name in ANGLE_SIGNALS:
        assert name in SCHEDULING_SIGNALS
        value, deriv = angle_function(name, theta)
        np.testing.assert_allclose(value, typed[name], rtol=1e-15, atol=0)
        fd = (angle_function(name, theta + eps)[0] - angle_function(name, theta - eps)[0]) / (2 * eps)
        np.testing.assert_allclose(deriv, fd, rtol=1e-7, atol=1e-9)
    for name in ("h", RATE_SIGNAL, PAPER_SIGNAL):
        with pytest.raises(ValueError, match=f"^{re.escape(repr(name))} is not a function of the SVG angle alone$"):
            angle_function(name, theta)


# --- the subsystem -----------------------------------------------------------------------------------------


def test_the_subsystem_is_frozen_and_compared_by_identity():
    a, b = sub("angle3"), sub("angle3")
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.input = "theta_svg^2"  # type: ignore[misc]
    assert a == a and a != b and hash(a) != hash(b)
    assert len({a, b, a}) == 2


def test_the_subsystem_is_made_from_its_five_fields_and_shows_only_them():
    svg = sub("angle3")
    five = ["lpv", "kuessner", "ref", "signals", "input"]
    assert [f.name for f in dataclasses.fields(svg) if f.init] == five
    assert [f.name for f in dataclasses.fields(svg) if f.repr] == five
    text = repr(svg)
    assert text.startswith("SvgSubsystem(lpv=")
    assert not [n for n in ("multi", "_CD", "_C0T", "_C1T", "_D0", "_D1") if f"{n}=" in text]


def test_the_subsystems_refusals_say_what_is_wrong():
    A0, _, B0, C0, _, D0 = (np.eye(2) * -3.0, None, np.ones((2, 1)), np.ones((2, 2)), None, np.zeros((2, 1)))
    two_inputs = LpvModel.from_lti(A0, np.ones((2, 2)), C0, np.zeros((2, 2)))
    three_outputs = LpvModel.from_lti(A0, B0, np.ones((3, 2)), np.zeros((3, 1)))
    for lpv, (n_u, n_y) in ((two_inputs, (2, 2)), (three_outputs, (1, 3))):
        msg = f"the SVG LPV model must have 1 input and 2 outputs, got {n_u} and {n_y}"
        with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
            SvgSubsystem(lpv, KUESSNER_SEARS_SPARKS, REF, ("theta_svg",), "theta_svg")
    good = LpvModel.from_lti(A0, B0, C0, D0)
    known = ", ".join(SCHEDULING_SIGNALS)
    for signals, inp in ((("alpha",), "theta_svg"), (("theta_svg",), "beta")):
        bad = signals[0] if signals[0] not in SCHEDULING_SIGNALS else inp
        msg = f"unknown scheduling signal {bad!r}; known: {known}"
        with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
            SvgSubsystem(good, KUESSNER_SEARS_SPARKS, REF, signals, inp)
    with pytest.raises(ValueError, match="^2 scheduling signals named for a model with 1$"):
        SvgSubsystem(good, KUESSNER_SEARS_SPARKS, REF, ("theta_svg", "h"), "theta_svg")


def test_signals_given_as_a_list_are_kept_as_a_tuple():
    m, _, _ = model("paper")
    svg = SvgSubsystem(m, KUESSNER_SEARS_SPARKS, REF, [PAPER_SIGNAL], PAPER_SIGNAL)  # type: ignore[arg-type]
    assert svg.signals == (PAPER_SIGNAL,) and svg.paper and svg.names == (PAPER_SIGNAL, PAPER_SIGNAL)


def test_z_k_is_the_filter_states_sum_plus_phi0_theta():
    assert WAGNER_JONES.phi0 == 0.5  # a function whose jump at s = 0 is not zero (the Kuessner one's is)
    svg = sub("paper", kuessner=WAGNER_JONES)
    w = np.random.default_rng(1).normal(size=(4, WAGNER_JONES.n_states))
    theta = np.array([0.0, 0.3, 1.0, 1.5])
    np.testing.assert_allclose(svg.p_of(w, theta), w.sum(axis=1) + 0.5 * theta, rtol=1e-15, atol=0)


@pytest.mark.parametrize("kind", KINDS)
def test_loads_are_c_of_p_times_x_plus_d_of_p_times_u(kind):
    """y = (C0 + sum_i p_i C_i) x + (D0 + sum_i p_i D_i) u, for a batch of states and any [p, u] (p != u)."""
    svg = sub(kind)
    m = svg.multi
    rng = np.random.default_rng(2)
    x = rng.normal(size=(5, m.n_x))
    s = rng.normal(size=(5, m.n_p + 1))
    typed = np.array([(m.C0 + np.einsum("i,iab->ab", si[:-1], m.Cp)) @ xi
                      + (m.D0 + np.einsum("i,iab->ab", si[:-1], m.Dp))[:, 0] * si[-1]
                      for xi, si in zip(x, s, strict=True)])
    np.testing.assert_allclose(svg.loads(x, s), typed, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(svg.loads(x[2], s[2]), typed[2], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("kind", KINDS)
def test_each_signal_and_the_schedule(kind):
    svg = sub(kind)
    rng = np.random.default_rng(3)
    theta, z_k, rate, h, pitch = rng.uniform(0.1, 1.5, size=(5, 6))
    typed = {PAPER_SIGNAL: z_k, RATE_SIGNAL: rate, "h": h, "theta": pitch, "theta_svg": theta,
             "theta_svg^2": theta**2, "sin(theta_svg)": np.sin(theta)}
    for name in SCHEDULING_SIGNALS:
        np.testing.assert_allclose(svg.signal(name, theta, z_k, rate, h, pitch), typed[name], rtol=1e-15)
    np.testing.assert_allclose(svg.schedule(theta, z_k, rate, h, pitch),
                               np.stack([typed[n] for n in svg.names], axis=-1), rtol=1e-15)


def test_the_signal_ranges_under_the_svg_limits():
    svg = sub("paper")
    for theta_max, sin_hi in ((1.2, np.sin(1.2)), (2.0, 1.0)):
        expected = {PAPER_SIGNAL: theta_max, "theta_svg": theta_max, "theta_svg^2": theta_max**2,
                    "sin(theta_svg)": sin_hi, RATE_SIGNAL: 9.0}
        for name, hi in expected.items():
            lo_hi = svg.signal_range(name, theta_max, 9.0)
            assert lo_hi is not None and lo_hi[0] == 0.0 and lo_hi[1] == pytest.approx(hi, rel=1e-15), name
    assert set(MOTION_SIGNALS) == {"h", "theta"}
    assert all(svg.signal_range(n, 1.2, 9.0) is None for n in MOTION_SIGNALS)


def test_batch_loads_do_not_depend_on_the_time_origin():
    t = np.arange(400) * 1e-3
    theta = 0.6 * (1 - np.cos(np.pi * np.clip(t / 0.2, 0, 1)))
    for kind in ("paper", "rate2", "mixed"):
        svg = sub(kind)
        np.testing.assert_allclose(svg.batch_loads(t + 3.0, theta), svg.batch_loads(t, theta),
                                   rtol=0, atol=1e-12 * np.max(np.abs(svg.batch_loads(t, theta))))


# --- step maps -----------------------------------------------------------------------------------------------


def test_foh_maps_are_the_integrals_of_the_first_order_hold():
    m = steep_model()
    A = np.stack([m.A0 + p * m.A1 for p in (0.2, 0.9)])
    maps = _foh_maps(A, H)
    for k in range(2):
        np.testing.assert_allclose(maps[k], foh_by_quadrature(A[k], H), rtol=1e-9, atol=1e-13)
    P = np.array([[0.2], [0.9]])
    np.testing.assert_allclose(DirectSteps(m, H)(P), maps, rtol=1e-13, atol=1e-16)


def test_the_table_interpolates_linearly_between_its_nodes_and_clips_outside():
    m = steep_model()
    fs = FrozenSteps(m, H, 0.2, 1.4, n=5)
    np.testing.assert_array_equal(fs.p, np.linspace(0.2, 1.4, 5))
    nodes = _foh_maps(m.A0[None] + fs.p[:, None, None] * m.A1[None], H)
    np.testing.assert_allclose(fs(fs.p), nodes, rtol=1e-12, atol=1e-15)
    dp = 0.3
    a = np.array([0.1, 0.5, 0.9, 0.25])
    i = np.array([0, 1, 3, 2])
    P = fs.p[i] + a * dp
    typed = (1 - a)[:, None, None, None] * nodes[i] + a[:, None, None, None] * nodes[i + 1]
    np.testing.assert_allclose(fs(P), typed, rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(fs(P) - DirectSteps(m, H)(P))) > 1e-4  # the interpolation is visible here
    slope = (nodes[i + 1] - nodes[i]) / dp
    np.testing.assert_allclose(fs.derivative(P)[:, 0], slope, rtol=1e-9, atol=1e-12)
    outside = np.array([-1.0, 0.1, 1.5, 9.0])
    np.testing.assert_allclose(fs(outside), nodes[[0, 0, 4, 4]], rtol=1e-12, atol=1e-15)
    assert not np.any(fs.derivative(outside)) and not np.any(fs.derivative_rows(outside))
    np.testing.assert_allclose(fs(np.array([1.4])), nodes[[4]], rtol=1e-12, atol=1e-15)  # the top node itself


def test_the_table_answers_the_same_array_twice_and_a_new_one_afresh():
    m = steep_model()
    fs = FrozenSteps(m, H, 0.2, 1.4, n=5)
    P = np.array([0.35, 1.0])
    first = fs(P)
    d_same = fs.derivative(P)  # the same object: the cached position
    np.testing.assert_array_equal(d_same, FrozenSteps(m, H, 0.2, 1.4, n=5).derivative(P.copy()))
    np.testing.assert_array_equal(fs.derivative_rows(P).reshape(2, 2, 3, 2).transpose(0, 2, 1, 3),
                                  d_same[:, 0])
    Q = np.array([0.5, 1.3])
    assert not np.allclose(fs(Q), first)
    np.testing.assert_array_equal(fs(Q), FrozenSteps(m, H, 0.2, 1.4, n=5)(Q))


def test_the_table_has_257_nodes_by_default_and_one_signal_only():
    m = steep_model()
    assert len(FrozenSteps(m, H, 0.0, 1.0).p) == 257
    two, _, _ = model("rate2")
    with pytest.raises(ValueError, match="^a table over p needs one scheduling signal, the model has 2$"):
        FrozenSteps(two, H, 0.0, 1.0)


def test_step_maps_table_one_bounded_signal_with_5_percent_margins():
    fs = step_maps(sub("paper"), H, 1.2, 9.0)
    assert isinstance(fs, FrozenSteps)
    assert (fs.p[0], fs.p[-1]) == pytest.approx((-0.06, 1.26), rel=1e-14)
    rate = step_maps(SvgSubsystem(sub("paper").lpv, KUESSNER_SEARS_SPARKS, REF, (RATE_SIGNAL,), PAPER_SIGNAL),
                     H, 1.2, 9.0)
    assert isinstance(rate, FrozenSteps) and (rate.p[0], rate.p[-1]) == pytest.approx((-0.45, 9.45), rel=1e-14)
    heave = SvgSubsystem(sub("paper").lpv, KUESSNER_SEARS_SPARKS, REF, ("h",), PAPER_SIGNAL)
    assert isinstance(step_maps(heave, H, 1.2, 9.0), DirectSteps)
    assert isinstance(step_maps(sub("rate2"), H, 1.2, 9.0), DirectSteps)


# --- the stepper ------------------------------------------------------------------------------------------


def angle_history(n: int, dt: float) -> np.ndarray:
    t = np.arange(n) * dt
    return 0.9 * (1 - np.cos(np.pi * np.clip(t / 0.15, 0, 1))) / 2 + 0.2 * np.sin(17.0 * t) * (t > 0.15)


@pytest.mark.parametrize("kind", ["paper", "angle3", "rate2", "mixed"])
def test_the_stepper_from_rest_its_filter_and_its_rate(kind):
    svg = sub(kind)
    dt = 1e-3
    st = SvgStepper(svg, dt)
    assert (st.theta, st.rate, st.motion, st.p) == (0.0, 0.0, (0.0, 0.0), 0.0)
    assert st.w.shape == (svg.n_w,) and st.x.shape == (svg.n_x,) and not st.w.any() and not st.x.any()
    np.testing.assert_array_equal(st.s, svg.schedule(0.0, 0.0, 0.0, 0.0, 0.0))
    theta = angle_history(300, dt)
    z_k = kuessner_filter(np.arange(300) * dt, theta, REF, fn=svg.kuessner)[0]
    motion = (0.01, -0.02)
    for k in range(1, 300):
        st.step(theta[k], motion if kind == "mixed" else (0.0, 0.0))
        assert st.rate == pytest.approx(abs(theta[k] - theta[k - 1]) / dt, rel=1e-12)
        assert svg.p_of(st.w, theta[k]) == pytest.approx(z_k[k], rel=1e-9, abs=1e-13)
    assert st.theta == theta[-1] and type(st.theta) is float
    assert st.motion == (motion if kind == "mixed" else (0.0, 0.0)) and all(type(v) is float for v in st.motion)
    st.reset()
    assert (st.theta, st.rate, st.motion) == (0.0, 0.0, (0.0, 0.0)) and not st.w.any() and not st.x.any()


@pytest.mark.parametrize("kind", ["heave", "mixed"])
def test_the_stepper_starts_with_every_signal_at_rest_its_motion_defaults_to_rest_and_p_is_the_first_signal(kind):
    svg = sub(kind)
    dt, n = 1e-3, 120
    theta = angle_history(n, dt)
    z_k = kuessner_filter(np.arange(n) * dt, theta, REF, fn=svg.kuessner)[0]
    a, b = SvgStepper(svg, dt), SvgStepper(svg, dt)
    np.testing.assert_array_equal(a.s, np.zeros(svg.multi.n_p + 1))
    for k in range(1, n):
        a.step(theta[k])
        b.step(theta[k], (0.0, 0.0))
        np.testing.assert_array_equal(a.s, b.s)
        np.testing.assert_array_equal(a.x, b.x)
        rate = abs(theta[k] - theta[k - 1]) / dt
        first = float(svg.signal(svg.signals[0], theta[k], z_k[k], rate, 0.0, 0.0))
        assert a.p == pytest.approx(first, rel=1e-9, abs=1e-13)
    assert a.motion == (0.0, 0.0) and a.p != 0.0


@pytest.mark.parametrize("kind", ["paper", "angle3", "rate2", "mixed"])
def test_the_frozen_steps_are_second_order_against_the_magnus_steps(kind):
    """The MPC's midpoint-frozen steps (A, B at the step's midpoint, u linear) approach the fourth-order Magnus
    steps as dt^2: halving dt divides their distance by about 4 (the rate-scheduled model's schedule has kinks
    where the angle turns: there only the distance is bounded)."""
    svg = sub(kind)
    errors = []
    for dt in (2e-3, 1e-3):
        n = int(round(0.3 / dt)) + 1
        theta = angle_history(n, dt)
        exact, frozen = SvgStepper(svg, dt), SvgStepper(svg, dt, frozen=step_maps(svg, dt, np.pi / 2, 50.0))
        y_e, y_f = [], []
        for k in range(1, n):
            for st in (exact, frozen):
                st.step(theta[k], (0.01, -0.02))
            y_e.append(exact.loads())
            y_f.append(frozen.loads())
        errors.append(np.max(np.abs(np.array(y_f) - np.array(y_e))) / np.max(np.abs(y_e)))
    assert errors[0] < 1e-3, errors
    assert kind == "rate2" or 3.0 < errors[0] / errors[1] < 5.0, errors
