"""The motion check of mode free against motions with a known answer: Eq. 1 integrated independently (scipy's
adaptive RK45 on the nonlinear Eq. 1, not the check's first-order hold on the linearized one)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp

from svgpipe.ident.signals.motion_check import (
    DEPART_FACTOR,
    DEPART_LIMIT,
    RHO_LIMIT,
    MotionFit,
    departure_warning,
    motion_fit,
    motion_warning,
    noise_std,
)
from svgpipe.physics.reference import Reference
from svgpipe.physics.structure import paper_structure, structural_accelerations
from svgpipe.pipeline.testing import FakeContext
from svgpipe.stages.differentiate import DifferentiateParams, differentiate

REF = Reference(chord=3.54, span=0.708, u_inf=70.0, rho=1.225)
STRUCT = paper_structure()
T = np.arange(0.0, 1.2, 1e-3)


def gust_loads(t: np.ndarray, k: float = 0.4) -> tuple[np.ndarray, np.ndarray]:
    """A 1-cos-like lift and moment pulse (dimensionless) starting at 0.1 s."""
    length = np.pi * REF.b / (k * REF.u_inf)
    s = np.clip((t - 0.1) / (2 * length), 0.0, 1.0)
    pulse = 0.5 * (1 - np.cos(2 * np.pi * s))
    return 0.05 * pulse, -0.01 * pulse


def free_motion(t: np.ndarray, loads: tuple[np.ndarray, np.ndarray], struct=STRUCT, x0=(0.0, 0.0)):
    """(h, theta, h', theta') of the nonlinear Eq. 1 under the loads (linear between samples), from rest at x0."""
    def rhs(tt, x):
        dcl, dcm = (np.interp(tt, t, v) for v in loads)
        ah, at = structural_accelerations(struct, REF, x[0], x[1], x[2], x[3], dcl, dcm, nonlinear=True)
        return [x[2], x[3], float(ah), float(at)]

    sol = solve_ivp(rhs, (t[0], t[-1]), [x0[0], x0[1], 0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-13, max_step=2e-3)
    hb, th, hbd, thd = sol.y
    return hb * REF.b, th, hbd * REF.b, thd


def columns(t, loads, motion) -> dict[str, np.ndarray]:
    h, th, hd, thd = motion
    return {"h": h, "theta": th, "h_dot": hd, "theta_dot": thd, "dCL": loads[0], "dCM": loads[1]}


@pytest.mark.parametrize("k", [0.1, 0.4, 2.0])
def test_a_free_wing_follows_eq1(k):
    loads = gust_loads(T, k)
    fit = motion_fit("c", T, columns(T, loads, free_motion(T, loads)), STRUCT, REF)
    assert max(fit.rho_h, fit.rho_theta) < 1e-3, fit
    assert fit.follows


def test_a_non_uniform_time_base():
    t = np.sort(np.concatenate([T, T[:-1] + 0.37e-3 * (np.arange(len(T) - 1) % 3 == 0)]))
    t = np.unique(np.round(t, 9))
    loads = gust_loads(t)
    fit = motion_fit("c", t, columns(t, loads, free_motion(t, loads)), STRUCT, REF)
    assert max(fit.rho_h, fit.rho_theta) < 1e-3, fit


@pytest.mark.parametrize("sigma", [0.0, 1e-4, 2e-3])
def test_noise_std_of_white_noise_on_a_smooth_signal(sigma):
    x = gust_loads(T, 0.4)[0] + sigma * np.random.default_rng(1).standard_normal(len(T))
    assert noise_std(x) == pytest.approx(sigma, rel=0.1, abs=1e-7)


def test_a_static_deflection_under_the_steady_loads_is_no_misfit():
    """The wing sits deflected under C_L^0, C_M^0 (which the deltas do not carry): the fitted constant load takes it."""
    steady = (0.3, 0.02)
    loads = gust_loads(T)
    total = (loads[0] + steady[0], loads[1] + steady[1])
    settle = np.arange(0.0, 30.0, 1e-3)  # the static deflection: Eq. 1 settled under the steady loads
    h0, th0, *_ = free_motion(settle, (np.full(len(settle), steady[0]), np.full(len(settle), steady[1])))
    motion = free_motion(T, total, x0=(h0[-1] / REF.b, th0[-1]))
    assert abs(th0[-1]) > 1e-4  # a real deflection
    fit = motion_fit("c", T, columns(T, loads, motion), STRUCT, REF)
    assert max(fit.rho_h, fit.rho_theta) < 0.01, fit


def test_noisy_loads_are_filtered_as_the_structure_filters_them():
    loads = gust_loads(T)
    motion = free_motion(T, loads)  # the wing moved under the true loads; the measured ones carry white noise
    rng = np.random.default_rng(0)
    noisy = (loads[0] + 2e-3 * rng.standard_normal(len(T)), loads[1] + 2e-3 * rng.standard_normal(len(T)))
    fit = motion_fit("c", T, columns(T, noisy, motion), STRUCT, REF)
    assert fit.follows and fit.rho_h < 0.1, fit  # the pitch response is small: the noise's part of it is large
    assert fit.rho_theta > RHO_LIMIT and fit.excess_theta < 2.0, fit  # ... and said so: the excess over noise ~1
    clean = motion_fit("c", T, columns(T, loads, motion), STRUCT, REF)
    assert np.isinf(clean.excess_theta) and clean.rho_theta < 1e-3  # the noise estimate of clean loads: 0


def test_a_prescribed_motion_does_not_follow_eq1():
    loads = gust_loads(T)
    w = 2 * np.pi * 3.0
    motion = (0.01 * np.sin(w * T), 0.02 * np.sin(w * T), 0.01 * w * np.cos(w * T), 0.02 * w * np.cos(w * T))
    fit = motion_fit("driven", T, columns(T, loads, motion), STRUCT, REF)
    assert min(fit.rho_h, fit.rho_theta) > 0.9, fit
    assert not fit.follows


def test_no_motion_is_infinitely_off_and_said_so():
    loads = gust_loads(T)
    zero = np.zeros(len(T))
    fit = motion_fit("clamped", T, columns(T, loads, (zero, zero, zero, zero)), STRUCT, REF)
    assert np.isinf(fit.rho_h) and np.isinf(fit.rho_theta)
    assert json.dumps(fit.to_dict()) == '{"rho_h": "inf", "rho_theta": "inf", "excess_h": "inf", "excess_theta": "inf"}'
    assert "no motion at all" in motion_warning([fit])


def test_a_structure_that_is_not_the_datas_is_flagged():
    loads = gust_loads(T, 2.0)
    motion = free_motion(T, loads, struct=replace(STRUCT, omega_theta=STRUCT.omega_theta * 1.3,
                                                  omega_h=STRUCT.omega_h * 1.3))
    fit = motion_fit("c", T, columns(T, loads, motion), STRUCT, REF)
    assert not fit.follows, fit


@pytest.mark.parametrize(("k", "error"), [(0.1, 0.05), (0.4, 0.05), (2.0, 0.02), (2.0, 0.05)])
def test_a_structure_a_few_per_cent_off_the_datas_is_said_to_depart(k, error):
    """The data's pitch frequency 2-5 % above the configured one (clean loads): the motion follows Eq. 1 (rho below
    the limit) but departs from it far beyond the noise, and the warning names the case."""
    loads = gust_loads(T, k)
    motion = free_motion(T, loads, struct=replace(STRUCT, omega_theta=STRUCT.omega_theta * (1 + error)))
    fit = motion_fit("c", T, columns(T, loads, motion), STRUCT, REF)
    assert fit.follows and fit.departs, fit
    assert DEPART_LIMIT < fit.rho_theta < RHO_LIMIT and fit.excess_theta > DEPART_FACTOR
    assert "1 of 1 cases departs" in departure_warning([fit]) and "c (h " in departure_warning([fit])
    assert motion_warning([fit]) is None


@pytest.mark.parametrize("sigma", [0.0, 2e-3])
@pytest.mark.parametrize("k", [0.1, 0.4, 2.0])
def test_the_right_structure_does_not_depart_clean_or_noisy(k, sigma):
    loads = gust_loads(T, k)
    motion = free_motion(T, loads)
    rng = np.random.default_rng(0)
    noisy = (loads[0] + sigma * rng.standard_normal(len(T)), loads[1] + sigma * rng.standard_normal(len(T)))
    fit = motion_fit("c", T, columns(T, noisy, motion), STRUCT, REF)
    assert fit.follows and not fit.departs, fit
    assert departure_warning([fit]) is None


def test_the_departure_grade_and_its_warning():
    assert MotionFit("a", 0.01, DEPART_LIMIT * 1.01, excess_theta=DEPART_FACTOR * 1.01).departs
    assert not MotionFit("a", 0.01, DEPART_LIMIT * 0.99, excess_theta=1e3).departs  # small
    assert not MotionFit("a", 0.01, 0.3, excess_theta=DEPART_FACTOR * 0.99).departs  # the noise's
    assert not MotionFit("a", 0.01, RHO_LIMIT * 1.1, excess_theta=1e3).departs  # worse: does not follow at all
    assert not MotionFit("n", float("nan"), float("nan")).departs
    fits = [MotionFit(f"c{i}", 0.01, 0.1 + 0.01 * i, excess_theta=50.0) for i in range(5)] + [MotionFit("ok", 0, 0)]
    text = departure_warning(fits)
    assert "5 of 6 cases" in text and text.index("c4 (") < text.index("c3 (") and "(2 more)" in text
    assert "structure section" in text


def test_the_limit_and_the_warning():
    ok, bad = MotionFit("a", 0.1, RHO_LIMIT), MotionFit("b", 0.1, RHO_LIMIT * 1.01)
    assert ok.follows and not bad.follows
    assert motion_warning([ok]) is None
    text = motion_warning([ok, bad])
    assert "1 of 2 cases" in text and "b (h 0.1, theta 0.51)" in text and "structure.mode" in text
    unknown = MotionFit("n", float("nan"), float("nan"))  # non-finite samples: not judged, not warned of
    assert unknown.follows and unknown.to_dict()["rho_h"] is None
    assert MotionFit("q", 0.9, 0.1, excess_h=2.9).follows  # above the limit but within 3x the noise's residual
    assert not MotionFit("q", 0.9, 0.1, excess_h=3.1).follows


def _deltas(motion, loads) -> pd.DataFrame:
    h, th, _, _ = motion
    return pd.DataFrame({"case_id": "g", "t": T, "CL": loads[0], "CM": loads[1], "dCL": loads[0], "dCM": loads[1],
                         "h": h, "theta": th, "theta_svg": 0.0, "u_g": 0.0, "u_g_dot": 0.0})


@pytest.mark.parametrize("mode", ["free", "prescribed"])
def test_the_differentiate_stage_checks_mode_free_only(mode):
    loads = gust_loads(T)
    w = 2 * np.pi * 3.0
    driven = (0.01 * np.sin(w * T), 0.02 * np.sin(w * T), None, None)
    ctx = FakeContext({"structure": {"mode": mode}})
    out = differentiate({"deltas": _deltas(driven, loads)}, DifferentiateParams(), ctx)
    record = out["differentiate.json"]
    json.dumps(record, allow_nan=False)  # what the store writes
    if mode == "free":
        assert record["motion_check"]["follows"] is False
        assert [w for w in ctx.warnings if "does not follow the structure's Eq. 1" in w]
    else:
        assert "motion_check" not in record and not ctx.warnings


def test_the_differentiate_stage_passes_a_free_wing():
    loads = gust_loads(T)
    ctx = FakeContext({"structure": {"mode": "free"}})
    out = differentiate({"deltas": _deltas(free_motion(T, loads), loads)}, DifferentiateParams(), ctx)
    check = out["differentiate.json"]["motion_check"]
    assert check["follows"] and check["cases"]["g"]["rho_theta"] < 0.01 and not ctx.warnings
    assert check["departs"] == []


def test_the_differentiate_stage_warns_of_a_structure_a_few_per_cent_off():
    loads = gust_loads(T, 2.0)
    motion = free_motion(T, loads, struct=replace(STRUCT, omega_theta=STRUCT.omega_theta * 1.05))
    ctx = FakeContext({"structure": {"mode": "free"}})
    check = differentiate({"deltas": _deltas(motion, loads)}, DifferentiateParams(), ctx)["differentiate.json"][
        "motion_check"]
    assert check["follows"] and check["departs"] == ["g"] and check["depart_limit"] == DEPART_LIMIT
    assert len(ctx.warnings) == 1 and "departs from the structure's Eq. 1" in ctx.warnings[0]


def test_cases_simulated_together_give_each_case_its_own_figures():
    """motion_fits batches the cases of one time step (zero-padded to the longest); each case's figures equal its
    own motion_fit, in the given order, whatever the lengths, a non-uniform case and one not judged among them."""
    from svgpipe.ident.signals.motion_check import motion_fits

    rng = np.random.default_rng(3)
    cases = []
    for i, (n, k) in enumerate(((1200, 0.4), (700, 2.0), (950, 0.1))):
        t = T[:n]
        loads = gust_loads(t, k)
        noisy = (loads[0] + 1e-3 * rng.standard_normal(n), loads[1])
        cases.append((f"u{i}", t, columns(t, noisy, free_motion(t, loads))))
    t = np.unique(np.round(np.concatenate([T[:400], T[:399] + 0.4e-3]), 9))
    loads = gust_loads(t)
    cases.insert(1, ("nonuniform", t, columns(t, loads, free_motion(t, loads))))
    bad = columns(T[:300], gust_loads(T[:300]), free_motion(T[:300], gust_loads(T[:300])))
    bad["dCL"] = bad["dCL"].copy()
    bad["dCL"][5] = np.nan
    cases.append(("nan", T[:300], bad))
    together = motion_fits(cases, STRUCT, REF)
    alone = [motion_fit(cid, t, c, STRUCT, REF) for cid, t, c in cases]
    assert [f.case_id for f in together] == [c[0] for c in cases]
    for a, b in zip(together, alone, strict=True):
        for key in ("rho_h", "rho_theta", "excess_h", "excess_theta"):
            va, vb = getattr(a, key), getattr(b, key)
            assert (np.isnan(va) and np.isnan(vb)) or va == pytest.approx(vb, rel=1e-12, abs=1e-15), (a, b)
    assert np.isnan(together[-1].rho_h) and together[-1].follows


def test_the_documented_limits_and_their_boundaries():
    """README "Your own data": 0.5 and 3x the noise's part; the milder grade 0.05 and 10x. At a limit exactly, a case
    is still within it (the limits are strict)."""
    import dataclasses

    from svgpipe.ident.signals.motion_check import NOISE_FACTOR

    assert (RHO_LIMIT, NOISE_FACTOR, DEPART_LIMIT, DEPART_FACTOR) == (0.5, 3.0, 0.05, 10.0)
    assert MotionFit("q", 0.9, 0.1, excess_h=NOISE_FACTOR).follows
    assert MotionFit("q", 0.1, 0.9, excess_theta=NOISE_FACTOR).follows
    assert not MotionFit("q", 0.1, 0.9, excess_theta=NOISE_FACTOR * 1.001).follows
    assert not MotionFit("q", DEPART_LIMIT, 0.0, excess_h=50.0).departs
    assert not MotionFit("q", 0.2, 0.0, excess_h=DEPART_FACTOR).departs
    assert MotionFit("q", 0.2, 0.0, excess_h=DEPART_FACTOR * 1.001).departs
    with pytest.raises(dataclasses.FrozenInstanceError):
        MotionFit("q", 0.1, 0.1).rho_h = 0.0  # type: ignore[misc]


def test_the_relative_residual_is_relative_to_the_excursion_from_the_first_sample():
    import warnings

    from svgpipe.ident.signals.motion_check import _relative

    rng = np.random.default_rng(2)
    measured = np.column_stack([5.0 + 0.1 * rng.standard_normal(40), np.full(40, 0.3)])  # theta does not move
    excursion = np.linalg.norm(measured[:, 0] - measured[0, 0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no division by zero
        rho = _relative(measured, np.array([0.02, 0.0]))
        still = _relative(measured, np.array([0.02, 1e-3]))
    assert rho[0] == pytest.approx(0.02 / excursion, rel=1e-12) and rho[1] == 0.0  # no motion, no residual
    assert np.isinf(still[1])  # no motion, some residual


@pytest.mark.parametrize("n", [0, 1, 2])
def test_the_noise_of_fewer_than_three_samples_is_zero(n):
    assert noise_std(np.arange(float(n))) == 0.0


def test_the_noise_estimate_is_its_formula():
    """1.4826 MAD(second differences) / sqrt(6): white noise's second difference has variance 6 sigma^2."""
    x = np.cumsum(np.random.default_rng(8).standard_normal(500)) * 1e-3 + 0.3
    d2 = np.diff(x, 2)
    assert noise_std(x) == pytest.approx(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0), rel=1e-12)


def test_the_noise_of_each_load_drives_the_wing_through_its_own_channel():
    """White noise on dC_L only (dC_M clean): the residual of h is what that lift noise explains (excess ~1). Fed
    through the moment channel instead, the noise's heave part would be far smaller and the excess large."""
    loads = gust_loads(T)
    motion = free_motion(T, loads)
    noisy = (loads[0] + 2e-3 * np.random.default_rng(5).standard_normal(len(T)), loads[1])
    fit = motion_fit("c", T, columns(T, noisy, motion), STRUCT, REF)
    assert 0.3 < fit.excess_h < 3.0, fit


def test_a_case_that_starts_in_motion_starts_from_its_first_sample():
    """A record cut in the middle of the response: the simulation starts from the measured state at its FIRST
    sample (h/b, theta, h'/b, theta'), so the free wing still follows Eq. 1 to round-off."""
    t_long = np.arange(0.0, 1.6, 1e-3)
    loads = gust_loads(t_long, 2.0)
    motion = free_motion(t_long, loads)
    cut = slice(150, None)  # mid-gust: the wing is moving
    t = t_long[cut] - t_long[150]
    fit = motion_fit("cut", t, columns(t, tuple(v[cut] for v in loads), tuple(m[cut] for m in motion)), STRUCT, REF)
    assert abs(motion[2][150]) > 1e-4 and max(fit.rho_h, fit.rho_theta) < 1e-3, fit


def test_each_degree_of_freedom_has_its_own_excess():
    """Heave free, pitch driven (a prescribed oscillation), noisy loads: theta's excess over the noise is far above
    h's (h is off only through the constant loads fitted to both degrees of freedom together: 8.7 against 63)."""
    loads = gust_loads(T)
    h, _, hd, _ = free_motion(T, loads)
    theta = 0.01 * np.sin(2 * np.pi * 4.0 * T) ** 2  # from rest
    rng = np.random.default_rng(6)
    noisy = (loads[0] + 2e-3 * rng.standard_normal(len(T)), loads[1] + 2e-3 * rng.standard_normal(len(T)))
    fit = motion_fit("c", T, columns(T, noisy, (h, theta, hd, np.gradient(theta, T))), STRUCT, REF)
    assert fit.excess_theta > 5.0 * fit.excess_h and fit.rho_theta > 2.0 * fit.rho_h, fit
