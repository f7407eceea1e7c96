"""The admissible region of the grid's candidates against its definition typed in (issue 33; mutmut survivors of
``svgpipe.ident.sindy.admissibility``).

Module docstring: ``rate = min(pi / dt, 25 r_max)``, r_max the fastest rate of the plant without aerodynamics,
``growth = max(0, its spectral abscissa) + 1e-6 rate``. For a clamped wing (no motion states) the plant without
aerodynamics is the Wagner and Kuessner filters alone, whose poles are ``-2 U b_i / c`` (b_i the filters' rates in
reduced time s = 2 U t / c): r_max = 2 U max(b_i) / c, every pole real and negative. The ROM options (``mode``,
``wagner``, ``kuessner``) must reach the linear ROM: a faster filter moves r_max.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import Phase, given, settings
from hypothesis import strategies as st

from svgpipe.ident.sindy.admissibility import pole_bounds, pole_summary
from svgpipe.ident.sindy.library import library_terms
from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES, IndicialFunction
from svgpipe.physics.reference import Reference
from svgpipe.physics.structure import PAPER_STRUCTURE

NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)  # a failure reported at once: mutmut runs these per mutant

TERMS = library_terms()
REF = Reference()


def _typed_in(dt: float, wagner=WAGNER_JONES, kuessner=KUESSNER_SEARS_SPARKS, ref=REF) -> tuple[float, float, float]:
    physical = 2 * ref.u_inf * max(*wagner.rates, *kuessner.rates) / ref.chord
    rate = min(np.pi / dt, 25.0 * physical)
    return physical, rate, 0.0 + 1e-6 * rate


@settings(max_examples=15, deadline=None, phases=NO_SHRINK)
@given(log_dt=st.floats(-5, -1), u=st.floats(20, 120), chord=st.floats(0.5, 5))
def test_the_clamped_bounds_are_the_typed_in_definition(log_dt, u, chord):
    """Any time step (Nyquist or 25 r_max the binding one), any speed and chord."""
    dt, ref = 10.0**log_dt, Reference(chord=chord, u_inf=u)
    b = pole_bounds(TERMS, {"mode": "clamped"}, PAPER_STRUCTURE, ref, dt)
    physical, rate, growth = _typed_in(dt, ref=ref)
    assert b.physical == pytest.approx(physical, rel=1e-9)
    assert b.nyquist == pytest.approx(np.pi / dt, rel=1e-12)
    assert b.rate == pytest.approx(rate, rel=1e-9)
    assert b.growth == pytest.approx(growth, rel=1e-9)


def test_the_rom_options_reach_the_linear_rom():
    dt = 1e-4  # 25 r_max binds
    fast_w = IndicialFunction("w", (0.165, 0.335), (0.0455, 3.0))
    fast_k = IndicialFunction("k", (0.5, 0.5), (0.13, 4.0))
    for rom, want in (({"mode": "clamped", "wagner": fast_w}, _typed_in(dt, wagner=fast_w)),
                      ({"mode": "clamped", "kuessner": fast_k}, _typed_in(dt, kuessner=fast_k)),
                      ({"mode": "clamped", "other": 1}, _typed_in(dt))):
        b = pole_bounds(TERMS, rom, PAPER_STRUCTURE, REF, dt)
        assert (b.physical, b.rate, b.growth) == pytest.approx(want, rel=1e-9)
        growth, fastest = pole_summary(TERMS, np.zeros((2, len(TERMS))), rom, PAPER_STRUCTURE, REF)
        assert fastest[0] == pytest.approx(want[0], rel=1e-9)  # the filters' fastest pole, 2 U b / c
        assert growth[0] == pytest.approx(0.0, abs=1e-9)  # the clamped motion states: zero eigenvalues
    free = pole_bounds(TERMS, {"mode": "free"}, PAPER_STRUCTURE, REF, dt)
    assert free.physical > 3 * _typed_in(dt)[0]  # the pitch mode (134 1/s) is faster than the filters
    g, f = pole_summary(TERMS, np.zeros((2, len(TERMS))), {"mode": "free"}, PAPER_STRUCTURE, REF)
    assert f[0] == pytest.approx(free.physical, rel=1e-9) and g[0] <= 1e-12


def test_the_bounds_are_a_frozen_record_with_named_fields():
    b = pole_bounds(TERMS, {"mode": "clamped"}, PAPER_STRUCTURE, REF, 1e-3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.rate = 1.0  # type: ignore[misc]
    assert b.as_dict() == {"max_growth_rate": b.growth, "max_pole_rate": b.rate, "nyquist_rate": b.nyquist,
                           "fastest_physical_rate": b.physical}


def test_a_pole_on_the_bound_is_admissible_and_the_next_float_is_not():
    from svgpipe.ident.sindy.admissibility import REASONS, reasons

    b = pole_bounds(TERMS, {"mode": "clamped"}, PAPER_STRUCTURE, REF, 1e-3)
    up = np.nextafter
    growth = np.array([b.growth, up(b.growth, np.inf), 0.0, 0.0, up(b.growth, np.inf), np.nan, -1.0])
    fastest = np.array([b.rate, 0.0, b.rate, up(b.rate, np.inf), up(b.rate, np.inf), 1.0, np.nan])
    assert [REASONS[r] for r in reasons(growth, fastest, b)] == ["", "rhp-pole", "", "fast-pole", "rhp-pole",
                                                                 "rhp-pole", "fast-pole"]


@settings(max_examples=20, deadline=None, phases=NO_SHRINK)
@given(ok=st.lists(st.booleans(), min_size=1, max_size=6), n_t=st.lists(st.integers(1, 5), min_size=1, max_size=3),
       stops=st.booleans())
def test_only_the_admissible_models_are_run_and_scattered_back(ok, n_t, stops):
    from svgpipe.ident.sindy.admissibility import run_admitted

    ok = np.array(ok)
    coef = np.arange(len(ok) * 2 * 3, dtype=float).reshape(len(ok), 2, 3)
    calls = []

    def run(c, index):  # each model's history: its first coefficient, per case and state
        calls.append((c.copy(), None if index is None else list(index)))
        xhat = [np.broadcast_to(c[:, 0, 0][:, None, None] + k, (len(c), n, 2)).copy() for k, n in enumerate(n_t)]
        diverged = np.zeros((len(c), len(n_t)), dtype=bool)
        diverged[:, 0] = c[:, 0, 0] > 20
        return (xhat, diverged, np.full(len(c), 7)) if stops else (xhat, diverged)

    out = run_admitted(ok, coef, n_t, run)
    assert len(calls) == (1 if ok.any() else 0)  # nothing to run when no model is admissible
    if ok.all():
        assert calls[0][1] is None and len(out) == (3 if stops else 2)
        return
    keep = list(np.flatnonzero(ok))
    if keep:
        np.testing.assert_array_equal(calls[0][0], coef[ok])
        assert calls[0][1] == keep
    xhat, diverged, stopped = out
    for k, n in enumerate(n_t):
        assert xhat[k].shape == (len(ok), n, 2)
        want = np.broadcast_to(coef[ok, 0, 0][:, None, None] + k, (len(keep), n, 2))
        np.testing.assert_array_equal(xhat[k][ok], want)
        assert np.isnan(xhat[k][~ok]).all()
    assert diverged[~ok].all() and (stopped[~ok] == 0).all()
    np.testing.assert_array_equal(diverged[ok, 0], coef[ok, 0, 0] > 20)
    assert not diverged[ok, 1:].any()
    np.testing.assert_array_equal(stopped[ok], 7 if stops else 0)
