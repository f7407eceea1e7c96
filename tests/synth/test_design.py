"""The case design: paper Table 4 gust cases and the SVG schedules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from svgpipe.synth.design import PAPER_K, SvgSchedule, design_by_name, paper_design, reduced_design, smoothstep

B, U_INF = 1.77, 70.0
TABLE4_H = (111, 55.6, 27.8, 13.9, 9.27, 6.95, 5.56, 2.78)  # m, as printed (3 significant digits)


def test_gust_cases_are_table4_with_both_signs() -> None:
    d = paper_design()
    assert sorted((c.k, c.sign) for c in d.gust) == sorted((k, s) for k in PAPER_K for s in (1, -1))
    for case in d.gust:
        assert case.amplitude == 7.62  # A_g, EASA CS 25.345 approach gust (docs/PHYSICS.md section 4)
        assert case.gust_t0 > 0
        H_printed = TABLE4_H[PAPER_K.index(case.k)]
        assert case.H(B) == pytest.approx(H_printed, rel=5e-3)  # Table 4 rounds H
        assert case.duration(B, U_INF) == pytest.approx(case.gust_t0 + 2 * math.pi * B / case.k / U_INF + 1.0)
    assert len({c.case_id for c in d.cases}) == len(d.cases)


def test_svg_schedules_cover_slow_ramp_fast_step_and_two_more() -> None:
    d = paper_design()
    kinds = {(c.schedule.kind, c.schedule.peak_deg) for c in d.svg}
    assert ("ramp", 90.0) in kinds and ("step", 90.0) in kinds
    assert len(d.svg) >= 4
    for case in d.svg:
        s = case.schedule
        assert 1.5 <= case.duration(B, U_INF) <= 2.5
        t = np.linspace(0.0, case.duration(B, U_INF), 20001)
        angle, rate = s.angle(t)
        assert angle[0] == 0.0 and angle[-1] == 0.0
        assert angle.max() == pytest.approx(s.peak_deg)
        assert np.all(angle >= -1e-12) and np.all(angle <= s.peak_deg + 1e-12)
        # the derivative is finite and equals the numerical derivative of the angle
        num = np.gradient(angle, t)
        assert np.max(np.abs(rate - num)) < 1e-3 * np.max(np.abs(rate))


def test_smoothstep_endpoints_and_derivatives() -> None:
    x = np.linspace(-0.5, 1.5, 4001)
    s, ds, dds = smoothstep(x)
    assert s[0] == 0.0 and s[-1] == 1.0
    inner = (x > 0.01) & (x < 0.99)
    assert np.allclose(np.gradient(s, x)[inner], ds[inner], atol=1e-5)
    assert np.allclose(np.gradient(ds, x)[inner], dds[inner], atol=1e-4)
    # C2 at the joints: first and second derivative vanish at 0 and 1
    assert smoothstep(np.array([0.0, 1.0]))[1].tolist() == [0.0, 0.0]
    assert smoothstep(np.array([0.0, 1.0]))[2].tolist() == [0.0, 0.0]


def test_fast_step_is_smoothed() -> None:
    s = SvgSchedule("step", 90.0, t_on=0.1, rise=0.02, hold=0.5, fall=0.02)
    t = np.linspace(0, 1, 100001)
    _, rate = s.angle(t)
    # peak rate of a quintic smoothstep is 15/8 * amplitude / rise
    assert np.max(rate) == pytest.approx(15 / 8 * 90 / 0.02, rel=1e-6)


def test_reduced_design_and_names() -> None:
    r = reduced_design()
    assert 1 <= len(r.gust) <= 3 and len(r.svg) >= 1 and len(r.steady) == 1
    assert design_by_name("reduced") == r
    assert design_by_name("full") == paper_design()
    with pytest.raises(ValueError, match="unknown design"):
        design_by_name("huge")
