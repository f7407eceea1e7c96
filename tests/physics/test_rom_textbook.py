"""The coupled ROM (svgpipe.physics.rom.coupled_rom) against an INDEPENDENT textbook implementation.

The reference (tests/support/textbook_rom.py) writes Eq. 1, the Wagner/Kuessner lag states and the SINDYc
right-hand side out by hand from docs/PHYSICS.md and integrates them with solve_ivp (DOP853, rtol 1e-12).

Tolerances, from the numerics (not from what the code measured):

* input option (b), the inputs linear between samples as coupled_rom assumes: coupled_rom's linear part is an
  exact first-order-hold discretization, so for a linear model with a linear (or no) structure both sides
  solve the same ODE exactly and differ only by the reference's integration error, rtol 1e-12 per step
  accumulated over <= 5e3 steps: LINEAR_TOL = 1e-8 of the peak. With the nonlinear structure the remainder
  (cos theta, sin theta theta'^2, gravity: relative size theta^2/2 <= 5e-5 for |theta| <= 1e-2 rad) goes
  through coupled_rom's trapezoidal predictor-corrector, local error ~ (omega_theta dt)^2 / 12 = 1.5e-3
  (dt = 1 ms) of it, i.e. <= 1e-7 of the peak: NONLINEAR_TOL = 1e-6 (docs/PHYSICS.md, issue 19);
* input option (a), the gust evaluated analytically at every stage, differs from option (b) by the linear
  interpolation error of the inputs, O(dt^2): that is issue 20 (not asserted against coupled_rom here); the
  reference's option (a) is checked against closed forms and against itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import textbook_rom as tb  # tests/support (on sys.path via tests/conftest.py)

from svgpipe.physics.indicial import KUESSNER_3TERM
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.physics.structure import PAPER_STRUCTURE

REF = Reference()
SECTION = tb.paper_section()
EQ14 = tb.TermModel.from_dict(tb.PAPER_EQ14)
EQ16 = tb.TermModel.from_dict(tb.PAPER_EQ16)
LINEAR_TOL = 1e-8
NONLINEAR_TOL = 1e-6
# Table 3 of the paper: coupled eigenvalues of Eq. 3 (1/s)
TABLE3 = np.array([-0.619 - 31.3j, -0.619 + 31.3j, -2.95 - 134.0j, -2.95 + 134.0j])
GUST_T0 = 0.05  # s: a short pre-gust window, as in the synthetic datasets


def grid(k: float, dt: float, tail: float) -> np.ndarray:
    """0, dt, ... up to GUST_T0 + 2H/u_inf + tail (s)."""
    T = GUST_T0 + 2 * tb.gust_H(k) / 70.0 + tail
    return np.arange(int(round(T / dt)) + 1) * dt


def motion_samples(t: np.ndarray) -> dict[str, np.ndarray]:
    """A prescribed motion from rest: h = 0.05 b (1 - cos w1 t), theta = 0.5 deg (1 - cos w2 t); h up (m),
    theta nose-up (rad), derivatives per s; w1 = 20 rad/s, w2 = 47 rad/s (not in integer ratio)."""
    h0, th0, w1, w2 = 0.05 * 1.77, math.radians(0.5), 20.0, 47.0
    return {"h": h0 * (1 - np.cos(w1 * t)), "h_dot": h0 * w1 * np.sin(w1 * t), "h_ddot": h0 * w1**2 * np.cos(w1 * t),
            "theta": th0 * (1 - np.cos(w2 * t)), "theta_dot": th0 * w2 * np.sin(w2 * t),
            "theta_ddot": th0 * w2**2 * np.cos(w2 * t)}


def both(model: tb.TermModel, k: float, sign: int, mode: str, *, dt: float = 2e-3, tail: float = 0.3,
         nonlinear: bool = True, extra: np.ndarray | None = None):
    """(coupled_rom result for the case, textbook result with input option (b), t)."""
    t = grid(k, dt, tail)
    g = tb.gust_1cos_samples(t, sign * tb.GUST_AMPLITUDE, tb.gust_H(k), GUST_T0)
    motion = motion_samples(t) if mode == "prescribed" else None
    terms, coef = model.as_arrays()
    case = CaseForcing(t, g[:, 0], g[:, 1], extra_loads=extra, motion=motion)
    fast = coupled_rom(terms, coef, [case], structure=PAPER_STRUCTURE, ref=REF, mode=mode,
                       nonlinear_structure=nonlinear)
    kw = {}
    if motion is not None:
        kw["motion"] = tb.SampledInput(dt, np.column_stack([motion[c] for c in tb.MOTION_CHANNELS]))
    if extra is not None:
        kw["extra_loads"] = tb.SampledInput(dt, extra)
    slow = tb.simulate(model, t, section=SECTION, gust=tb.SampledInput(dt, g), mode=mode, nonlinear=nonlinear,
                       **kw)
    return fast, slow, t


def rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |b|."""
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ---------------------------------------------------------------- the reference itself (it must be right too)
def test_textbook_structure_has_the_table3_eigenvalues() -> None:
    """Eq. 3's A of the textbook Eq. 1 (its own code) has the coupled eigenvalues of Table 3."""
    ev = np.linalg.eigvals(SECTION.linear_system_matrix())
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(TABLE3), rtol=0, atol=1e-6)


def test_textbook_filters_step_responses_are_jones_and_sears_sparks() -> None:
    """A unit step of u_g/u_inf (clamped, d(dC_L)/dt = z_K') gives dC_L = psi(s); a pitch step theta0 held
    (prescribed, d(dC_L)/dt = z_W'(theta), the jump phi(0) theta0 not integrated) gives theta0 (phi(s) - 1/2)."""
    t = np.linspace(0.0, 1.0, 201)
    s = 70.0 * t / 1.77
    step = tb.AnalyticInput(lambda _t: (70.0, 0.0))
    res = tb.simulate(tb.TermModel(("zK_dot_ug_uinf",), ((1.0,), (0.0,))), t, section=SECTION, gust=step,
                      mode="clamped")
    np.testing.assert_allclose(res.dCL, 1 - 0.5 * np.exp(-0.13 * s) - 0.5 * np.exp(-s), rtol=0, atol=1e-10)
    th0 = 0.01
    pitch = tb.AnalyticInput(lambda _t: (th0, 0.0, 0.0, 0.0, 0.0))
    res = tb.simulate(tb.TermModel(("zW_dot_theta",), ((1.0,), (0.0,))), t, section=SECTION, mode="prescribed",
                      motion=pitch)
    phi = 1 - 0.165 * np.exp(-0.0455 * s) - 0.335 * np.exp(-0.3 * s)
    np.testing.assert_allclose(res.dCL, th0 * (phi - 0.5), rtol=0, atol=1e-12)


def kuessner_1cos_closed_form(t: np.ndarray, w0: float, T: float, t0: float) -> np.ndarray:
    """z_K of w(t) = w0/2 (1 - cos(2 pi (t - t0)/T)) on [t0, t0 + T] (else 0) for the Sears-Sparks function,
    by hand: z_K = sum_i A_i a_i x_i, x_i = int e^{-a_i (t - tau)} w(tau) d tau (psi(0) = 0)."""
    b, u = 1.77, 70.0
    W = 2 * np.pi / T
    out = np.zeros_like(t)
    for A, beta in ((0.5, 0.13), (0.5, 1.0)):
        a = beta * u / b
        tau = np.clip(t - t0, 0.0, T)

        def x_in(tt: np.ndarray, a: float = a) -> np.ndarray:
            const = (1 - np.exp(-a * tt)) / a
            cosine = (a * np.cos(W * tt) + W * np.sin(W * tt) - a * np.exp(-a * tt)) / (a * a + W * W)
            return 0.5 * w0 * (const - cosine)

        x = x_in(tau) * np.exp(-a * np.clip(t - t0 - T, 0.0, None))
        out += A * a * x
    return out


@pytest.mark.parametrize("k", [0.2, 2.0])
def test_textbook_option_a_clamped_eq14_is_the_closed_form_kuessner_response(k: float) -> None:
    """Option (a), clamped Eq. 14: dC_L = 6.21 z_K(u_g/u_inf), dC_M = 1.64 z_K, in closed form."""
    H = tb.gust_H(k)
    t = grid(k, 1e-3, 0.3)
    res = tb.simulate(EQ14, t, section=SECTION, gust=tb.gust_1cos_input(7.62, H, GUST_T0), mode="clamped")
    zk = kuessner_1cos_closed_form(t, 7.62 / 70.0, 2 * H / 70.0, GUST_T0)
    np.testing.assert_allclose(res.dCL, 6.21 * zk, rtol=0, atol=1e-9 * 6.21 * np.max(zk))
    np.testing.assert_allclose(res.dCM, 1.64 * zk, rtol=0, atol=1e-9 * 1.64 * np.max(zk))


@pytest.mark.parametrize("model", [EQ14, EQ16], ids=["eq14", "eq16"])
def test_textbook_option_a_converges_in_its_tolerance(model: tb.TermModel) -> None:
    """Option (a), free, k = 2: rtol 1e-8 and 1e-11 agree to ~1e-7 of the peak (DOP853 is 8th order: the error
    follows the tolerance), so the option-(a) reference is accurate far below issue 20's ~2e-4 effect."""
    k = 2.0
    t = grid(k, 1e-3, 0.3)
    gust = tb.gust_1cos_input(-7.62, tb.gust_H(k), GUST_T0)
    loose = tb.simulate(model, t, section=SECTION, gust=gust, rtol=1e-8, atol=1e-10)
    tight = tb.simulate(model, t, section=SECTION, gust=gust, rtol=1e-11, atol=1e-13)
    for name in ("dCL", "dCM", "h", "theta"):
        assert rel(getattr(loose, name), getattr(tight, name)) < 1e-6, name
    assert tight.nfev > loose.nfev  # the tolerance really was applied


def test_linear_interpolation_of_the_gust_is_second_order() -> None:
    """Option (b) -> option (a) as dt -> 0, with the O(dt^2) error of linear interpolation: halving dt divides
    the difference by ~4; this is the size of issue 20's effect (the reference sees both inputs exactly)."""
    k = 2.0
    H = tb.gust_H(k)
    devs = []
    for dt in (2e-3, 1e-3):
        t = grid(k, dt, 0.2)
        g = tb.gust_1cos_samples(t, 7.62, H, GUST_T0)
        b = tb.simulate(EQ14, t, section=SECTION, gust=tb.SampledInput(dt, g))
        a = tb.simulate(EQ14, t, section=SECTION, gust=tb.gust_1cos_input(7.62, H, GUST_T0))
        devs.append(rel(b.dCL, a.dCL))
    assert 3.5 < devs[0] / devs[1] < 4.5
    # interpolation error bound of the input: dt^2/8 max|u_g''| relative to max|u_g| = (pi u dt / H)^2 / 8
    bound = (math.pi * 70.0 * 1e-3 / H) ** 2 / 8
    assert 0.05 * bound < devs[1] < bound


# -------------------------------------------------------------------------- coupled_rom against the reference
CASES = [(0.05, 1), (0.4, -1), (0.4, 1), (1.0, 1), (2.0, -1), (2.0, 1)]


@pytest.mark.parametrize(("k", "sign"), CASES, ids=[f"k{k:g}{'+' if s > 0 else '-'}" for k, s in CASES])
@pytest.mark.parametrize("mode", ["free", "prescribed", "clamped"])
@pytest.mark.parametrize("model", [EQ14, EQ16], ids=["eq14", "eq16"])
def test_coupled_rom_equals_textbook_rom(model: tb.TermModel, mode: str, k: float, sign: int) -> None:
    """Paper Eq. 14 and Eq. 16, k from 0.05 to 2, both gust signs, input option (b): loads (and in free mode
    the motion and accelerations) agree to NONLINEAR_TOL (free) / LINEAR_TOL (prescribed, clamped) of the peak."""
    tol = NONLINEAR_TOL if mode == "free" else LINEAR_TOL
    names = ("dCL", "dCM", "h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot") if mode == "free" \
        else ("dCL", "dCM")
    fast, slow, t = both(model, k, sign, mode, tail=0.3 if k > 0.1 else 0.1)
    assert not fast.diverged.any()
    for name in names:
        got = getattr(fast, name)[0, 0]
        assert np.max(np.abs(getattr(slow, name))) > 0, name
        assert rel(got, getattr(slow, name)) < tol, (name, rel(got, getattr(slow, name)))
    # the response has the sign of the gust early on (the gust dominates the first load peak)
    if mode != "prescribed":
        i = int(np.argmax(np.abs(slow.dCL) > 0.5 * np.max(np.abs(slow.dCL))))
        assert np.sign(slow.dCL[i]) == sign


def test_coupled_rom_linear_structure_is_exact() -> None:
    """nonlinear_structure=False: both sides are linear and exact for piecewise-linear inputs -> LINEAR_TOL."""
    for model in (EQ14, EQ16):
        fast, slow, _ = both(model, 1.0, -1, "free", nonlinear=False, dt=1e-3)
        for name in ("dCL", "dCM", "h", "theta", "h_ddot", "theta_ddot"):
            assert rel(getattr(fast, name)[0, 0], getattr(slow, name)) < LINEAR_TOL, name


def test_coupled_rom_nonlinear_structure_differs_from_linear_by_theta_squared() -> None:
    """The reference's sin/cos/gravity terms matter at O(theta^2) and coupled_rom has the same ones: the
    nonlinear - linear difference agrees between the two (a coupled_rom that dropped them would fail here)."""
    fast_nl, slow_nl, _ = both(EQ16, 1.0, 1, "free", dt=1e-3)
    fast_l, slow_l, _ = both(EQ16, 1.0, 1, "free", nonlinear=False, dt=1e-3)
    d_slow = slow_nl.theta - slow_l.theta
    d_fast = fast_nl.theta[0, 0] - fast_l.theta[0, 0]
    theta_max = np.max(np.abs(slow_nl.theta))
    assert 1e-12 < np.max(np.abs(d_slow)) / theta_max < theta_max  # O(theta^2) relative, not zero
    assert np.max(np.abs(d_fast - d_slow)) < 0.01 * np.max(np.abs(d_slow))


def test_coupled_rom_extra_loads_force_eq1_but_not_the_model() -> None:
    """Extra loads (an LPV SVG model's output) add to the loads and force Eq. 1; the gust model's dCL/dCM terms
    see only the gust-model states. A model with a dCL term and a smooth extra lift/moment pulse."""
    dt = 1e-3
    t = grid(1.0, dt, 0.3)
    extra = np.column_stack([-0.2 * np.sin(np.pi * t / t[-1]) ** 2, 0.03 * np.sin(2 * np.pi * t / t[-1])])
    model = tb.TermModel(("dCL", "h_ddot_b", "zW_dot_hdot_b", "zK_dot_ug_uinf"),
                         ((-5.0, -0.0992, 0.0, 6.21), (0.0, 0.0, -0.0485, 1.64)))
    fast, slow, _ = both(model, 1.0, 1, "free", dt=dt, extra=extra)
    for name in ("dCL", "dCM", "h", "theta", "h_ddot", "theta_ddot"):
        assert rel(getattr(fast, name)[0, 0], getattr(slow, name)) < NONLINEAR_TOL, name
    without, _, _ = both(model, 1.0, 1, "free", dt=dt)
    assert rel(without.h[0, 0], slow.h) > 0.1  # the extra loads really move the wing


def test_coupled_rom_three_term_kuessner_feed_through() -> None:
    """A Kuessner function with a feed-through (3-term fit, psi(0) = 0.08): the u_g' channel enters z_K'."""
    # (A_i, beta_i) of 1 - 0.236 e^{-0.058 s} - 0.513 e^{-0.364 s} - 0.171 e^{-2.42 s} (docs/PHYSICS.md)
    three = ((0.236, 0.058), (0.513, 0.364), (0.171, 2.42))
    dt = 1e-3
    t = grid(2.0, dt, 0.3)
    g = tb.gust_1cos_samples(t, 7.62, tb.gust_H(2.0), GUST_T0)
    terms, coef = EQ14.as_arrays()
    fast = coupled_rom(terms, coef, [CaseForcing(t, g[:, 0], g[:, 1])], structure=PAPER_STRUCTURE, ref=REF,
                       kuessner=KUESSNER_3TERM)
    slow = tb.simulate(EQ14, t, section=SECTION, gust=tb.SampledInput(dt, g), kuessner=three)
    for name in ("dCL", "dCM", "h", "theta"):
        assert rel(getattr(fast, name)[0, 0], getattr(slow, name)) < NONLINEAR_TOL, name
