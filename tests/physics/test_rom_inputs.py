"""coupled_rom's contract around the numerics: input checks with their messages, which outputs are filled,
the motion outputs of prescribed / clamped runs, divergence flags, and the solve_ivp reference's options.

The physics of the ROM is checked against the textbook reference in tests/physics/test_rom_textbook.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import textbook_rom as tb  # tests/support (on sys.path via tests/conftest.py)

from svgpipe.physics.reference import Reference
from svgpipe.physics.rom import coupled_rom, coupled_rom_reference
from svgpipe.physics.rom_types import OUTPUTS, CaseForcing
from svgpipe.physics.structure import PAPER_STRUCTURE

REF = Reference()
TERMS, COEF = tb.TermModel.from_dict(tb.PAPER_EQ14).as_arrays()


def gust(n: int = 301, dt: float = 1e-3, sign: int = 1) -> CaseForcing:
    t = np.arange(n) * dt
    g = tb.gust_1cos_samples(t, sign * tb.GUST_AMPLITUDE, tb.gust_H(2.0), 0.02)
    return CaseForcing(t, g[:, 0], g[:, 1])


def run(cases, **kw):
    return coupled_rom(TERMS, COEF, cases, structure=PAPER_STRUCTURE, ref=REF, **kw)


def test_messages() -> None:
    c = gust()
    with pytest.raises(ValueError, match=r"^no cases given$"):
        run([])
    with pytest.raises(ValueError, match=r"^case 1: t\[0\] must be 0 \(the ROM starts there\), got 0\.5$"):
        run([c, dataclasses.replace(c, t=c.t + 0.5)])
    bent = c.t.copy()
    bent[10:] += 1e-5
    with pytest.raises(ValueError, match=r"^case 0: t must be uniform$"):
        run([dataclasses.replace(c, t=bent)])
    with pytest.raises(ValueError, match=r"^all cases must share the same dt, got \[.*0\.001.*, .*0\.002.*\]$"):
        run([c, gust(dt=2e-3)])
    keys = r"\('h', 'theta', 'h_dot', 'theta_dot', 'h_ddot', 'theta_ddot'\)"
    with pytest.raises(ValueError, match=rf"^case 0: mode='prescribed' needs motion with keys {keys}$"):
        run([c], mode="prescribed")
    partial = dataclasses.replace(c, motion={"h": np.zeros(301)})
    with pytest.raises(ValueError, match=rf"^case 0: mode='prescribed' needs motion with keys {keys}$"):
        run([partial], mode="prescribed")
    with pytest.raises(ValueError, match=r"^unknown outputs \['lift'\]; known: "):
        run([c], outputs=("dCL", "lift"))
    with pytest.raises(ValueError, match=r"^mode must be 'free', 'prescribed' or 'clamped', got 'fixed'$"):
        run([c], mode="fixed")
    with pytest.raises(ValueError, match=r"^coefficients must have shape \(n_models, 2, 3\), got \(1, 3, 3\)$"):
        coupled_rom(TERMS, np.zeros((1, 3, 3)), [c], structure=PAPER_STRUCTURE, ref=REF)
    with pytest.raises(ValueError, match=r"^coupled_rom_reference simulates one model$"):
        coupled_rom_reference(TERMS, np.stack([COEF, COEF]), [c], structure=PAPER_STRUCTURE, ref=REF)


def test_a_small_time_jitter_is_still_uniform() -> None:
    """Grids read from files carry ~1e-12 relative round-off: accepted as uniform, same result."""
    c = gust()
    jittered = dataclasses.replace(c, t=c.t * (1 + 1e-12))
    np.testing.assert_allclose(run([jittered]).dCL, run([c]).dCL, rtol=0, atol=1e-12)


@pytest.mark.parametrize("mode", ["free", "prescribed", "clamped"])
def test_requested_outputs_only_and_motion_outputs(mode: str) -> None:
    c = gust()
    n = len(c.t)
    t = c.t
    motion = {"h": 0.01 * np.sin(30 * t), "theta": 0.002 * t, "h_dot": 0.3 * np.cos(30 * t), "theta_dot": 0.002 + 0 * t,
              "h_ddot": -9 * np.sin(30 * t), "theta_ddot": 0 * t}
    case = dataclasses.replace(c, motion=motion) if mode == "prescribed" else c
    full = run([case], mode=mode)
    assert all(getattr(full, o).shape == (1, 1, n) for o in OUTPUTS)
    some = run([case], mode=mode, outputs=("dCM", "theta"))
    for o in OUTPUTS:
        assert (getattr(some, o) is None) == (o not in ("dCM", "theta")), o
    np.testing.assert_array_equal(some.dCM, full.dCM)
    np.testing.assert_array_equal(some.theta, full.theta)
    if mode == "prescribed":
        for k, v in motion.items():
            np.testing.assert_array_equal(full.__dict__[k][0, 0], v)
    elif mode == "clamped":
        for k in ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot"):
            np.testing.assert_array_equal(getattr(full, k)[0, 0], 0.0)
    else:
        assert np.max(np.abs(full.h)) > 1e-4 and np.max(np.abs(full.theta_ddot)) > 1e-3  # the wing moves
    assert full.t.tolist() == pytest.approx(t.tolist(), abs=1e-15)
    assert full.n_samples.tolist() == [n] and full.diverged.tolist() == [[False]]


def test_divergence_flag_and_nan_from_the_divergent_step_on() -> None:
    """d(dCL)/dt = 40 dCL + ...: grows like e^{40 t}; with a bound of 1e3 it is flagged where |dCL| first
    exceeds it, outputs NaN from that step on; the stable model next to it is untouched."""
    terms = (*TERMS, "dCL")
    coef = np.zeros((2, 2, len(terms)))
    coef[:, :, :-1] = COEF
    coef[1, 0, -1] = 40.0
    c = gust(n=1001)
    res = coupled_rom(terms, coef, [c], structure=PAPER_STRUCTURE, ref=REF, divergence_bound=1e3)
    assert res.diverged.tolist() == [[False], [True]]
    cl = res.dCL[1, 0]
    first_nan = int(np.argmax(np.isnan(cl)))
    assert 0 < first_nan < 1000 and np.all(np.isnan(cl[first_nan:])) and np.all(np.isfinite(cl[:first_nan]))
    assert np.max(np.abs(cl[:first_nan])) <= 1e3 < 3 * np.max(np.abs(cl[:first_nan]))  # flagged at the crossing
    assert np.all(np.isnan(res.h[1, 0, first_nan:]))
    stable = coupled_rom(TERMS, COEF, [c], structure=PAPER_STRUCTURE, ref=REF)
    np.testing.assert_array_equal(res.dCL[0, 0], stable.dCL[0, 0])
    ref = coupled_rom_reference(terms, coef[1], [c], structure=PAPER_STRUCTURE, ref=REF, divergence_bound=1e3)
    assert ref.diverged.tolist() == [[True]]


def test_same_dt_message_prints_plain_numbers() -> None:
    with pytest.raises(ValueError, match=r"^all cases must share the same dt, got \[0\.001, 0\.002\]$"):
        run([gust(), gust(dt=2e-3)])


def test_structure_only_divergence_is_caught_by_the_full_state_check() -> None:
    """A negatively damped heave (zeta_h = -0.3) kicked by a bounded extra-lift pulse, zero aero model: the loads
    stay bounded, the structure grows like e^{0.3 omega_h t}. The whole state is checked every 64 steps, so
    the case is flagged (outputs NaN) within 64 steps of the first sample where a state exceeds the bound."""
    unstable = dataclasses.replace(PAPER_STRUCTURE, zeta_h=-0.3)
    n = 1501
    t = np.arange(n) * 1e-3
    extra = np.zeros((n, 2))
    extra[:50, 0] = 0.05
    case = CaseForcing(t, np.zeros(n), np.zeros(n), extra_loads=extra)
    zero = np.zeros((2, len(TERMS)))
    free = coupled_rom(TERMS, zero, [case], structure=unstable, ref=REF, divergence_bound=1e12)
    states = np.maximum.reduce([np.abs(free.h[0, 0]), np.abs(free.h_dot[0, 0]), np.abs(free.theta[0, 0]) * REF.b,
                                np.abs(free.theta_dot[0, 0]) * REF.b]) / REF.b
    bound = 1e3
    crossing = int(np.argmax(states > bound))
    assert 0 < crossing < n - 70 and free.diverged.tolist() == [[False]]
    res = coupled_rom(TERMS, zero, [case], structure=unstable, ref=REF, divergence_bound=bound)
    assert res.diverged.tolist() == [[True]]
    first_nan = int(np.argmax(np.isnan(res.h[0, 0])))
    assert crossing <= first_nan <= crossing + 64, (crossing, first_nan)
    np.testing.assert_array_equal(res.dCL[0, 0, :first_nan], extra[:first_nan, 0])  # loads were bounded


def test_reference_per_case_equals_stacked_and_respects_its_tolerance() -> None:
    cases = [gust(n=151), gust(n=121, sign=-1)]  # the k = 2 gust is over by t = 0.1 s
    kw = {"structure": PAPER_STRUCTURE, "ref": REF, "rtol": 1e-8, "atol": 1e-12}
    one = coupled_rom_reference(TERMS, COEF, cases, **kw)
    stacked = coupled_rom_reference(TERMS, COEF, cases, stack_cases=True, **kw)
    # both integrate across the input's kinks at every sample, at rtol 1e-8: they agree to ~1e-7 of the peak
    np.testing.assert_allclose(one.dCL, stacked.dCL, rtol=0, atol=1e-5 * np.nanmax(np.abs(one.dCL)), equal_nan=True)
    assert np.all(np.isnan(one.dCL[0, 1, 121:])) and one.n_samples.tolist() == [151, 121]
    assert np.nanmax(one.dCL[0, 0]) > 0.05 and np.nanmin(one.dCL[0, 1]) < -0.05  # case order kept (signs)
    loose = coupled_rom_reference(TERMS, COEF, cases[:1], structure=PAPER_STRUCTURE, ref=REF, rtol=1e-3, atol=1e-6)
    dev = np.max(np.abs(loose.dCL - one.dCL[:, :1])) / np.max(np.abs(one.dCL[:, :1]))
    assert 1e-10 < dev < 1e-2  # the tolerance is passed to solve_ivp


def test_grid_checks_at_their_tolerances() -> None:
    """t[0] within 1e-12 of max(1, t[-1]) counts as 0; a repeated time or a 1e-7 relative jitter of the step
    is not uniform (the tolerance is 1e-9 of the step)."""
    c = gust(n=2001)  # t[-1] = 2 s
    shifted = dataclasses.replace(c, t=c.t + 1.5e-12)  # 1.5e-12 <= 1e-12 * 2 s: accepted as a zero start
    np.testing.assert_allclose(run([shifted]).dCL, run([c]).dCL, rtol=0, atol=1e-12)
    repeated = c.t.copy()
    repeated[5] = repeated[4]
    jittered = c.t + np.r_[0.0, 1e-10 * (-1.0) ** np.arange(c.t.size - 1)]  # 1e-7 of dt = 1 ms
    for t in (repeated, jittered):
        with pytest.raises(ValueError, match=r"^case 0: t must be uniform$"):
            run([dataclasses.replace(c, t=t)])


def test_cases_whose_steps_differ_by_1e7_are_refused() -> None:
    """The cases share one step to 1e-9 relative: 1 ms and 1.0000001 ms are two steps."""
    c = gust(n=101)
    other = dataclasses.replace(c, t=c.t * (1 + 1e-7))
    with pytest.raises(ValueError, match=r"^all cases must share the same dt, got "):
        run([c, other])
