"""Potential-flow loads of a wing section coupled with Eq. 1: the ``potential`` synthetic truth.

Theodorsen / Lee, Price & Wong (1999) form with the elastic axis at mid-chord (a = 0) and C_M
about it, written here for the paper's conventions (h positive UP, theta nose-up, C_M nose-up).
With tau = b / u_inf (s) and Q = theta - tau h'/b + tau theta'/2 (downwash at 3/4 chord over
u_inf, ' = d/dt):

    dC_L = eta 2 pi (W[Q] + K[u_g/u_inf]) + pi (tau theta' - tau^2 h''/b)
    dC_M = eta pi/2 (W[Q] + K[u_g/u_inf]) - pi/2 (tau theta'/2 + tau^2 theta''/8)

W and K are the Duhamel integrals with the Wagner and Kuessner indicial functions (defaults:
R.T. Jones' Wagner, the 3-term Kuessner fit of PHYSICS.md, so the library's 2-term Kuessner
is NOT exact), realised as exact linear filter states. ``eta`` is a viscous lift-slope factor on
the circulatory parts (apparent mass unchanged). Extra loads (an LPV SVG model's output) are
added and force Eq. 1 as well. The apparent-mass terms put h''/b and theta'' into the loads that
drive Eq. 1: since Eq. 1 is affine in the loads, that algebraic loop is solved exactly per
evaluation.

No library has this coupled model, so it is written here and integrated with scipy's
``solve_ivp`` (DOP853, tight tolerances); it generates data once, speed is secondary.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from svgpipe.physics.indicial import KUESSNER_3TERM, WAGNER_JONES, IndicialFunction
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom_types import CaseForcing, RomResult
from svgpipe.physics.structure import Structure, structural_accelerations

__all__ = ["PotentialFlowModel", "potential_rom"]

_MOTION_KEYS = ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")
_UNIT_L = np.array([0.0, 1.0, 0.0])
_UNIT_M = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class PotentialFlowModel:
    """Potential-flow load model: lift-slope factor ``eta`` on the circulatory loads, indicial functions."""

    lift_slope_factor: float = 0.9
    wagner: IndicialFunction = field(default=WAGNER_JONES)
    kuessner: IndicialFunction = field(default=KUESSNER_3TERM)
    apparent_mass: bool = True

    def to_dict(self) -> dict:
        """JSON-able description (for ``truth.json``)."""
        return {
            "form": "theodorsen-wagner-kuessner, a = 0, C_M about mid-chord",
            "lift_slope_factor": self.lift_slope_factor,
            "apparent_mass": self.apparent_mass,
            "wagner": {"amplitudes": list(self.wagner.amplitudes), "rates": list(self.wagner.rates)},
            "kuessner": {"amplitudes": list(self.kuessner.amplitudes), "rates": list(self.kuessner.rates)},
        }


def _filter_matrices(fn: IndicialFunction, ref: Reference) -> tuple[np.ndarray, np.ndarray, float]:
    """Decay rates lam_i (1/s), output weights A_i lam_i and feed-through phi(0) of the Duhamel filter
    z = phi(0) y + sum_i A_i lam_i w_i, w_i' = -lam_i w_i + y (step response phi(u_inf t / b))."""
    lam = np.asarray(fn.rates, dtype=float) * ref.u_inf / ref.b
    return lam, np.asarray(fn.amplitudes, dtype=float) * lam, 1.0 - float(np.sum(fn.amplitudes))


class _Case:
    """One case's ODE: state [h/b, theta, h'/b, theta', Wagner states, Kuessner states]."""

    def __init__(self, model: PotentialFlowModel, case: CaseForcing, structure: Structure, ref: Reference,
                 mode: str, nonlinear: bool) -> None:
        self.m, self.s, self.ref, self.mode, self.nonlinear = model, structure, ref, mode, nonlinear
        self.t = np.asarray(case.t, dtype=float)
        self.tau = ref.b / ref.u_inf
        self.lw, self.cw, self.w0 = _filter_matrices(model.wagner, ref)
        self.lk, self.ck, self.k0 = _filter_matrices(model.kuessner, ref)
        self.nw, self.nk = len(self.lw), len(self.lk)
        self.ug = CubicHermiteSpline(self.t, np.asarray(case.u_g) / ref.u_inf, np.asarray(case.u_g_dot) / ref.u_inf)
        # extra loads come without derivatives: a C2 cubic spline keeps the ODE right-hand side smooth
        # between samples (a linear interpolation would force the adaptive integrator to stop at every kink)
        extra = case.extra_loads
        self.extra = None if extra is None else CubicSpline(self.t, np.asarray(extra, dtype=float))
        self.motion = None
        if mode == "prescribed":
            if case.motion is None:
                raise ValueError("mode 'prescribed' needs CaseForcing.motion")
            mo = {k: np.asarray(case.motion[k], dtype=float) for k in _MOTION_KEYS}
            b = ref.b
            self.motion = (
                CubicHermiteSpline(self.t, mo["h"] / b, mo["h_dot"] / b),
                CubicHermiteSpline(self.t, mo["theta"], mo["theta_dot"]),
                CubicHermiteSpline(self.t, mo["h_dot"] / b, mo["h_ddot"] / b),
                CubicHermiteSpline(self.t, mo["theta_dot"], mo["theta_ddot"]),
            )
            self.acc = (mo["h_ddot"] / b, mo["theta_ddot"])

    def _extra(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.extra is None:
            return np.zeros_like(t), np.zeros_like(t)
        e = self.extra(t)
        return e[..., 0], e[..., 1]

    def algebraic(self, t: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
        """Structure state, Q, loads and accelerations at times ``t`` (n,) for states ``y`` (n_state, n)."""
        nw, tau, eta = self.nw, self.tau, self.m.lift_slope_factor
        if self.motion is not None:
            hb, th, hdb, thd = (f(t) for f in self.motion)
        else:
            hb, th, hdb, thd = y[0], y[1], y[2], y[3]
        w, kst = y[4:4 + nw], y[4 + nw:]
        q_dw = th - tau * hdb + 0.5 * tau * thd
        circ = self.w0 * q_dw + self.cw @ w + self.k0 * self.ug(t) + self.ck @ kst
        e_l, e_m = self._extra(t)
        am = 1.0 if self.m.apparent_mass else 0.0
        L0 = eta * 2 * np.pi * circ + am * np.pi * tau * thd + e_l
        M0 = eta * 0.5 * np.pi * circ - am * 0.25 * np.pi * tau * thd + e_m
        cl_h = -am * np.pi * tau**2          # dC_L per unit h''/b (apparent mass)
        cm_t = -am * np.pi / 16.0 * tau**2   # dC_M per unit theta''
        if self.mode == "free":
            # Eq. 1 is affine in the loads: acc = a0 + J (L, M), loads = (L0 + cl_h a_h, M0 + cm_t a_t).
            # One call evaluates it at (L0, M0), (L0 + 1, M0), (L0, M0 + 1) (trailing axis of 3).
            a3_h, a3_t = structural_accelerations(
                self.s, self.ref, hb[..., None], th[..., None], hdb[..., None], thd[..., None],
                L0[..., None] + _UNIT_L, M0[..., None] + _UNIT_M,
                nonlinear=self.nonlinear)
            a0 = (a3_h[..., 0], a3_t[..., 0])
            j_l = (a3_h[..., 1] - a0[0], a3_t[..., 1] - a0[1])
            j_m = (a3_h[..., 2] - a0[0], a3_t[..., 2] - a0[1])
            # (I - J diag(cl_h, cm_t)) a = a0, solved in closed form for the 2x2 system
            m11, m12 = 1.0 - j_l[0] * cl_h, -j_m[0] * cm_t
            m21, m22 = -j_l[1] * cl_h, 1.0 - j_m[1] * cm_t
            det = m11 * m22 - m12 * m21
            a_h = (m22 * a0[0] - m12 * a0[1]) / det
            a_t = (m11 * a0[1] - m21 * a0[0]) / det
        elif self.mode == "prescribed":
            a_h = np.interp(t, self.t, self.acc[0])
            a_t = np.interp(t, self.t, self.acc[1])
        else:  # clamped
            a_h = a_t = np.zeros_like(t)
        return {"hb": hb, "th": th, "hdb": hdb, "thd": thd, "q": q_dw, "a_h": a_h, "a_t": a_t,
                "dCL": L0 + cl_h * a_h, "dCM": M0 + cm_t * a_t}

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        tt = np.array([t])
        a = self.algebraic(tt, y[:, None])
        nw = self.nw
        out = np.empty_like(y)
        if self.mode == "free":
            out[0], out[1], out[2], out[3] = y[2], y[3], a["a_h"][0], a["a_t"][0]
        else:
            out[:4] = 0.0
        out[4:4 + nw] = -self.lw * y[4:4 + nw] + a["q"][0]
        out[4 + nw:] = -self.lk * y[4 + nw:] + self.ug(t)
        return out

    def solve(self, rtol: float, atol: float) -> dict[str, np.ndarray]:
        y0 = np.zeros(4 + self.nw + self.nk)
        sol = solve_ivp(self.rhs, (self.t[0], self.t[-1]), y0, method="DOP853", t_eval=self.t,
                        rtol=rtol, atol=atol)
        if not sol.success:
            n = len(self.t)
            return {k: np.full(n, np.nan) for k in ("hb", "th", "hdb", "thd", "a_h", "a_t", "dCL", "dCM")}
        return self.algebraic(self.t, sol.y)


def potential_rom(
    model: PotentialFlowModel,
    cases: Sequence[CaseForcing],
    *,
    structure: Structure,
    ref: Reference,
    mode: Literal["free", "prescribed", "clamped"] = "free",
    nonlinear_structure: bool = True,
    rtol: float = 1e-10,
    atol: float = 1e-13,
) -> RomResult:
    """Potential-flow loads coupled with Eq. 1 (``mode="free"``), for a given motion
    (``"prescribed"``, from ``CaseForcing.motion`` with keys h, theta, h_dot, theta_dot, h_ddot,
    theta_ddot in m and rad) or a clamped wing. Zero initial state at each case's ``t[0]``.

    Returns a :class:`RomResult` with ``n_models = 1``; cases shorter than the longest are padded
    with NaN. u_g between samples is a cubic Hermite interpolation of (u_g, u_g_dot); extra loads
    are interpolated linearly.
    """
    n_max = max(len(c.t) for c in cases)
    names = ("dCL", "dCM", "h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")
    arr = {k: np.full((1, len(cases), n_max), np.nan) for k in names}
    diverged = np.zeros((1, len(cases)), dtype=bool)
    t_long = np.asarray(max(cases, key=lambda c: len(c.t)).t, dtype=float)
    b = ref.b
    for j, case in enumerate(cases):
        r = _Case(model, case, structure, ref, mode, nonlinear_structure).solve(rtol, atol)
        n = len(case.t)
        vals = {"dCL": r["dCL"], "dCM": r["dCM"], "h": r["hb"] * b, "theta": r["th"], "h_dot": r["hdb"] * b,
                "theta_dot": r["thd"], "h_ddot": r["a_h"] * b, "theta_ddot": r["a_t"]}
        for k in names:
            arr[k][0, j, :n] = np.broadcast_to(vals[k], (n,))
        diverged[0, j] = not np.all(np.isfinite(r["dCL"]))
    n_samples = np.array([len(c.t) for c in cases], dtype=np.int64)
    return RomResult(t=t_long, diverged=diverged, n_samples=n_samples, **arr)
