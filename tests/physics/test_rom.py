"""The coupled ROM: fast batched path vs solve_ivp reference, and vs independent closed forms."""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.signal import lsim

from svgpipe.physics.gust import gust_1cos, gust_H_from_k
from svgpipe.physics.indicial import KUESSNER_3TERM, KUESSNER_SEARS_SPARKS, kuessner_filter, wagner_filter
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom, coupled_rom_reference
from svgpipe.physics.rom_equations import linearized_rom, max_growth_rate
from svgpipe.physics.rom_types import CaseForcing, GustModel
from svgpipe.physics.structure import PAPER_STRUCTURE, system_matrix
from svgpipe.physics.term_registry import EQ13_INPUTS
from svgpipe.physics.terms import parse_term
from svgpipe.synth.paper_models import paper_eq14_model, paper_eq16_model

REF = Reference()
TABLE4_K = [0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 2.0]


def gust_case(k: float, sign: int, dt: float = 1e-3, tail: float = 1.0, t0: float = 0.0) -> CaseForcing:
    """A 1-cos gust of the paper's amplitude A_g = 7.62 m/s (docs/PHYSICS.md section 4), reduced frequency k."""
    H = gust_H_from_k(k, REF)
    n = int(round((t0 + 2 * H / REF.u_inf + tail) / dt)) + 1
    t = np.arange(n) * dt
    ug, ugd = gust_1cos(t, amplitude=sign * 7.62, H=H, t0=t0, ref=REF)
    return CaseForcing(t, ug, ugd)


def run_both(model: GustModel, cases, ref_kw=None, **kw):
    fast = coupled_rom(model.terms, model.coefficients[None], cases, structure=PAPER_STRUCTURE, ref=REF, **kw)
    slow = coupled_rom_reference(model.terms, model.coefficients, cases, structure=PAPER_STRUCTURE, ref=REF,
                                 stack_cases=True, **(ref_kw or {}), **kw)
    return fast, slow


def rel_dev(a, b):
    """max |a - b| / max |b| per case over the valid samples, for dCL and dCM."""
    out = []
    for name in ("dCL", "dCM"):
        x, y = getattr(a, name)[0], getattr(b, name)[0]
        for i in range(x.shape[0]):
            ok = np.isfinite(y[i])
            out.append(np.max(np.abs(x[i, ok] - y[i, ok])) / np.max(np.abs(y[i, ok])))
    return max(out)


@pytest.mark.parametrize("model", [paper_eq14_model(), paper_eq16_model()], ids=["eq14", "eq16"])
def test_paper_models_match_reference(model):
    cases = [gust_case(k, s, dt=2e-3, tail=0.6) for k in (0.4, 2.0) for s in (1, -1)]
    fast, slow = run_both(model.model, cases)
    assert not fast.diverged.any() and not slow.diverged.any()
    assert rel_dev(fast, slow) < 1e-6
    for name in ("h", "theta", "h_ddot", "theta_ddot"):
        a, b = getattr(fast, name), getattr(slow, name)
        ok = np.isfinite(b)
        assert np.max(np.abs(a[ok] - b[ok])) < 1e-6 * np.max(np.abs(b[ok]))


@pytest.mark.slow
def test_eq14_table4_gusts_peaks_and_reference():
    """All 16 Table-4 gusts (+-k): fast vs solve_ivp to 1e-6 of the peak; peaks of plausible size."""
    cases = [gust_case(k, s) for k in TABLE4_K for s in (1, -1)]
    fast, slow = run_both(paper_eq14_model().model, cases)
    assert rel_dev(fast, slow) < 1e-6
    peaks = np.nanmax(np.abs(fast.dCL[0]), axis=1)
    # measured: 0.660 (k=0.05) ... 0.240 (k=2); paper Fig. 6: order 0.1-0.5
    assert np.all((peaks > 0.1) & (peaks < 0.8))
    assert np.all(np.diff(peaks[::2]) < 0)  # falls with k


def test_clamped_equals_kuessner_filter():
    """Clamped Eq. 14: dCL = 6.21 z_K(u_g/u_inf), dCM = 1.64 z_K -- exact, independent filter code.

    With a feed-through (3-term Kuessner, psi0 = 0.08) the ROM integrates the GIVEN u_g_dot (linearly
    interpolated), so its z_K is sum(w) + psi0 * cumulative_trapezoid(u_g_dot) instead of psi0 * u_g.
    """
    model = paper_eq14_model().model
    cases = [gust_case(0.2, 1), gust_case(1.0, -1, t0=0.05)]
    for fn in (KUESSNER_SEARS_SPARKS, KUESSNER_3TERM):
        res = coupled_rom(model.terms, model.coefficients, cases, structure=PAPER_STRUCTURE, ref=REF,
                          mode="clamped", kuessner=fn)
        for i, c in enumerate(cases):
            zK, _ = kuessner_filter(c.t, c.u_g / REF.u_inf, REF, fn=fn)
            zK += fn.phi0 * (cumulative_trapezoid(c.u_g_dot, c.t, initial=0.0) - c.u_g) / REF.u_inf
            n = len(c.t)
            np.testing.assert_allclose(res.dCL[0, i, :n], 6.21 * zK, rtol=0, atol=1e-12)
            np.testing.assert_allclose(res.dCM[0, i, :n], 1.64 * zK, rtol=0, atol=1e-12)
            np.testing.assert_array_equal(res.h[0, i, :n], 0.0)


def test_prescribed_motion_closed_forms():
    """dCL' = 2 theta' + 3 zW'(theta) + 0.5 zW'(h'/b);  dCM' = 0.1 h''/b  with a known motion:
    dCL = 2 theta + 3 z_W(theta) + 0.5 z_W(h'/b), dCM = 0.1 h'/b."""
    dt = 1e-3
    t = np.arange(801) * dt
    a = 2.0
    theta = 0.01 * t  # linear: exactly piecewise linear
    h_ddot = a * t  # linear
    motion = {"theta": theta, "theta_dot": np.full_like(t, 0.01), "theta_ddot": np.zeros_like(t),
              "h_ddot": h_ddot, "h_dot": a * t**2 / 2, "h": a * t**3 / 6}
    case = CaseForcing(t, np.zeros_like(t), np.zeros_like(t), motion=motion)
    terms = ("theta_dot", "zW_dot_theta", "zW_dot_hdot_b", "h_ddot_b")
    coef = np.array([[2.0, 3.0, 0.5, 0.0], [0.0, 0.0, 0.0, 0.1]])
    res = coupled_rom(terms, coef, [case], structure=PAPER_STRUCTURE, ref=REF, mode="prescribed")
    zW_theta, _ = wagner_filter(t, theta, REF)
    zW_hb, _ = wagner_filter(t, motion["h_dot"] / REF.b, REF)
    # h'/b = a t^2/(2b) is not piecewise linear: the ROM integrates its linear interpolant, so compare
    # with the filter of the same samples (both exact for the interpolant) at a tolerance for that
    np.testing.assert_allclose(res.dCL[0, 0], 2 * theta + 3 * zW_theta + 0.5 * zW_hb, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.dCM[0, 0], 0.1 * motion["h_dot"] / REF.b, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(res.theta[0, 0], theta)


def test_structure_step_load_matches_lsim():
    """Zero aero model, a step of extra lift: the linear structure's response = lsim of Eq. 3 (+ load)."""
    dt = 1e-3
    t = np.arange(1501) * dt
    extra = np.zeros((t.size, 2))
    extra[:, 0] = 0.1
    extra[:, 1] = -0.02
    case = CaseForcing(t, np.zeros_like(t), np.zeros_like(t), extra_loads=extra)
    coef = np.zeros((2, len(EQ13_INPUTS)))
    res = coupled_rom(EQ13_INPUTS, coef, [case], structure=PAPER_STRUCTURE, ref=REF, nonlinear_structure=False)
    A = system_matrix(PAPER_STRUCTURE)
    s = PAPER_STRUCTURE
    B = np.zeros((4, 2))
    B[2:] = np.linalg.inv(s.mass_matrix) @ np.diag([REF.q * REF.S / (s.mass * REF.b),
                                                     REF.q * REF.S * REF.chord / (s.mass * REF.b**2)])
    _, y, x = lsim((A, B, np.eye(4), np.zeros((4, 2))), extra, t)
    np.testing.assert_allclose(res.h[0, 0] / REF.b, x[:, 0], rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.theta[0, 0], x[:, 1], rtol=0, atol=1e-10)
    np.testing.assert_allclose(res.dCL[0, 0], 0.1)
    # nonlinear structure differs only by O(theta^2) terms
    res_nl = coupled_rom(EQ13_INPUTS, coef, [case], structure=PAPER_STRUCTURE, ref=REF)
    assert np.max(np.abs(res_nl.theta - res.theta)) < 1e-3 * np.max(np.abs(res.theta))


def test_batching_equals_single_runs_and_ragged_cases():
    m14, m16 = paper_eq14_model().model, paper_eq16_model().model
    coef = np.stack([m14.coefficients, m16.coefficients, 0.5 * m16.coefficients])
    cases = [gust_case(2.0, 1), gust_case(0.4, -1), gust_case(1.0, 1)]
    batch = coupled_rom(EQ13_INPUTS, coef, cases, structure=PAPER_STRUCTURE, ref=REF)
    assert batch.dCL.shape == (3, 3, max(len(c.t) for c in cases))
    for m in range(3):
        for i, c in enumerate(cases):
            one = coupled_rom(EQ13_INPUTS, coef[m], [c], structure=PAPER_STRUCTURE, ref=REF)
            n = len(c.t)
            np.testing.assert_allclose(batch.dCL[m, i, :n], one.dCL[0, 0], rtol=0,
                                       atol=1e-11 * np.max(np.abs(one.dCL[0, 0])))
            np.testing.assert_allclose(batch.theta_ddot[m, i, :n], one.theta_ddot[0, 0], rtol=0,
                                       atol=1e-11 * np.max(np.abs(one.theta_ddot[0, 0])))
            assert np.all(np.isnan(batch.dCL[m, i, n:]))
    assert list(batch.n_samples) == [len(c.t) for c in cases]
    only = coupled_rom(EQ13_INPUTS, coef, cases, structure=PAPER_STRUCTURE, ref=REF, outputs=("dCL",))
    assert only.dCM is None and only.h is None
    np.testing.assert_array_equal(only.dCL, batch.dCL)


def test_divergent_model_is_flagged_not_raised():
    stable = paper_eq14_model().model.coefficients
    terms = EQ13_INPUTS + ("dCL",)
    coef = np.zeros((2, 2, len(terms)))
    coef[0, :, :-1] = stable
    coef[1, :, :-1] = stable
    coef[1, 0, -1] = 400.0  # d(dCL)/dt = +400 dCL: blows up
    res = coupled_rom(terms, coef, [gust_case(0.4, 1)], structure=PAPER_STRUCTURE, ref=REF)
    assert res.diverged.tolist() == [[False], [True]]
    assert np.all(np.isfinite(res.dCL[0, 0]))
    assert np.isnan(res.dCL[1, 0, -1])
    ref_res = coupled_rom_reference(terms, coef[1], [gust_case(0.4, 1)], structure=PAPER_STRUCTURE, ref=REF)
    assert ref_res.diverged.tolist() == [[True]]


def test_nonlinear_library_terms_second_order_and_match_reference():
    """Polynomial terms go through the predictor-corrector remainder: second order in dt."""
    terms = ("dCL", "h_ddot_b", "zK_dot_ug_uinf", "dCL^2", "dCL*theta_dot", "1")
    coef = np.array([[-3.0, -0.0992, 6.21, 2.0, 5.0, 0.0], [-1.0, 0.0, 1.64, 0.0, 0.0, 0.01]])
    model = GustModel(terms, coef)
    devs = []
    for dt in (2e-3, 1e-3):
        fast, slow = run_both(model, [gust_case(1.0, -1, dt=dt, tail=0.3)])
        devs.append(rel_dev(fast, slow))
    assert devs[1] < 2e-6  # measured ~1e-6 at dt = 1 ms for these strong nonlinear terms
    assert 3.0 < devs[0] / devs[1] < 5.0  # second order: halving dt divides the error by ~4


def test_linear_model_linear_structure_exact_to_roundoff():
    model = paper_eq16_model().model
    cases = [gust_case(1.0, 1, dt=2e-3, tail=0.5)]
    fast, slow = run_both(model, cases, ref_kw={"rtol": 1e-12, "atol": 1e-16}, nonlinear_structure=False,
                          kuessner=KUESSNER_3TERM)
    assert rel_dev(fast, slow) < 1e-9  # measured 8e-11: the limit is solve_ivp's tolerance


def test_input_validation():
    model = paper_eq14_model().model
    c1 = gust_case(0.4, 1, dt=1e-3)
    c2 = gust_case(0.4, 1, dt=2e-3)
    with pytest.raises(ValueError, match="same dt"):
        coupled_rom(model.terms, model.coefficients, [c1, c2], structure=PAPER_STRUCTURE, ref=REF)
    with pytest.raises(ValueError, match="prescribed"):
        coupled_rom(model.terms, model.coefficients, [c1], structure=PAPER_STRUCTURE, ref=REF, mode="prescribed")
    with pytest.raises(ValueError, match="shape"):
        coupled_rom(model.terms, np.zeros((1, 2, 3)), [c1], structure=PAPER_STRUCTURE, ref=REF)
    with pytest.raises(ValueError, match="t\\[0\\]"):
        shifted = dataclasses.replace(c1, t=c1.t + 1.0)
        coupled_rom(model.terms, model.coefficients, [shifted], structure=PAPER_STRUCTURE, ref=REF)
    with pytest.raises(ValueError, match="unknown signal"):
        GustModel(("foo",), np.zeros((2, 1)))


def test_linearized_rom_eigenvalues():
    """Zero aero model: the ROM's linear part has the Table-3 structure poles, the Wagner/Kuessner filter
    poles -beta u_inf / b and two integrator poles (dCL, dCM)."""
    coef = np.zeros((2, len(EQ13_INPUTS)))
    A, B = linearized_rom(EQ13_INPUTS, coef, structure=PAPER_STRUCTURE, ref=REF)
    assert A.shape == (1, 14, 14) and B.shape == (1, 14, 10)
    ev = np.linalg.eigvals(A[0])
    expected = np.concatenate([
        np.linalg.eigvals(system_matrix(PAPER_STRUCTURE)), [0.0, 0.0],
        np.tile(-np.array([0.0455, 0.3]) * REF.time_scale, 3), -np.array([0.13, 1.0]) * REF.time_scale])
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(expected), atol=1e-9)
    assert max_growth_rate(A)[0] == pytest.approx(0.0, abs=1e-9)
    # Term objects are accepted as well as names
    res = coupled_rom(tuple(parse_term(t) for t in EQ13_INPUTS), coef, [gust_case(2.0, 1)],
                      structure=PAPER_STRUCTURE, ref=REF, outputs=("dCL",))
    assert np.all(res.dCL[0, 0] == 0.0)


@pytest.mark.parametrize("mode", ["prescribed", "clamped"])
def test_nonlinear_terms_in_prescribed_and_clamped_modes_match_reference(mode):
    """The remainder (nonlinear terms) is second order in dt; in prescribed mode theta_dot^2 of a 6 Hz
    motion makes it visible (measured 7.6e-6 at dt = 2 ms, 1.9e-6 at 1 ms)."""
    w = 2 * np.pi * 3.0
    terms = ("dCL", "theta_dot", "h_ddot_b", "zW_dot_theta", "zK_dot_ug_uinf", "dCL*h_ddot_b", "theta_dot^2")
    coef = np.array([[-4.0, 6.28, -0.159, 1.0, 6.21, 0.01, 3.0], [-2.0, 0.5, 0.0, -0.2, 1.64, 0.0, 0.0]])
    devs = []
    for dt in (2e-3, 1e-3):
        base = gust_case(2.0, 1, dt=dt, tail=0.15)
        t = base.t
        motion = {"theta": 0.01 * np.sin(w * t), "theta_dot": 0.01 * w * np.cos(w * t),
                  "theta_ddot": -0.01 * w * w * np.sin(w * t), "h": 0.05 * (1 - np.cos(w * t)),
                  "h_dot": 0.05 * w * np.sin(w * t), "h_ddot": 0.05 * w * w * np.cos(w * t)}
        case = CaseForcing(t, base.u_g, base.u_g_dot, motion=motion)
        fast, slow = run_both(GustModel(terms, coef), [case], mode=mode)
        devs.append(rel_dev(fast, slow))
    if mode == "prescribed":
        assert devs[1] < 1e-5
        assert 3.0 < devs[0] / devs[1] < 5.0
    else:  # no motion: only dCL*h_ddot_b = 0 and theta_dot^2 = 0 -> linear, exact
        assert max(devs) < 1e-7


def _candidates(n: int = 24, seed: int = 0) -> np.ndarray:
    """(n, 2, 10) perturbations of Eq. 14 / Eq. 16 over EQ13_INPUTS + (dCL, dCM), some unstable."""
    rng = np.random.default_rng(seed)
    terms = EQ13_INPUTS + ("dCL", "dCM")
    base = [np.concatenate([m().model.coefficients, np.zeros((2, 2))], axis=1)
            for m in (paper_eq14_model, paper_eq16_model)]
    out = np.stack([base[i % 2] * rng.lognormal(0.0, 0.3, size=(2, len(terms))) for i in range(n)])
    out[:, 0, 8] = rng.uniform(-30.0, 5.0, n)  # d(dCL)/dt += c dCL: some of them blow up
    return out


def test_linear_rom_response_is_the_linear_part_of_coupled_rom():
    """The screen's linear response = coupled_rom with the structure linearized and the nonlinear terms
    dropped (same FOH, fewer zero terms in the sums), divergence flagged alike."""
    from svgpipe.physics.rom_linear import linear_rom_response

    terms = EQ13_INPUTS + ("dCL", "dCM", "dCL*zK_dot_ug_uinf")
    coef = np.concatenate([_candidates(), np.full((24, 2, 1), 3.0)], axis=2)
    cases = [gust_case(0.4, 1, dt=2e-3, tail=0.5), gust_case(2.0, -1, dt=2e-3, tail=0.3, t0=0.05)]
    lin = linear_rom_response(terms, coef, cases, structure=PAPER_STRUCTURE, ref=REF)
    ref = coupled_rom(terms[:-1], coef[..., :-1], cases, structure=PAPER_STRUCTURE, ref=REF,
                      nonlinear_structure=False, outputs=("dCL", "dCM"))
    assert 0 < ref.diverged.sum() < ref.diverged.size
    np.testing.assert_array_equal(lin.diverged, ref.diverged)
    for name in ("dCL", "dCM"):
        a, b = getattr(lin, name), getattr(ref, name)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        ok = ~np.isnan(b)
        assert np.max(np.abs(a[ok] - b[ok])) <= 1e-12 * np.max(np.abs(b[ok]))
    assert lin.h is None and lin.theta_ddot is None


def test_dropping_models_leaves_the_others_bit_identical():
    """on_block may drop models every 64 steps; the rest of the batch is unchanged to the bit."""
    terms = EQ13_INPUTS + ("dCL", "dCM")
    coef = _candidates(12, seed=1)
    cases = [gust_case(0.8, 1, dt=2e-3, tail=0.4), gust_case(2.0, -1, dt=2e-3, tail=0.2)]
    whole = coupled_rom(terms, coef, cases, structure=PAPER_STRUCTURE, ref=REF)
    calls = []

    def drop_odd(n0, n1, models, block):
        calls.append((n0, n1, len(models)))
        assert block["dCL"].shape == (len(models), 2, n1 - n0)
        return models % 2 == 0 if n1 >= 128 else None

    part = coupled_rom(terms, coef, cases, structure=PAPER_STRUCTURE, ref=REF, on_block=drop_odd)
    assert calls[0] == (0, 64, 12) and all(n1 - n0 == 64 for n0, n1, _ in calls[:-1])
    kept = np.arange(12) % 2 == 0
    for name in ("dCL", "dCM", "theta", "h_ddot"):
        np.testing.assert_array_equal(getattr(part, name)[kept], getattr(whole, name)[kept])
        assert np.all(np.isnan(getattr(part, name)[~kept][:, :, 128:]))
        np.testing.assert_array_equal(getattr(part, name)[~kept][:, :, :128], getattr(whole, name)[~kept][:, :, :128])
    np.testing.assert_array_equal(part.diverged[kept], whole.diverged[kept])
    n_t = whole.dCL.shape[-1]
    gone = whole.diverged.all(axis=1)  # every case diverged: such a model leaves by itself
    expected = np.where(kept, n_t, 128)
    assert np.array_equal(part.stopped_at[~gone], expected[~gone]) and np.all(part.stopped_at[gone] <= expected[gone])


def test_samples_at_rest_are_exactly_zero():
    """Before the first non-zero input the ROM is exactly at rest; the bias term acts from t = 0."""
    from svgpipe.physics.rom import samples_at_rest

    terms = EQ13_INPUTS + ("dCL", "dCL^2", "1")
    coef = np.zeros((2, 2, len(terms)))
    coef[:, :, :8] = paper_eq16_model().model.coefficients
    coef[:, 0, 9] = 2.0
    coef[1, 1, 10] = 1e-3  # model 1 has a bias
    cases = [gust_case(0.4, 1, dt=1e-3, tail=0.2, t0=0.05), gust_case(2.0, -1, dt=1e-3, tail=0.2, t0=0.0)]
    n0 = samples_at_rest(terms, coef, cases)
    first = [int(np.flatnonzero(c.u_g != 0)[0]) for c in cases]
    assert n0.tolist() == [first, [0, 0]] and first[0] == 51
    res = coupled_rom(terms, coef, cases, structure=PAPER_STRUCTURE, ref=REF)
    for i, k in enumerate(first):
        assert np.all(res.dCL[0, i, :k] == 0.0) and np.all(res.theta[0, i, :k] == 0.0)
        assert res.dCL[0, i, k] != 0.0 or res.dCM[0, i, k] != 0.0
    assert res.dCM[1, 0, 1] != 0.0
