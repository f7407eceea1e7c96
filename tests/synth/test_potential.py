"""The potential-flow truth: Kuessner gust peaks, Theodorsen (Jones) harmonic response, Eq. 1 coupling."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.physics.gust import gust_1cos
from svgpipe.physics.indicial import jones_C
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom_types import CaseForcing
from svgpipe.physics.structure import PAPER_STRUCTURE, structural_accelerations
from svgpipe.synth.potential import PotentialFlowModel, potential_rom

REF = Reference()

# docs/PHYSICS.md [computed]: rigid airfoil, 1-cos gust, EXACT Kuessner: peak C_L / (2 pi w0 / u_inf)
PEAK_RATIOS = {2.0: 0.462, np.pi: 0.546, 5.0: 0.634, 10.0: 0.757, 8 * np.pi: 0.881, 50.0: 0.937, 100.0: 0.968}


def _gust_case(H: float, *, t0: float = 0.0, tail_s: float = 20.0, dt: float = 1e-3) -> CaseForcing:
    T = t0 + (2 * H + tail_s * REF.b) / REF.u_inf
    t = np.arange(int(round(T / dt)) + 1) * dt
    u_g, u_g_dot = gust_1cos(t, amplitude=1.0, H=H, t0=t0, ref=REF)
    return CaseForcing(t=t, u_g=u_g, u_g_dot=u_g_dot)


def test_clamped_gust_peaks_match_exact_kuessner_within_3term_fit_error() -> None:
    model = PotentialFlowModel(lift_slope_factor=1.0)
    H_over_b = list(PEAK_RATIOS)
    cases = [_gust_case(hb * REF.b) for hb in H_over_b]
    res = potential_rom(model, cases, structure=PAPER_STRUCTURE, ref=REF, mode="clamped")
    w0 = 1.0
    errors = []
    for j, hb in enumerate(H_over_b):
        ratio = np.nanmax(res.dCL[0, j]) / (2 * np.pi * w0 / REF.u_inf)
        errors.append(abs(ratio - PEAK_RATIOS[hb]))
        # the moment about mid-chord is the quarter-chord lift times 1/4 chord
        assert np.nanmax(res.dCM[0, j]) == pytest.approx(np.nanmax(res.dCL[0, j]) / 4, rel=1e-9)
    # the 3-term Kuessner fit is within 0.015 of the exact function; the peak ratios then within ~0.01
    assert max(errors) < 0.012, errors


def _harmonic(omega: float, *, pitch: float, heave: float, T: float = 6.0, dt: float = 5e-4) -> CaseForcing:
    t = np.arange(int(round(T / dt)) + 1) * dt
    s, c = np.sin(omega * t), np.cos(omega * t)
    motion = {
        "theta": pitch * s, "theta_dot": pitch * omega * c, "theta_ddot": -pitch * omega**2 * s,
        "h": heave * s, "h_dot": heave * omega * c, "h_ddot": -heave * omega**2 * s,
    }
    z = np.zeros_like(t)
    return CaseForcing(t=t, u_g=z, u_g_dot=z, motion=motion)


def _complex_amplitude(t: np.ndarray, y: np.ndarray, omega: float, t_from: float) -> complex:
    """Least-squares fit y = Re(Y e^{i omega t}) on t >= t_from."""
    m = t >= t_from
    A = np.column_stack([np.cos(omega * t[m]), -np.sin(omega * t[m])])
    re, im = np.linalg.lstsq(A, y[m], rcond=None)[0]
    return complex(re, im)


@pytest.mark.parametrize("k", [0.1, 0.5, 1.0])
def test_prescribed_harmonic_motion_matches_theodorsen_with_jones_C(k: float) -> None:
    eta = 0.9
    tau = REF.b / REF.u_inf
    omega = k / tau
    th0, h0 = 0.01, 0.02 * REF.b
    case = _harmonic(omega, pitch=th0, heave=h0)
    res = potential_rom(PotentialFlowModel(lift_slope_factor=eta), [case], structure=PAPER_STRUCTURE, ref=REF,
                        mode="prescribed")
    C = complex(jones_C(k))
    hb = h0 / REF.b
    # closed form (h up, a = 0): Q = theta - tau h'/b + tau theta'/2; motion ~ sin = Re(-i e^{i omega t})
    Q = -1j * (th0 * (1 + 0.5j * k) - 1j * k * hb)
    CL = eta * 2 * np.pi * C * Q - 1j * np.pi * (1j * k * th0 + k**2 * hb)
    CM = eta * 0.5 * np.pi * C * Q + 1j * 0.5 * np.pi * (0.5j * k * th0 - k**2 * th0 / 8)
    t = case.t
    t_from = t[-1] - 4 * 2 * np.pi / omega if k >= 0.5 else t[-1] - 2 * 2 * np.pi / omega
    got_L = _complex_amplitude(t, res.dCL[0, 0], omega, t_from)
    got_M = _complex_amplitude(t, res.dCM[0, 0], omega, t_from)
    # the slowest Wagner transient e^{-0.0455 s} has decayed to ~1e-4 by the end of the record
    assert abs(got_L - CL) < 2e-3 * abs(CL)
    assert abs(got_M - CM) < 2e-3 * abs(CM)


def test_free_mode_satisfies_eq1_with_its_own_loads() -> None:
    case = _gust_case(np.pi * REF.b / 1.0, t0=0.05, tail_s=40.0, dt=5e-4)
    res = potential_rom(PotentialFlowModel(), [case], structure=PAPER_STRUCTURE, ref=REF, mode="free")
    b = REF.b
    h, th = res.h[0, 0], res.theta[0, 0]
    hd, thd, hdd, thdd = res.h_dot[0, 0], res.theta_dot[0, 0], res.h_ddot[0, 0], res.theta_ddot[0, 0]
    # accelerations returned = Eq. 1 forced by the returned loads (which contain the apparent mass of
    # those same accelerations): the algebraic loop is solved exactly
    a_h, a_t = structural_accelerations(PAPER_STRUCTURE, REF, h / b, th, hd / b, thd, res.dCL[0, 0], res.dCM[0, 0])
    assert np.allclose(a_h * b, hdd, rtol=0, atol=1e-9 * np.max(np.abs(hdd)))
    assert np.allclose(a_t, thdd, rtol=0, atol=1e-9 * np.max(np.abs(thdd)))
    # and the motion is the integral of those accelerations
    t = case.t
    for x, xd in ((h, hd), (hd, hdd), (th, thd), (thd, thdd)):
        num = np.gradient(x, t)[2:-2]
        assert np.max(np.abs(num - xd[2:-2])) < 5e-3 * np.max(np.abs(xd))
    assert np.max(np.abs(res.dCL[0, 0])) > 0.01  # a real response to the 1 m/s gust, not zeros


def test_extra_loads_add_to_the_clamped_output() -> None:
    t = np.arange(501) * 1e-3
    extra = np.column_stack([np.sin(7 * t), 0.1 * np.cos(3 * t)])
    z = np.zeros_like(t)
    res = potential_rom(PotentialFlowModel(), [CaseForcing(t=t, u_g=z, u_g_dot=z, extra_loads=extra)],
                        structure=PAPER_STRUCTURE, ref=REF, mode="clamped")
    assert np.allclose(res.dCL[0, 0], extra[:, 0], atol=1e-14)
    assert np.allclose(res.dCM[0, 0], extra[:, 1], atol=1e-14)
