"""The scheduling library (ident.lpv.library) and the selection criteria (ident.lpv.criteria)."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.ident.lpv.criteria import (
    case_errors,
    criterion,
    effective_sample_count,
    integrated_autocorrelation_time,
)
from svgpipe.ident.lpv.library import (
    SCHEDULING_SIGNALS,
    SVG_SIGNALS,
    SvgRecord,
    available_signals,
    library_cases,
    scheduling_signal,
)
from svgpipe.physics.indicial import KUESSNER_3TERM, kuessner_filter
from svgpipe.physics.reference import Reference
from svgpipe.synth.svg_truth import SVG_SCHEDULES, paper_like_svg_truth, svg_angle, synthetic_svg_case


def _record(with_motion: bool = True) -> SvgRecord:
    t = np.arange(0.0, 1.0, 1e-3)
    th = svg_angle(t, SVG_SCHEDULES["fast_step"])
    h = -0.05 * (1 - np.cos(4 * t)) if with_motion else None
    return SvgRecord(t + 0.5, np.zeros((len(t), 2)), th, np.gradient(th, t), h, 0.002 * np.sin(9 * t) if with_motion
                     else None)


def test_candidates_are_the_measured_signals_in_their_units():
    r = _record()
    ref = Reference()
    assert {n: s.unit for n, s in SCHEDULING_SIGNALS.items()} == {
        "z_K(theta_svg)": "rad", "theta_svg": "rad", "theta_svg^2": "rad^2", "sin(theta_svg)": "1",
        "|theta_svg'|": "rad/s", "h": "m", "theta": "rad"}
    z, _ = kuessner_filter(r.t - r.t[0], r.theta_svg, ref)
    np.testing.assert_array_equal(scheduling_signal("z_K(theta_svg)", r), z)  # from rest at the first sample
    z3 = scheduling_signal("z_K(theta_svg)", r, kuessner=KUESSNER_3TERM)
    assert np.max(np.abs(z3 - z)) > 1e-3  # the filter is the one given
    np.testing.assert_array_equal(scheduling_signal("theta_svg^2", r), r.theta_svg**2)
    np.testing.assert_array_equal(scheduling_signal("sin(theta_svg)", r), np.sin(r.theta_svg))
    np.testing.assert_array_equal(scheduling_signal("|theta_svg'|", r), np.abs(r.theta_svg_dot))
    no_rate = SvgRecord(r.t, r.y, r.theta_svg)
    np.testing.assert_allclose(scheduling_signal("|theta_svg'|", no_rate), np.abs(np.gradient(r.theta_svg, r.t)))
    np.testing.assert_array_equal(scheduling_signal("h", r), r.h)
    with pytest.raises(ValueError, match="heave|h"):
        scheduling_signal("h", _record(with_motion=False))
    with pytest.raises(ValueError, match="unknown"):
        scheduling_signal("alpha", r)


def test_available_signals_and_library_cases():
    assert available_signals([_record(), _record()]) == (*SVG_SIGNALS, "h", "theta")
    assert available_signals([_record(), _record(with_motion=False)]) == SVG_SIGNALS
    r = _record()
    (t, P, u, y), = library_cases([r], ("theta_svg", "h"), "z_K(theta_svg)", decimate=4)
    assert t[0] == 0.0 and t[1] == pytest.approx(4e-3) and P.shape == (250, 2) and y.shape == (250, 2)
    np.testing.assert_array_equal(P[:, 1], r.h[::4])
    np.testing.assert_array_equal(u, scheduling_signal("z_K(theta_svg)", r)[::4])  # filtered on the full grid


def test_integrated_autocorrelation_time():
    rng = np.random.default_rng(0)
    white = rng.normal(size=20000)
    assert integrated_autocorrelation_time(white) == pytest.approx(1.0, abs=0.1)
    phi = 0.8
    ar = np.zeros(20000)
    for k in range(1, len(ar)):
        ar[k] = phi * ar[k - 1] + white[k]
    assert integrated_autocorrelation_time(ar) == pytest.approx((1 + phi) / (1 - phi), rel=0.15)
    n_eff = effective_sample_count([np.column_stack([white[:1000], ar[:1000]]), white[1000:3000]])
    # summed over the outputs and cases: 1000 (white) + 1000 / tau_AR + 2000 (white); dropping a column or a
    # case moves it by >= 111
    assert n_eff == pytest.approx(1000 + 1000 / ((1 + phi) / (1 - phi)) + 2000, rel=0.02)


def test_criteria_and_case_errors():
    assert criterion("eq11", 0.01, np.nan, 10, 500.0) == pytest.approx(2 * np.log(0.01) + 20)
    assert criterion("aic-eff", 0.01, np.nan, 10, 500.0) == pytest.approx(500 * np.log(0.01) + 20)
    assert criterion("cv", 0.01, 0.02, 10, 500.0) == pytest.approx(500 * np.log(0.02) + 20)
    assert criterion("eq11-cv", 0.01, 0.02, 10, 500.0) == pytest.approx(2 * np.log(0.02) + 20)
    assert criterion("cv", 0.01, np.nan, 10, 500.0) == np.inf
    with pytest.raises(ValueError, match="criterion"):
        criterion("bic", 0.01, 0.01, 1, 1.0)
    truth = paper_like_svg_truth()
    t = np.arange(0.0, 1.0, 2e-3)
    _, p, u, y = synthetic_svg_case(truth, t, svg_angle(t, SVG_SCHEDULES["slow_ramp"]))
    np.testing.assert_allclose(case_errors(truth, [(t, p, u, y)]), 0.0, atol=1e-20)
    e = case_errors(truth, [(t, p, u, 1.1 * y)])  # yhat = y / 1.1 -> relative error (0.1 / 1.1)^2 per output
    np.testing.assert_allclose(e, (0.1 / 1.1) ** 2, rtol=1e-10)




def test_shippable_keeps_each_arrays_memory_order_and_values():
    """``shippable``'s docstring: a column-major view becomes a Fortran-ordered copy, a row-major one a C-ordered
    copy, a strided 1-D view a contiguous copy; what is None stays None; values unchanged."""
    from svgpipe.ident.lpv.library import _laid_out, shippable

    rng = np.random.default_rng(0)
    t = np.linspace(0.0, 1.0, 30)
    f_view = np.asfortranarray(rng.standard_normal((30, 4)))[:, 0:4:2]  # strides[0] < strides[-1]
    c_view = np.ascontiguousarray(rng.standard_normal((30, 4)))[:, ::2]
    angle = rng.standard_normal(60)[::2]
    assert not (f_view.flags.f_contiguous or c_view.flags.c_contiguous or angle.flags.c_contiguous)
    a, b = shippable([SvgRecord(t, f_view, angle), SvgRecord(t, c_view, angle, h=angle)])
    assert a.y.flags.f_contiguous and not a.y.flags.c_contiguous and np.array_equal(a.y, f_view)
    assert b.y.flags.c_contiguous and np.array_equal(b.y, c_view)
    assert a.theta_svg.flags.c_contiguous and np.array_equal(a.theta_svg, angle) and b.h.flags.c_contiguous
    assert a.theta_svg_dot is None and a.h is None
    assert _laid_out(None) is None and _laid_out(angle).flags.c_contiguous


def test_library_cases_keep_every_sample_by_default():
    t = np.linspace(0.0, 0.5, 101)
    rec = SvgRecord(t, np.zeros((101, 2)), np.deg2rad(30.0) * np.minimum(t / 0.1, 1.0))
    (tt, P, u, y), = library_cases([rec], ("theta_svg",), "theta_svg")
    assert len(tt) == len(P) == len(u) == len(y) == 101
    (tt2, *_), = library_cases([rec], ("theta_svg",), "theta_svg", decimate=2)
    assert len(tt2) == 51


def test_the_angle_candidates_are_the_documented_five_and_motion_follows_when_measured():
    """README ("scheduling signals and the input among z_K(theta_SVG), theta_SVG, theta_SVG^2, sin theta_SVG,
    |theta_SVG'|", and h, theta on a moving wing), in that order."""
    assert SVG_SIGNALS == ("z_K(theta_svg)", "theta_svg", "theta_svg^2", "sin(theta_svg)", "|theta_svg'|")
    t = np.linspace(0.0, 0.1, 11)
    clamped = SvgRecord(t, np.zeros((11, 2)), np.zeros(11))
    moving = SvgRecord(t, np.zeros((11, 2)), np.zeros(11), h=np.zeros(11), theta=np.zeros(11))
    assert available_signals([clamped]) == SVG_SIGNALS
    assert available_signals([moving]) == (*SVG_SIGNALS, "h", "theta")
    assert available_signals([moving, clamped]) == SVG_SIGNALS
