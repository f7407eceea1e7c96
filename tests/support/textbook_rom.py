"""An independent, textbook implementation of the coupled structural-aerodynamic ROM, for tests only.

It re-derives what :func:`svgpipe.physics.rom.coupled_rom` computes from the paper and the literature
(docs/PHYSICS.md), without using svgpipe's equations, filters, gust or term code:

* the structure is the plain nonlinear 2-DOF section of the paper's Eq. 1, written out below with the
  ``cos(theta)`` coupling of the mass matrix, the ``sin(theta) x_theta theta'^2`` term and the gravity term
  ``(g/b) x_theta (1 - cos theta)``; h (m) positive UP, theta (rad) positive nose-up, both about the
  elastic axis (50 % chord), the centre of gravity x_theta semichords ahead of it. The only thing taken from
  svgpipe are the four decoupled parameter VALUES omega_h, omega_theta, zeta_h, zeta_theta solved from the
  Table 3 eigenvalues (:func:`paper_section`); geometry, mass and flow are typed in from Tables 1-3;
* the Wagner and Kuessner Duhamel integrals are explicit ODE states in Leishman's / Bisplinghoff's
  "lag state" form (a different realization from svgpipe's): for ``phi(s) = 1 - sum_i A_i exp(-beta_i s)``,
  ``s = u_inf t / b``, ``a_i = beta_i u_inf / b``::

      x_i' = -a_i x_i + y,      z = phi(0) y + sum_i A_i a_i x_i,      z' = phi(0) y' + sum_i A_i a_i (y - a_i x_i)

  with R.T. Jones' Wagner function ``1 - 0.165 e^{-0.0455 s} - 0.335 e^{-0.3 s}`` and the Sears-Sparks
  Kuessner function ``1 - 0.5 e^{-0.13 s} - 0.5 e^{-s}`` typed in below;
* a SINDYc model's right-hand side ``d/dt [dC_L, dC_M] = Xi Theta`` is evaluated from its term names by
  the small evaluator :func:`term_value` (names as in docs/PHYSICS.md: ``theta_dot``, ``h_ddot_b``,
  ``zK_dot_ug_uinf``, products ``a*b`` and powers ``a^2``);
* everything is integrated by ``scipy.integrate.solve_ivp`` (DOP853) at tight tolerances, from zero initial
  condition at t = 0, piece by piece between the input's breakpoints (so that no step straddles a kink).

Two ways to give the inputs (gust, prescribed motion, extra loads):

(a) ``AnalyticInput``: a function of t evaluated at every solver stage (e.g. the 1-cos gust of Eq. 4,
    :func:`gust_1cos_input`), breakpoints at the gust's start and end;
(b) ``SampledInput``: samples on a uniform grid, interpolated LINEARLY between them (what svgpipe's ROM
    assumes today), breakpoints at every sample.

Conventions: SI units; u_g (m/s) positive up; dC_L, dC_M load increments from the steady state, C_M about
the elastic axis, positive nose-up; the gust front reaches the leading edge at t0.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

# ------------------------------------------------------------------------------------ literature constants
WAGNER_JONES: tuple[tuple[float, float], ...] = ((0.165, 0.0455), (0.335, 0.3))
"""(A_i, beta_i) of R.T. Jones' Wagner approximation, phi(s) = 1 - 0.165 e^{-0.0455 s} - 0.335 e^{-0.3 s}
(Jones 1938, NACA Report 667; Bisplinghoff, Ashley & Halfman 1955, ch. 5)."""

KUESSNER_SEARS_SPARKS: tuple[tuple[float, float], ...] = ((0.5, 0.13), (0.5, 1.0))
"""(A_i, beta_i) of the Sears-Sparks Kuessner approximation, psi(s) = 1 - 0.5 e^{-0.13 s} - 0.5 e^{-s}
(Sears & Sparks 1941; Bisplinghoff, Ashley & Halfman 1955, ch. 5); s = 0 when the gust front reaches the
leading edge."""

GUST_AMPLITUDE = 7.62
"""A_g in m/s: the 1-cos gust of EASA CS 25.341(a) with the 7.62 m/s (25 ft/s) of CS 25.345(a) for high-lift
devices extended (approach), quoted by the paper (Sec. II.C)."""

PAPER_EQ14: dict[str, dict[str, float]] = {
    "dCL": {"h_ddot_b": -0.0992, "zK_dot_ug_uinf": 6.21},
    "dCM": {"zW_dot_hdot_b": -0.0485, "zK_dot_ug_uinf": 1.64},
}
"""The paper's minimum-AIC model, Eq. 14, typed in from the paper."""

_EQ16_TERMS = ("theta_dot", "h_ddot_b", "theta_ddot", "zW_dot_theta", "zW_dot_hdot_b", "zW_dot_theta_dot",
               "ug_dot_uinf", "zK_dot_ug_uinf")
PAPER_EQ16: dict[str, dict[str, float]] = {
    "dCL": dict(zip(_EQ16_TERMS, (57.8, -0.241, 6.22, -14.6, 0.332, -12.2, 0.733, 3.827), strict=True)),
    "dCM": dict(zip(_EQ16_TERMS, (2.87, 0.00664, 0.162, 5.16, -0.0490, -0.329, 0.190, 1.08), strict=True)),
}
"""The paper's overfit model, Eq. 16, typed in from the paper; its second term is printed h'/b, which is not
an Eq. 13 input: read as h''/b (docs/PHYSICS.md)."""


@dataclass(frozen=True)
class Section:
    """Parameters of Eq. 1. Geometry and flow (Tables 1-2): chord c (m), span (m), u_inf (m/s), rho (kg/m^3);
    structure (Table 3): mass m (kg), g (m/s^2), static unbalance x_theta (semichords, CG ahead of the elastic
    axis), squared radius of gyration r2 (semichords^2), decoupled omega_h, omega_theta (rad/s) and zeta_h,
    zeta_theta (-)."""

    omega_h: float
    omega_theta: float
    zeta_h: float
    zeta_theta: float
    chord: float = 3.54
    span: float = 0.708
    u_inf: float = 70.0
    rho: float = 1.225
    mass: float = 50.0
    g: float = 9.81
    x_theta: float = 0.2
    r2: float = 0.333

    @property
    def b(self) -> float:
        """Semichord (m)."""
        return self.chord / 2.0

    @property
    def qS(self) -> float:
        """Dynamic pressure times reference area, 0.5 rho u_inf^2 c span (N)."""
        return 0.5 * self.rho * self.u_inf**2 * self.chord * self.span

    def accelerations(self, hb: float, th: float, hbd: float, thd: float, cl: float, cm: float,
                      nonlinear: bool = True) -> tuple[float, float]:
        """Eq. 1 solved for (h''/b in 1/s^2, theta'' in rad/s^2) by Cramer's rule.

        [1, x cos th; x cos th, r2] [h''/b, th''] = [F/(m b) - 2 zeta_h w_h h'/b - w_h^2 h/b + x sin(th) th'^2,
        M/(m b^2) - r2 (2 zeta_th w_th th' + w_th^2 th) + (g/b) x (1 - cos th)], F = q S dC_L, M = q S c dC_M.
        ``nonlinear=False`` sets cos th = 1, sin th = 0.
        """
        x, r2, b = self.x_theta, self.r2, self.b
        f1 = self.qS * cl / (self.mass * b) - 2.0 * self.zeta_h * self.omega_h * hbd - self.omega_h**2 * hb
        f2 = (self.qS * self.chord * cm / (self.mass * b * b)
              - r2 * (2.0 * self.zeta_theta * self.omega_theta * thd + self.omega_theta**2 * th))
        if nonlinear:
            c = math.cos(th)
            f1 += x * math.sin(th) * thd * thd
            f2 += (self.g / b) * x * (1.0 - c)
        else:
            c = 1.0
        m12 = x * c
        det = r2 - m12 * m12
        return (r2 * f1 - m12 * f2) / det, (f2 - m12 * f1) / det

    def linear_system_matrix(self) -> NDArray[np.float64]:
        """A of Eq. 3 for [h/b, theta, h'/b, theta'], by finite differences of :meth:`accelerations` (exact:
        linear) with the loads at zero and ``nonlinear=False``."""
        A = np.zeros((4, 4))
        A[0, 2] = A[1, 3] = 1.0
        for j in range(4):
            e = [0.0, 0.0, 0.0, 0.0]
            e[j] = 1.0
            A[2:, j] = self.accelerations(*e, 0.0, 0.0, nonlinear=False)
        return A


def paper_section() -> Section:
    """The paper's section: Tables 1-3 typed in; omega/zeta solved from Table 3's eigenvalues by svgpipe
    (values only; docs/PHYSICS.md explains why the listed zetas are not used)."""
    from svgpipe.physics.structure import paper_structure

    s = paper_structure()
    return Section(omega_h=s.omega_h, omega_theta=s.omega_theta, zeta_h=s.zeta_h, zeta_theta=s.zeta_theta)


# -------------------------------------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class AnalyticInput:
    """Option (a): ``fn(t) -> tuple of channel values``, evaluated at every solver stage; ``breaks`` are the
    times (s) where a derivative of the channels may jump (integration restarts there)."""

    fn: Callable[[float], tuple[float, ...]]
    breaks: tuple[float, ...] = ()

    def __call__(self, t: float) -> tuple[float, ...]:
        return self.fn(t)


@dataclass(frozen=True)
class SampledInput:
    """Option (b): channels sampled on a uniform grid t_k = k dt (t_0 = 0), linear between samples (held at
    the end values outside). ``values`` has shape (n_t, n_channels)."""

    dt: float
    values: NDArray[np.float64]
    _rows: list[tuple[float, ...]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        v = np.asarray(self.values, dtype=float)
        if v.ndim == 1:
            v = v[:, None]
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "_rows", [tuple(r) for r in v.tolist()])

    @property
    def breaks(self) -> tuple[float, ...]:
        return tuple(self.dt * k for k in range(len(self._rows)))

    def __call__(self, t: float) -> tuple[float, ...]:
        pos = t / self.dt
        n = len(self._rows)
        k = min(max(int(math.floor(pos)), 0), n - 2)
        frac = min(max(pos - k, 0.0), 1.0)
        lo, hi = self._rows[k], self._rows[k + 1]
        return tuple(a + frac * (c - a) for a, c in zip(lo, hi, strict=True))


def one_minus_cosine(t: float, amplitude: float, H: float, t0: float, u_inf: float) -> tuple[float, float]:
    """Eq. 4: (u_g in m/s, du_g/dt in m/s^2) at time t (s); s_g = u_inf (t - t0) the distance the gust front has
    travelled past the leading edge; u_g = A/2 (1 - cos(pi s_g / H)) for 0 <= s_g <= 2 H, else 0."""
    sg = u_inf * (t - t0)
    if sg < 0.0 or sg > 2.0 * H:
        return 0.0, 0.0
    ph = math.pi * sg / H
    return 0.5 * amplitude * (1.0 - math.cos(ph)), 0.5 * amplitude * (math.pi * u_inf / H) * math.sin(ph)


def gust_1cos_input(amplitude: float, H: float, t0: float, u_inf: float = 70.0) -> AnalyticInput:
    """Option (a) gust: channels (u_g, u_g') of Eq. 4 as functions of t; breakpoints at the gust's ends."""
    return AnalyticInput(lambda t: one_minus_cosine(t, amplitude, H, t0, u_inf), (t0, t0 + 2.0 * H / u_inf))


def gust_1cos_samples(t: NDArray[np.float64], amplitude: float, H: float, t0: float,
                      u_inf: float = 70.0) -> NDArray[np.float64]:
    """(n_t, 2) samples [u_g, u_g'] of Eq. 4 on t (for option (b) and for svgpipe's CaseForcing)."""
    return np.array([one_minus_cosine(float(tk), amplitude, H, t0, u_inf) for tk in t])


def gust_H(k: float, b: float = 1.77) -> float:
    """Gust half length H = pi b / k (m) for reduced frequency k (paper, Table 4)."""
    return math.pi * b / k


MOTION_CHANNELS: tuple[str, ...] = ("theta", "theta_dot", "theta_ddot", "h_dot", "h_ddot")
"""Channel order of a prescribed-motion input: theta (rad), theta' (rad/s), theta'' (rad/s^2), h' (m/s, up),
h'' (m/s^2)."""


# ------------------------------------------------------------------------------------------- gust model
@dataclass(frozen=True)
class TermModel:
    """``d/dt dC_L = sum_j coef[0][j] term_j``, ``d/dt dC_M = sum_j coef[1][j] term_j`` (1/s per unit term)."""

    terms: tuple[str, ...]
    coefficients: tuple[tuple[float, ...], tuple[float, ...]]

    @classmethod
    def from_dict(cls, rows: Mapping[str, Mapping[str, float]]) -> TermModel:
        """From ``{"dCL": {term: coef}, "dCM": {term: coef}}``."""
        terms = tuple(dict.fromkeys([*rows["dCL"], *rows["dCM"]]))
        return cls(terms, (tuple(float(rows["dCL"].get(t, 0.0)) for t in terms),
                           tuple(float(rows["dCM"].get(t, 0.0)) for t in terms)))

    def as_arrays(self) -> tuple[tuple[str, ...], NDArray[np.float64]]:
        """(terms, coefficients (2, n_terms)) for svgpipe's ``coupled_rom``."""
        return self.terms, np.array(self.coefficients, dtype=float)


def term_value(term: str, signals: Mapping[str, float]) -> float:
    """Value of a term name: ``"1"``, ``"name"``, ``"name^p"`` or products of these joined by ``*``."""
    term = term.strip()
    if term == "1":
        return 1.0
    value = 1.0
    for factor in term.split("*"):
        name, _, power = factor.strip().partition("^")
        value *= signals[name.strip()] ** (int(power) if power else 1)
    return value


# ---------------------------------------------------------------------------------------- the integrator
@dataclass
class TextbookResult:
    """Samples on ``t`` (s): dCL, dCM (total, including extra loads), h (m, up), theta (rad, nose-up), h_dot,
    theta_dot, h_ddot, theta_ddot; and the solver statistics (number of right-hand-side evaluations)."""

    t: NDArray[np.float64]
    dCL: NDArray[np.float64]
    dCM: NDArray[np.float64]
    h: NDArray[np.float64]
    theta: NDArray[np.float64]
    h_dot: NDArray[np.float64]
    theta_dot: NDArray[np.float64]
    h_ddot: NDArray[np.float64]
    theta_ddot: NDArray[np.float64]
    nfev: int = 0


def _lag(pairs: Sequence[tuple[float, float]], u_inf: float, b: float) -> tuple[float, list[float], list[float]]:
    """(phi(0), [a_i (1/s)], [A_i a_i (1/s)]) of phi(s) = 1 - sum A_i exp(-beta_i s)."""
    a = [beta * u_inf / b for _, beta in pairs]
    return 1.0 - sum(A for A, _ in pairs), a, [A * ai for (A, _), ai in zip(pairs, a, strict=True)]


def simulate(
    model: TermModel,
    t: NDArray[np.float64],
    *,
    section: Section,
    gust: AnalyticInput | SampledInput | None = None,
    mode: str = "free",
    motion: AnalyticInput | SampledInput | None = None,
    extra_loads: AnalyticInput | SampledInput | None = None,
    wagner: Sequence[tuple[float, float]] = WAGNER_JONES,
    kuessner: Sequence[tuple[float, float]] = KUESSNER_SEARS_SPARKS,
    nonlinear: bool = True,
    rtol: float = 1e-12,
    atol: float = 1e-15,
) -> TextbookResult:
    """Integrate the ROM from zero initial condition at t = 0 and sample it on ``t`` (s, t[0] = 0, increasing).

    gust: channels (u_g, u_g') in m/s, m/s^2 (None: no gust). mode: ``"free"`` (Eq. 1 coupled with the model),
    ``"prescribed"`` (``motion`` channels :data:`MOTION_CHANNELS` drive the filters and the terms; no Eq. 1),
    ``"clamped"`` (no motion). extra_loads: channels (dC_L, dC_M) added to the loads and forcing Eq. 1 (they do
    not enter the model's dCL/dCM terms). State: [h/b, theta, h'/b, theta', dC_L, dC_M, x_W(theta),
    x_W(h'/b), x_W(theta'), x_K(u_g/u_inf)] with the lag states of the module docstring.
    """
    if mode not in ("free", "prescribed", "clamped"):
        raise ValueError(f"mode {mode!r}")
    if mode == "prescribed" and motion is None:
        raise ValueError("mode 'prescribed' needs motion")
    t = np.asarray(t, dtype=float)
    sec = section
    b, u = sec.b, sec.u_inf
    pW, aW, cW = _lag(wagner, u, b)
    pK, aK, cK = _lag(kuessner, u, b)
    nW, nK = len(aW), len(aK)
    n_x = 6 + 3 * nW + nK
    terms = model.terms
    coef_L, coef_M = model.coefficients
    zero2 = (0.0, 0.0)

    def zdot(phi0: float, a: list[float], c: list[float], xs: Sequence[float], y: float, yd: float,
             out: list[float]) -> float:
        """Append x_i' to out, return z'."""
        zd = phi0 * yd
        for ai, ci, xi in zip(a, c, xs, strict=True):
            out.append(-ai * xi + y)
            zd += ci * (y - ai * xi)
        return zd

    def evaluate(tt: float, x: Sequence[float]) -> tuple[list[float], dict[str, float]]:
        ug, ugd = gust(tt) if gust is not None else zero2
        eL, eM = extra_loads(tt) if extra_loads is not None else zero2
        cl, cm = x[4], x[5]
        if mode == "free":
            hb, th, hbd, thd = x[0], x[1], x[2], x[3]
            acc_h, acc_t = sec.accelerations(hb, th, hbd, thd, cl + eL, cm + eM, nonlinear=nonlinear)
            head = [hbd, thd, acc_h, acc_t]
        elif mode == "prescribed":
            th, thd, thdd, hd, hdd = motion(tt)
            hbd, acc_h, acc_t = hd / b, hdd / b, thdd
            head = [0.0, 0.0, 0.0, 0.0]
        else:
            th = thd = hbd = acc_h = acc_t = 0.0
            head = [0.0, 0.0, 0.0, 0.0]
        rates: list[float] = []
        i = 6
        zw_th = zdot(pW, aW, cW, x[i:i + nW], th, thd, rates)
        zw_hb = zdot(pW, aW, cW, x[i + nW:i + 2 * nW], hbd, acc_h, rates)
        zw_td = zdot(pW, aW, cW, x[i + 2 * nW:i + 3 * nW], thd, acc_t, rates)
        zk = zdot(pK, aK, cK, x[i + 3 * nW:i + 3 * nW + nK], ug / u, ugd / u, rates)
        signals = {"dCL": cl, "dCM": cm, "theta_dot": thd, "h_ddot_b": acc_h, "theta_ddot": acc_t,
                   "zW_dot_theta": zw_th, "zW_dot_hdot_b": zw_hb, "zW_dot_theta_dot": zw_td,
                   "ug_dot_uinf": ugd / u, "zK_dot_ug_uinf": zk}
        dcl = dcm = 0.0
        for term, kl, km in zip(terms, coef_L, coef_M, strict=True):
            v = term_value(term, signals)
            dcl += kl * v
            dcm += km * v
        extra = {"h_b": 0.0, "theta": th, "hbd": hbd, "thd": thd, "acc_h": acc_h, "acc_t": acc_t, "eL": eL,
                 "eM": eM}
        if mode == "free":
            extra["h_b"] = x[0]
        return [*head, dcl, dcm, *rates], extra

    def fun(tt: float, y: NDArray[np.float64]) -> list[float]:
        return evaluate(tt, y.tolist())[0]

    breaks = [0.0]
    for src in (gust, motion, extra_loads):
        if src is not None:
            breaks += [bk for bk in src.breaks if 0.0 < bk < t[-1]]
    breaks = sorted(set(breaks)) + [float(t[-1])]
    states = np.zeros((len(t), n_x))
    y0 = np.zeros(n_x)
    nfev = 0
    for lo, hi in zip(breaks[:-1], breaks[1:], strict=True):
        if hi - lo <= 1e-12 * max(1.0, hi):
            continue
        sel = np.nonzero((t >= lo - 1e-12 * max(1.0, lo)) & (t <= hi + 1e-12 * max(1.0, hi)))[0]
        t_eval = np.clip(t[sel], lo, hi)
        end_sampled = len(sel) > 0 and t_eval[-1] == hi
        if not end_sampled:
            t_eval = np.append(t_eval, hi)
        sol = solve_ivp(fun, (lo, hi), y0, method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{lo}, {hi}]: {sol.message}")
        nfev += sol.nfev
        states[sel] = sol.y.T[:len(sel)]
        y0 = sol.y[:, -1]
    out = {k: np.empty(len(t)) for k in ("dCL", "dCM", "h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")}
    for k, (tk, xk) in enumerate(zip(t.tolist(), states.tolist(), strict=True)):
        _, e = evaluate(tk, xk)
        out["dCL"][k] = xk[4] + e["eL"]
        out["dCM"][k] = xk[5] + e["eM"]
        out["h"][k] = e["h_b"] * b
        out["theta"][k] = e["theta"]
        out["h_dot"][k] = e["hbd"] * b
        out["theta_dot"][k] = e["thd"]
        out["h_ddot"][k] = e["acc_h"] * b
        out["theta_ddot"][k] = e["acc_t"]
    return TextbookResult(t=t, nfev=nfev, **out)



# ------------------------------------------------------------------------------------- SVG loads (Eq. 18)
def smoothstep(x: float) -> float:
    """The quintic smoothstep 10 x^3 - 15 x^4 + 6 x^5 on [0, 1], clipped outside (svgpipe.synth.design's SVG
    schedules and prescribed motions are built from it)."""
    x = min(max(x, 0.0), 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


def svg_angle_deg(t: float, peak_deg: float, t_on: float, rise: float, hold: float, fall: float) -> float:
    """SVG deployment angle (deg): 0 until t_on, smoothstep up to peak over ``rise`` s, held ``hold`` s,
    smoothstep back to 0 over ``fall`` s."""
    down = t_on + rise + hold
    return peak_deg * (smoothstep((t - t_on) / rise) - smoothstep((t - down) / fall))


def lpv_response(matrices: Mapping[str, Sequence[Sequence[float]]], dt: float, p: NDArray[np.float64],
                 rtol: float = 1e-12, atol: float = 1e-15) -> NDArray[np.float64]:
    """Eq. 18 with u = p, p (rad) linear between the samples p[k] at t = k dt, from x = 0 at t = 0:
    x' = (A0 + p A1) x + (B0 + p B1) p, y = (C0 + p C1) x + (D0 + p D1) p. Returns y (n_t, n_y) on the samples.
    Integrated sample interval by sample interval (p has a kink at every sample)."""
    A0, A1, B0, B1, C0, C1, D0, D1 = (np.asarray(matrices[k], dtype=float)
                                      for k in ("A0", "A1", "B0", "B1", "C0", "C1", "D0", "D1"))
    n_x = A0.shape[0]
    x = np.zeros((len(p), n_x))
    for k in range(len(p) - 1):
        p0, slope = float(p[k]), float(p[k + 1] - p[k]) / dt

        def fun(tt: float, xx: NDArray, p0: float = p0, slope: float = slope, t0: float = k * dt) -> NDArray:
            pk = p0 + slope * (tt - t0)
            return (A0 + pk * A1) @ xx + (B0[:, 0] + pk * B1[:, 0]) * pk

        sol = solve_ivp(fun, (k * dt, (k + 1) * dt), x[k], method="DOP853", rtol=rtol, atol=atol)
        x[k + 1] = sol.y[:, -1]
    pc = np.asarray(p, dtype=float)[:, None]
    return x @ C0.T + pc * (x @ C1.T) + pc * D0[:, 0] + pc * pc * D1[:, 0]
