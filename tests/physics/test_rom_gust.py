"""The analytic 1-cos gust integrated exactly (physics.rom_gust) against a reference that evaluates the gust
function itself at every solver stage (coupled_rom_reference with CaseForcing.gust, DOP853 rtol 1e-12)."""

import numpy as np
import pytest

from svgpipe.physics.gust import OneMinusCosGust, gust_1cos, gust_H_from_k
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom, coupled_rom_reference
from svgpipe.physics.rom_linear import linear_rom_response
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.physics.structure import PAPER_STRUCTURE
from svgpipe.synth.paper_models import paper_eq14_model, paper_eq16_model

REF = Reference()
TIGHT = {"rtol": 1e-12, "atol": 1e-16}


def gust_case(k: float, sign: int, dt: float = 1e-3, t0: float = 0.08, tail: float = 1.0,
              analytic: bool = True) -> CaseForcing:
    g = OneMinusCosGust.from_k(k, sign, 7.62, t0, REF)
    t = np.arange(int(np.floor((g.t_end + tail) / dt + 1e-9)) + 1) * dt
    ug, ugd = g.velocity(t)
    return CaseForcing(t, ug, ugd, gust=g if analytic else None)


def peak_dev(a, b) -> float:
    """max over dCL, dCM of max |a - b| / max |b|."""
    out = 0.0
    for name in ("dCL", "dCM"):
        x, y = getattr(a, name)[0, 0], getattr(b, name)[0, 0]
        out = max(out, float(np.max(np.abs(x - y)) / np.max(np.abs(y))))
    return out


def test_gust_samples_and_validation():
    g = OneMinusCosGust.from_k(0.4, -1, 7.62, 0.1, REF)
    t = np.linspace(0.0, 1.0, 1001)
    ug, ugd = gust_1cos(t, amplitude=-7.62, H=float(gust_H_from_k(0.4, REF)), t0=0.1, ref=REF)
    np.testing.assert_array_equal(g.velocity(t)[0], ug)
    np.testing.assert_array_equal(g.velocity(t)[1], ugd)
    assert g.H == pytest.approx(np.pi * 1.77 / 0.4) and g.amplitude == -7.62  # H = pi b / k, the sign in A_g
    tau = t - 0.1
    inside = (tau >= 0) & (tau <= 2 * g.H / REF.u_inf)  # Eq. 4 typed in: A/2 (1 - cos(omega tau)) in the gust
    np.testing.assert_allclose(ug, np.where(inside, -7.62 / 2 * (1 - np.cos(np.pi * REF.u_inf / g.H * tau)), 0.0),
                               rtol=0, atol=1e-12)
    assert g.t_end == pytest.approx(0.1 + 2 * g.H / REF.u_inf) and g.omega == pytest.approx(np.pi * REF.u_inf / g.H)
    with pytest.raises(ValueError, match="samples"):
        CaseForcing(t, ug * 1.001, ugd, gust=g)
    with pytest.raises(ValueError, match="> 0"):
        OneMinusCosGust(7.62, -1.0, 0.0, 70.0)


@pytest.mark.parametrize("k", [0.05, 0.4, 2.0])
@pytest.mark.parametrize("model", [paper_eq14_model(), paper_eq16_model()], ids=["eq14", "eq16"])
def test_exact_gust_matches_the_continuous_solution_at_1ms(model, k):
    """Linear structure (exact to round-off) and the nonlinear Eq. 1 (the PECE remainder): both within 1e-6 of
    the peak of the continuous solution at the data's own step; the piecewise-linear gust is not (at k = 2)."""
    m = model.model
    exact, pl = gust_case(k, 1), gust_case(k, 1, analytic=False)
    for nonlinear in (False, True):
        kw = {"structure": PAPER_STRUCTURE, "ref": REF, "nonlinear_structure": nonlinear}
        ref = coupled_rom_reference(m.terms, m.coefficients, [exact], **kw, **TIGHT)
        fast = coupled_rom(m.terms, m.coefficients, [exact], **kw)
        assert peak_dev(fast, ref) < (1e-9 if not nonlinear else 1e-8)  # measured 1e-13 / 2e-10
        if k == 2.0:
            assert peak_dev(coupled_rom(m.terms, m.coefficients, [pl], **kw), ref) > 1e-4  # measured 1.9e-4


def test_gust_edges_off_the_grid_and_inside_one_step():
    """A gust front between two samples, and (at a coarse step) a gust wholly inside one step."""
    m = paper_eq16_model().model
    kw = {"structure": PAPER_STRUCTURE, "ref": REF, "nonlinear_structure": False}
    for case in (gust_case(2.0, -1, dt=1e-3, t0=0.0503, tail=0.4), gust_case(2.0, 1, dt=0.1, t0=0.25, tail=0.5)):
        ref = coupled_rom_reference(m.terms, m.coefficients, [case], **kw, **TIGHT)
        assert peak_dev(coupled_rom(m.terms, m.coefficients, [case], **kw), ref) < 1e-9


def test_reference_evaluates_the_gust_itself():
    """Without the analytic gust the reference shares the piecewise-linear approximation (issue 20): the two
    references differ by the approximation's error, while the fast path without it matches its reference."""
    m = paper_eq14_model().model
    kw = {"structure": PAPER_STRUCTURE, "ref": REF}
    pl = gust_case(2.0, 1, analytic=False, tail=0.3)
    ref_pl = coupled_rom_reference(m.terms, m.coefficients, [pl], **kw, **TIGHT)
    ref_exact = coupled_rom_reference(m.terms, m.coefficients, [gust_case(2.0, 1, tail=0.3)], **kw, **TIGHT)
    assert 1e-4 < peak_dev(ref_pl, ref_exact) < 1e-3
    assert peak_dev(coupled_rom(m.terms, m.coefficients, [pl], **kw), ref_pl) < 1e-7


def test_batched_cases_with_and_without_analytic_gusts():
    """Mixed batch (analytic and sampled gusts, ragged lengths, several models): each case as on its own, and
    the linear screen integrates the analytic gust exactly too."""
    m14, m16 = paper_eq14_model().model, paper_eq16_model().model
    coef = np.stack([m14.coefficients, m16.coefficients])
    cases = [gust_case(2.0, 1, tail=0.2), gust_case(0.4, -1, analytic=False, tail=0.1), gust_case(1.0, -1, tail=0.3)]
    kw = {"structure": PAPER_STRUCTURE, "ref": REF}
    batch = coupled_rom(m14.terms, coef, cases, **kw)
    for j, c in enumerate(cases):
        n = len(c.t)
        for i in range(2):
            one = coupled_rom(m14.terms, coef[i], [c], **kw)
            np.testing.assert_allclose(batch.dCL[i, j, :n], one.dCL[0, 0], rtol=0, atol=1e-12)
    lin = linear_rom_response(m14.terms, coef, cases, **kw)
    ref = coupled_rom(m14.terms, coef, cases, **kw, nonlinear_structure=False, outputs=("dCL", "dCM"))
    ok = np.isfinite(ref.dCL)
    np.testing.assert_allclose(lin.dCL[ok], ref.dCL[ok], rtol=0, atol=1e-12 * np.abs(ref.dCL[ok]).max())


def test_simulate_and_synthetic_truths_are_exact():
    """``svgpipe simulate``'s function and the synthetic truths (paper-eq14) against the continuous solution."""
    from svgpipe.models.simulate import simulate_gust
    from svgpipe.synth.design import paper_design
    from svgpipe.synth.truth import resolve_truth, simulate_cases

    truth = resolve_truth("paper-eq14")
    gm = truth.gust_model
    df = simulate_gust(gm, k=2.0, sign=1, duration=0.5, dt=1e-3)
    g = OneMinusCosGust.from_k(2.0, 1, 7.62, 0.0, REF)
    t = df["t"].to_numpy()
    ref = coupled_rom_reference(gm.model.terms, gm.model.coefficients, [CaseForcing(t, *g.velocity(t), gust=g)],
                                structure=gm.structure, ref=REF, **TIGHT)
    for name in ("dCL", "dCM", "theta"):
        r = getattr(ref, name)[0, 0]
        assert np.max(np.abs(df[name].to_numpy() - r)) < 1e-6 * np.max(np.abs(r))
    design = paper_design()
    picks = [c for c in design.gust if c.k in (0.05, 2.0) and c.sign > 0]
    signals = simulate_cases(truth, picks, 1e-3)
    for c, sig in zip(picks, signals, strict=True):
        g = OneMinusCosGust.from_k(c.k, c.sign, c.amplitude, c.gust_t0, REF)
        ug, ugd = g.velocity(sig.t)
        ref = coupled_rom_reference(gm.model.terms, gm.model.coefficients, [CaseForcing(sig.t, ug, ugd, gust=g)],
                                    structure=gm.structure, ref=REF, **TIGHT)
        assert np.max(np.abs(sig.dCL - ref.dCL[0, 0])) < 1e-6 * np.max(np.abs(ref.dCL))


@pytest.mark.parametrize("k", [0.05, 0.4, 2.0])
def test_exact_gust_matches_the_independent_textbook_rom(k):
    """Against tests/support/textbook_rom.py (its own Eq. 1, lag-state filters and term evaluator) with the gust
    evaluated analytically at every stage (its option (a)): Eq. 14 and Eq. 16, nonlinear Eq. 1, dt = 1 ms."""
    import textbook_rom as tb  # tests/support (on sys.path via tests/conftest.py)

    t0, dt = 0.05, 1e-3
    H = tb.gust_H(k)
    t = np.arange(int(round((t0 + 2 * H / 70.0 + 0.3) / dt)) + 1) * dt
    g = OneMinusCosGust(tb.GUST_AMPLITUDE, H, t0, 70.0)
    case = CaseForcing(t, *g.velocity(t), gust=g)
    for spec in (tb.PAPER_EQ14, tb.PAPER_EQ16):
        model = tb.TermModel.from_dict(spec)
        terms, coef = model.as_arrays()
        fast = coupled_rom(terms, coef, [case], structure=PAPER_STRUCTURE, ref=REF)
        slow = tb.simulate(model, t, section=tb.paper_section(), gust=tb.gust_1cos_input(tb.GUST_AMPLITUDE, H, t0))
        for name in ("dCL", "dCM", "theta", "h_ddot"):
            ref = getattr(slow, name)
            assert np.max(np.abs(getattr(fast, name)[0, 0] - ref)) < 1e-6 * np.max(np.abs(ref)), name
