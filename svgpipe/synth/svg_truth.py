"""The synthetic SVG truth: a paper-like 2-state LPV model (Eq. 18) and the SVG rotation schedules.

Used by ``svgpipe synth`` for the SVG cases, and by tests and benchmarks as a known answer. The LPV
model's scheduling parameter and input are p = u = theta_SVG * h_Kuessner (rad), its outputs the
residual [dC_L, dC_M]; t in s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from svgpipe.physics.indicial import kuessner_filter
from svgpipe.physics.lpv import LpvModel, simulate_lpv
from svgpipe.physics.reference import Reference

#: b / u_inf of the paper's section (b = 1.77 m, u_inf = 70 m/s): one convective time, in s.
CONVECTIVE_TIME = 1.77 / 70.0


def paper_like_svg_truth(
    *,
    lift_gain: float = 0.27,
    moment_gain: float = -0.05,
    T1: float = 5.0 * CONVECTIVE_TIME,
    T2: float = 1.5 * CONVECTIVE_TIME,
    p0: float = np.deg2rad(20.0),
    lift_adverse: float = 0.4,
    moment_adverse: float = -0.08,
    pole_shift: tuple[float, float] = (-0.2, 0.3),
) -> LpvModel:
    """A 2-state Eq.-18 truth for synthetic SVG data (p = u = Kuessner-filtered theta_SVG, rad; t in s).

    Frozen at p, with T1(p) = T1 / (1 + c1 p), T2(p) = T2 / (1 + c2 p) (``pole_shift`` = (c1, c2), 1/rad):
        G_i(s) = -K_i / (1 + T1(p) s) + A_i(p) s / (1 + T2(p) s),   A_i(p) = a_i (p - p0) T2(p),
    i = L (lift), M (moment), realized as x1' = (u - x1)/T1(p), x2' = (u - x2)/T2(p),
    y_i = -K_i x1 + a_i (p - p0) (u - x2), which is affine in p as Eq. 18 requires.
    Numerator of G_i: A T1 s^2 + (A - K T2) s - K; the product of its roots is -K/(A T1), the sum
    (K T2 - A)/(A T1). So one zero is in the right half-plane iff A K > 0, i.e. iff sign(a_i)(p - p0) K_i > 0;
    for A K < 0 both zeros are in the left half-plane, and A = 0 leaves one zero at -1/T2(p). With
    a_i K_i > 0 both outputs are minimum phase for p < p0 and non-minimum phase for p > p0, where the step
    response first moves the "wrong" way (adverse lift rise) before settling at -K_i per rad.

    Defaults: fully deployed (theta = pi/2) steady dC_L = -K_L pi/2 = -0.42, dC_M = -K_M pi/2 = +0.079;
    T1 = 5 b/u_inf = 0.126 s, T2 = 1.5 b/u_inf = 0.038 s at p = 0; RHP zeros for p > p0 = 20 deg. A fast
    (10 ms) 0 -> 90 deg deployment, Kuessner-filtered, gives an adverse lift peak of about +0.03 some 40 ms later.
    """
    c1, c2 = pole_shift
    K = np.array([lift_gain, moment_gain])
    a = np.array([lift_adverse, moment_adverse])
    A0 = np.diag([-1.0 / T1, -1.0 / T2])
    A1 = np.diag([-c1 / T1, -c2 / T2])
    B0 = np.array([[1.0 / T1], [1.0 / T2]])
    B1 = np.array([[c1 / T1], [c2 / T2]])
    # y_i = -K_i x1 - a_i (p - p0) x2 + a_i (p - p0) u
    C0 = np.column_stack([-K, a * p0])
    C1 = np.column_stack([np.zeros(2), -a])
    D0 = (-a * p0).reshape(2, 1)
    D1 = a.reshape(2, 1)
    return LpvModel(A0, A1, B0, B1, C0, C1, D0, D1)


#: SVG rotation schedules theta_SVG(t) as (t in s, angle in deg) knots, linear in between: a slow ramp
#: 0 -> 90 -> 0 deg, a fast (10 ms) step up and back, and three other amplitudes / rates.
SVG_SCHEDULES: dict[str, tuple[tuple[float, float], ...]] = {
    "slow_ramp": ((0.0, 0.0), (0.1, 0.0), (0.7, 90.0), (1.0, 90.0), (1.6, 0.0), (2.0, 0.0)),
    "fast_step": ((0.0, 0.0), (0.1, 0.0), (0.11, 90.0), (1.0, 90.0), (1.01, 0.0), (2.0, 0.0)),
    "mid_45": ((0.0, 0.0), (0.1, 0.0), (0.3, 45.0), (1.2, 45.0), (1.5, 0.0), (2.0, 0.0)),
    "step60_slow_retract": ((0.0, 0.0), (0.1, 0.0), (0.12, 60.0), (0.8, 60.0), (1.6, 0.0), (2.0, 0.0)),
    "small_steps": (
        (0.0, 0.0), (0.1, 0.0), (0.11, 25.0), (0.6, 25.0), (0.61, 0.0), (1.1, 0.0),
        (1.11, 15.0), (1.5, 15.0), (1.51, 0.0), (2.0, 0.0),
    ),
}


def svg_angle(t: np.ndarray, knots: Sequence[tuple[float, float]]) -> np.ndarray:
    """theta_SVG(t) in rad from (t in s, angle in deg) knots, linear in between, constant outside."""
    tk, ak = (np.asarray(v, dtype=float) for v in zip(*knots, strict=True))
    return np.deg2rad(np.interp(np.asarray(t, dtype=float), tk, ak))


def synthetic_svg_case(
    model: LpvModel,
    t: np.ndarray,
    theta_svg: np.ndarray,
    *,
    u_inf: float = 70.0,
    b: float = 1.77,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, p, u, y) of the LPV model driven by p = u = theta_SVG * h_Kuessner (rad), from rest.

    The Kuessner filter is the exact Sears-Sparks filter of ``physics.indicial`` (t in s, s = u_inf t / b).
    """
    ref = Reference(chord=2.0 * b, u_inf=u_inf)
    t = np.asarray(t, dtype=float)
    p, _ = kuessner_filter(t, np.asarray(theta_svg, dtype=float), ref)
    y, _ = simulate_lpv(model, t, p, p)
    return t, p, p.copy(), y
