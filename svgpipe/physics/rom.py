"""The coupled structural-aerodynamic reduced-order model (ROM): Eq. 1 + a SINDYc gust-load model.

The gust-load model (Eq. 12-14) gives ``d/dt [dCL, dCM] = Xi Theta(x, u)`` with the term names of
:mod:`svgpipe.physics.terms`. The ROM integrates it from ZERO initial condition at ``t = 0`` together
with the structure (Eq. 1, ``mode="free"``), or with a measured motion (``"prescribed"``), or with no motion
at all (``"clamped"``). The Wagner and Kuessner convolutions are exact state-space filters.

Augmented state (per model and case), in this order::

    [h/b, theta, h'/b, theta', dCL, dCM, w_W(theta) (n_W), w_W(h'/b) (n_W), w_W(theta') (n_W), w_K (n_K)]

and the known inputs per case (piecewise linear between the samples of the uniform grid)::

    [u_g/u_inf, u_g'/u_inf, extra dCL, extra dCM, theta, theta', h'/b, h''/b, theta'' (prescribed only), 1]

so ``dx/dt = A_m x + B_m u(t) + r(x, u)``: A_m, B_m are the exact linear part for each model (the
structure linearized at theta = 0 and the linear library terms), r the small remainder (the
sin/cos/gravity terms of Eq. 1 and the nonlinear library terms).

:func:`coupled_rom` (the fast path) advances all models and all cases together: an exact first-order-hold
discretization of the linear part per model (``scipy.linalg.expm`` of an augmented matrix, batched over
models), one batched matmul per step for all cases, and the remainder r by a trapezoidal
predictor-corrector (PECE, two evaluations per step, only when there is a remainder). Linear models are
therefore exact to round-off for piecewise-linear inputs; the remainder is second-order accurate in dt.
:func:`coupled_rom_reference` integrates the SAME equations (same interpolation of the inputs) with
``solve_ivp`` (DOP853): the accuracy reference and the naive baseline.

Loads in the outputs are ``dCL = state dCL + extra dCL`` (same for dCM); the terms ``dCL``/``dCM`` of the
gust model see the gust-model states only (the extra loads, e.g. an LPV SVG model, do not feed back
into the gust model); the extra loads do force Eq. 1.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES, IndicialFunction
from svgpipe.physics.reference import Reference
from svgpipe.physics.structure import Structure, structural_accelerations
from svgpipe.physics.terms import Term, parse_term, term_name

Mode = Literal["free", "prescribed", "clamped"]
OUTPUTS: tuple[str, ...] = ("dCL", "dCM", "h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")
MOTION_KEYS: tuple[str, ...] = ("h", "theta", "h_dot", "theta_dot", "h_ddot", "theta_ddot")
DIVERGENCE_BOUND = 1e8
_N_U = 10


@dataclass(frozen=True, eq=False)
class GustModel:
    """A SINDYc gust-load model: ``d/dt [dCL, dCM] = coefficients @ Theta(terms)``.

    terms: term names (:mod:`svgpipe.physics.terms`), stored canonical; coefficients: (2, n_terms),
    row 0 for d(dCL)/dt, row 1 for d(dCM)/dt, in 1/s per unit of the term.
    """

    terms: tuple[str, ...]
    coefficients: NDArray[np.float64]

    def __post_init__(self) -> None:
        names = tuple(term_name(t) for t in self.terms)
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate terms in {list(self.terms)}")
        coef = np.array(self.coefficients, dtype=float)
        if coef.shape != (2, len(names)):
            raise ValueError(f"coefficients must have shape (2, {len(names)}), got {coef.shape}")
        if not np.all(np.isfinite(coef)):
            raise ValueError("coefficients must be finite")
        coef.setflags(write=False)
        object.__setattr__(self, "terms", names)
        object.__setattr__(self, "coefficients", coef)

    def equations(self, precision: int = 4) -> list[str]:
        """Human-readable right-hand sides, e.g. ``d(dCL)/dt = -0.0992 h_ddot_b + 6.21 zK_dot_ug_uinf``."""
        lines = []
        for row, state in zip(self.coefficients, ("dCL", "dCM"), strict=True):
            parts = [f"{c:+.{precision}g} {t}" for c, t in zip(row, self.terms, strict=True) if c != 0]
            lines.append(f"d({state})/dt = " + (" ".join(parts) if parts else "0"))
        return lines


@dataclass(frozen=True, eq=False)
class CaseForcing:
    """Forcing of one case on a uniform grid.

    t: time (s), uniform, t[0] = 0 (the ROM starts there from zero initial condition);
    u_g, u_g_dot: gust velocity (m/s, positive up) and its time derivative (m/s^2) on t;
    extra_loads: optional (n_t, 2) additive [dCL, dCM] (e.g. an LPV SVG model's output);
    motion: for mode="prescribed", arrays on t for MOTION_KEYS: h (m, up), theta (rad, nose-up),
    h_dot, theta_dot, h_ddot, theta_ddot.
    """

    t: NDArray[np.float64]
    u_g: NDArray[np.float64]
    u_g_dot: NDArray[np.float64]
    extra_loads: NDArray[np.float64] | None = None
    motion: Mapping[str, NDArray[np.float64]] | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        n = len(t)
        if t.ndim != 1 or n < 2:
            raise ValueError("CaseForcing.t must be 1-D with at least 2 samples")
        for name in ("u_g", "u_g_dot"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (n,):
                raise ValueError(f"CaseForcing.{name} must have shape ({n},), got {v.shape}")
            object.__setattr__(self, name, v)
        if self.extra_loads is not None:
            e = np.asarray(self.extra_loads, dtype=float)
            if e.shape != (n, 2):
                raise ValueError(f"CaseForcing.extra_loads must have shape ({n}, 2), got {e.shape}")
            object.__setattr__(self, "extra_loads", e)
        if self.motion is not None:
            motion = {}
            for k, v in self.motion.items():
                a = np.asarray(v, dtype=float)
                if a.shape != (n,):
                    raise ValueError(f"CaseForcing.motion[{k!r}] must have shape ({n},), got {a.shape}")
                motion[k] = a
            object.__setattr__(self, "motion", motion)
        object.__setattr__(self, "t", t)


@dataclass(frozen=True, eq=False)
class RomResult:
    """ROM outputs, each (n_models, n_cases, n_t) with n_t the longest case; NaN past each case's end
    (``n_samples[c]`` valid samples) and, for a diverged (model, case), from the divergence step on.

    dCL, dCM (-); h (m, up), theta (rad, nose-up), h_dot (m/s), theta_dot (rad/s), h_ddot (m/s^2),
    theta_ddot (rad/s^2). Outputs not requested (``outputs=`` of :func:`coupled_rom`) are None.
    diverged: (n_models, n_cases) bool.
    """

    t: NDArray[np.float64]
    dCL: NDArray[np.float64] | None
    dCM: NDArray[np.float64] | None
    h: NDArray[np.float64] | None
    theta: NDArray[np.float64] | None
    h_dot: NDArray[np.float64] | None
    theta_dot: NDArray[np.float64] | None
    h_ddot: NDArray[np.float64] | None
    theta_ddot: NDArray[np.float64] | None
    diverged: NDArray[np.bool_]
    n_samples: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


# ----------------------------------------------------------------------------------------------------
# the equations


@dataclass(frozen=True, eq=False)
class _Plant:
    """Everything the right-hand side needs except the model coefficients."""

    structure: Structure
    ref: Reference
    wagner: IndicialFunction
    kuessner: IndicialFunction
    mode: str
    nonlinear: bool
    terms: tuple[Term, ...]

    @property
    def nW(self) -> int:
        return self.wagner.n_states

    @property
    def nK(self) -> int:
        return self.kuessner.n_states

    @property
    def n_x(self) -> int:
        return 6 + 3 * self.nW + self.nK

    @property
    def has_remainder(self) -> bool:
        return (self.nonlinear and self.mode == "free") or any(
            t.factors and not t.is_linear for t in self.terms)


def _filter_dot(fn: IndicialFunction, w: NDArray, y: NDArray, a: NDArray, c: NDArray,
                y_dot: NDArray | float) -> tuple[NDArray, NDArray]:
    """(dw/dt, dz/dt) of the indicial filter: w (..., n), y and y_dot (...)."""
    dw = -a * w + c * y[..., None]
    dz = fn.phi0 * y_dot
    for i in range(dw.shape[-1]):  # explicit sum: faster than a reduction over a tiny last axis
        dz = dz + dw[..., i]
    return dw, dz


SIGNAL_ORDER: tuple[str, ...] = ("dCL", "dCM", "theta_dot", "h_ddot_b", "theta_ddot", "zW_dot_theta",
                                 "zW_dot_hdot_b", "zW_dot_theta_dot", "ug_dot_uinf", "zK_dot_ug_uinf")


def _core(plant: _Plant, x: NDArray, u: NDArray, *, linear: bool) -> tuple[dict[str, NDArray], dict[str, NDArray]]:
    """Signals of the library and the derivatives of the non-aero states, for x (..., n_x), u (..., n_U)."""
    p = plant
    nW = p.nW
    ts = p.ref.time_scale
    aW = np.asarray(p.wagner.rates) * ts
    cW = aW * np.asarray(p.wagner.amplitudes)
    aK = np.asarray(p.kuessner.rates) * ts
    cK = aK * np.asarray(p.kuessner.amplitudes)
    zero = np.zeros(np.broadcast_shapes(x.shape[:-1], u.shape[:-1]))
    dCL, dCM = x[..., 4] + zero, x[..., 5] + zero
    ug, ugd = u[..., 0] + zero, u[..., 1] + zero
    if p.mode == "free":
        hb, th, hbd, thd = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
        acc_h, acc_t = structural_accelerations(
            p.structure, p.ref, hb, th, hbd, thd, dCL + u[..., 2], dCM + u[..., 3],
            nonlinear=p.nonlinear and not linear)
        th, thd, hbd = th + zero, thd + zero, hbd + zero
    elif p.mode == "prescribed":
        th, thd, hbd, acc_h, acc_t = (u[..., k] + zero for k in (4, 5, 6, 7, 8))
    else:
        th = thd = hbd = acc_h = acc_t = zero
    i0 = 6
    dw_th, zW_th = _filter_dot(p.wagner, x[..., i0:i0 + nW], th, aW, cW, thd)
    dw_hb, zW_hb = _filter_dot(p.wagner, x[..., i0 + nW:i0 + 2 * nW], hbd, aW, cW, acc_h)
    dw_td, zW_td = _filter_dot(p.wagner, x[..., i0 + 2 * nW:i0 + 3 * nW], thd, aW, cW, acc_t)
    dw_K, zK = _filter_dot(p.kuessner, x[..., i0 + 3 * nW:], ug, aK, cK, ugd)
    signals = {"dCL": dCL, "dCM": dCM, "theta_dot": thd, "h_ddot_b": acc_h + zero, "theta_ddot": acc_t + zero,
               "zW_dot_theta": zW_th, "zW_dot_hdot_b": zW_hb, "zW_dot_theta_dot": zW_td,
               "ug_dot_uinf": ugd, "zK_dot_ug_uinf": zK}
    rates = {"hbd": hbd, "thd": thd, "dw_th": dw_th, "dw_hb": dw_hb, "dw_td": dw_td, "dw_K": dw_K}
    return signals, rates


def _rhs(plant: _Plant, coef: NDArray, x: NDArray, u: NDArray, *, linear: bool
         ) -> tuple[NDArray, NDArray, NDArray]:
    """dx/dt for x (m, c, n_x), u (m or 1, c, n_U), coef (m, 2, n_terms).

    linear=True: the linear part only (structure linearized, nonlinear terms dropped, the bias term
    multiplied by the input channel 9 so that the map is linear in (x, u)).
    Returns (dx, h''/b, theta'').
    """
    p = plant
    nW = p.nW
    signals, rates = _core(p, x, u, linear=linear)
    shape = signals["dCL"].shape
    theta_vals = np.empty(shape + (len(p.terms),))
    for j, term in enumerate(p.terms):
        if not term.factors:
            theta_vals[..., j] = u[..., 9] if linear else 1.0
        elif linear and not term.is_linear:
            theta_vals[..., j] = 0.0
        else:
            v = signals[term.factors[0][0]] ** term.factors[0][1]
            for n, pw in term.factors[1:]:
                v = v * signals[n] ** pw
            theta_vals[..., j] = v
    aero = np.matmul(theta_vals, np.swapaxes(coef, -1, -2))  # (m, c, 2)
    dx = np.empty(shape + (p.n_x,))
    if p.mode == "free":
        dx[..., 0], dx[..., 1] = rates["hbd"], rates["thd"]
        dx[..., 2], dx[..., 3] = signals["h_ddot_b"], signals["theta_ddot"]
    else:
        dx[..., 0:4] = 0.0
    dx[..., 4:6] = aero
    i0 = 6
    dx[..., i0:i0 + nW] = rates["dw_th"]
    dx[..., i0 + nW:i0 + 2 * nW] = rates["dw_hb"]
    dx[..., i0 + 2 * nW:i0 + 3 * nW] = rates["dw_td"]
    dx[..., i0 + 3 * nW:] = rates["dw_K"]
    return dx, signals["h_ddot_b"], signals["theta_ddot"]


class _FastRemainder:
    """r(x, u) = f(x, u) - A_m x - B_m u, computed only where it can be non-zero.

    Rows 2-3 (accelerations) carry the structural nonlinearity delta_acc = acc(theta) - acc_linear;
    rows 4-5 (aero) carry the linear terms' response to delta_acc plus the nonlinear library terms,
    whose signals come from one model-independent 2-D matmul. Own code (not _rhs) because it is ~5x
    faster in the stepping loop; tests check it against solve_ivp of _rhs.
    """

    def __init__(self, plant: _Plant, coef: NDArray) -> None:
        self.p = plant
        self.struct_nl = plant.nonlinear and plant.mode == "free"
        self.rows = np.array([2, 3, 4, 5] if self.struct_nl else [4, 5])
        n_x = plant.n_x
        eye = np.eye(n_x + _N_U)
        sig, _ = _core(plant, eye[:, :n_x], eye[:, n_x:], linear=True)  # each (n_x + n_U,)
        self.S = np.stack([sig[k] for k in SIGNAL_ORDER], axis=1)  # (n_x + n_U, n_sig)
        idx = {k: i for i, k in enumerate(SIGNAL_ORDER)}
        self.nl = [(j, t) for j, t in enumerate(plant.terms) if t.factors and not t.is_linear]
        self.idx = idx
        phi0 = plant.wagner.phi0
        lin_coef = np.zeros_like(coef)
        for j, t in enumerate(plant.terms):
            if t.is_linear:
                lin_coef[..., j] = coef[..., j]
        names = [t.factors[0][0] if t.is_linear else None for t in plant.terms]

        def column(name: str) -> NDArray:
            return sum((lin_coef[..., j] for j, n in enumerate(names) if n == name), np.zeros(coef.shape[:2]))

        # d(aero)/d(delta acc_h), d(aero)/d(delta acc_t): (m, 2)
        self.g_h = (column("h_ddot_b") + phi0 * column("zW_dot_hdot_b"))[:, None, :]
        self.g_t = (column("theta_ddot") + phi0 * column("zW_dot_theta_dot"))[:, None, :]
        self.coef_nl = [coef[:, None, :, j] for j, _ in self.nl]  # each (m, 1, 2)
        s, ref = plant.structure, plant.ref
        self.kL = ref.q * ref.S / (s.mass * ref.b)
        self.kM = ref.q * ref.S * ref.chord / (s.mass * ref.b**2)

    def __call__(self, x: NDArray, u: NDArray) -> tuple[NDArray, NDArray | None, NDArray | None]:
        p, s = self.p, self.p.structure
        out = np.zeros(x.shape[:-1] + (len(self.rows),))
        acc_h = acc_t = None
        need_signals = bool(self.nl)
        if self.struct_nl:
            hb, th, hbd, thd = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
            f_h = self.kL * (x[..., 4] + u[..., 2]) - 2 * s.zeta_h * s.omega_h * hbd - s.omega_h**2 * hb
            f_t = self.kM * (x[..., 5] + u[..., 3]) - s.r2 * (2 * s.zeta_theta * s.omega_theta * thd
                                                              + s.omega_theta**2 * th)
            xt, r2 = s.x_theta, s.r2
            det0 = r2 - xt * xt
            lin_h = (r2 * f_h - xt * f_t) / det0
            lin_t = (f_t - xt * f_h) / det0
            c = np.cos(th)
            fh2 = f_h + np.sin(th) * xt * thd * thd
            ft2 = f_t + (s.g / p.ref.b) * xt * (1.0 - c)
            m12 = xt * c
            det = r2 - m12 * m12
            acc_h = (r2 * fh2 - m12 * ft2) / det
            acc_t = (ft2 - m12 * fh2) / det
            d_h = acc_h - lin_h
            d_t = acc_t - lin_t
            out[..., 0] = d_h
            out[..., 1] = d_t
            out[..., 2:4] = self.g_h * d_h[..., None] + self.g_t * d_t[..., None]
        if need_signals:
            n_x = p.n_x
            lead = x.shape[:-1]
            sig = (x.reshape(-1, n_x) @ self.S[:n_x]).reshape(lead + (-1,))
            sig = sig + (u @ self.S[n_x:])
            if self.struct_nl:
                phi0 = p.wagner.phi0
                i = self.idx
                sig[..., i["h_ddot_b"]] += d_h
                sig[..., i["theta_ddot"]] += d_t
                sig[..., i["zW_dot_hdot_b"]] += phi0 * d_h
                sig[..., i["zW_dot_theta_dot"]] += phi0 * d_t
            aero = out[..., -2:]
            for (_, term), c_nl in zip(self.nl, self.coef_nl, strict=True):
                n0, p0 = term.factors[0]
                v = sig[..., self.idx[n0]] ** p0
                for n, pw in term.factors[1:]:
                    v = v * sig[..., self.idx[n]] ** pw
                aero += c_nl * v[..., None]
        return out, acc_h, acc_t


def _linear_part(plant: _Plant, coef: NDArray) -> tuple[NDArray, NDArray]:
    """(A_m (m, n_x, n_x), B_m (m, n_x, n_U)) by evaluating the linear right-hand side on unit vectors."""
    n_x = plant.n_x
    n = n_x + _N_U
    eye = np.eye(n)
    x = np.broadcast_to(eye[:, :n_x], (coef.shape[0], n, n_x))
    u = eye[None, :, n_x:]
    dx, _, _ = _rhs(plant, coef, x, u, linear=True)  # (m, n, n_x): row j = column j of [A B]
    AB = np.swapaxes(dx, -1, -2)
    return AB[..., :n_x], AB[..., n_x:]


def linearized_rom(
    terms: Sequence[str],
    coefficients: NDArray,
    *,
    structure: Structure,
    ref: Reference,
    wagner: IndicialFunction = WAGNER_JONES,
    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
    mode: Mode = "free",
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The linear part ``(A_m, B_m)`` of the ROM per model (module docstring: state and input order).

    coefficients (n_models, 2, n_terms) or (2, n_terms); returns A (n_models, n_x, n_x) in 1/s and
    B (n_models, n_x, 10). Nonlinear library terms are dropped; the structure is linearized at theta = 0.
    Use it e.g. to screen candidate models for stability before simulating them.
    """
    plant, coef = _prepare(terms, coefficients, structure, ref, wagner, kuessner, mode, False)
    return _linear_part(plant, coef)


def max_growth_rate(A: NDArray) -> NDArray[np.float64]:
    """Largest real part of the eigenvalues of each A (..., n, n), 1/s: < 0 means asymptotically stable."""
    return np.max(np.linalg.eigvals(A).real, axis=-1)


def _inputs(plant: _Plant, cases: Sequence[CaseForcing]) -> tuple[NDArray, float, NDArray]:
    """(U (c, n_t, n_U) zero-padded, dt, n_samples) after checking the grids."""
    if len(cases) == 0:
        raise ValueError("no cases given")
    dts = []
    for i, case in enumerate(cases):
        d = np.diff(case.t)
        if abs(case.t[0]) > 1e-12 * max(1.0, abs(case.t[-1])):
            raise ValueError(f"case {i}: t[0] must be 0 (the ROM starts there), got {case.t[0]}")
        if np.any(d <= 0) or np.max(np.abs(d - d.mean())) > 1e-9 * d.mean():
            raise ValueError(f"case {i}: t must be uniform")
        dts.append((case.t[-1] - case.t[0]) / (len(case.t) - 1))
    dt = float(dts[0])
    if any(abs(d - dt) > 1e-9 * dt for d in dts):
        raise ValueError(f"all cases must share the same dt, got {sorted(set(dts))}")
    n_samples = np.array([len(c.t) for c in cases], dtype=np.int64)
    U = np.zeros((len(cases), int(n_samples.max()), _N_U))
    u_inf, b = plant.ref.u_inf, plant.ref.b
    for i, case in enumerate(cases):
        n = n_samples[i]
        U[i, :n, 0] = case.u_g / u_inf
        U[i, :n, 1] = case.u_g_dot / u_inf
        if case.extra_loads is not None:
            U[i, :n, 2:4] = case.extra_loads
        if plant.mode == "prescribed":
            if case.motion is None or any(k not in case.motion for k in MOTION_KEYS):
                raise ValueError(f"case {i}: mode='prescribed' needs motion with keys {MOTION_KEYS}")
            m = case.motion
            U[i, :n, 4] = m["theta"]
            U[i, :n, 5] = m["theta_dot"]
            U[i, :n, 6] = m["h_dot"] / b
            U[i, :n, 7] = m["h_ddot"] / b
            U[i, :n, 8] = m["theta_ddot"]
        U[i, :n, 9] = 1.0
    return U, dt, n_samples


def _prepare(terms: Sequence[str], coefficients: NDArray, structure: Structure, ref: Reference,
             wagner: IndicialFunction, kuessner: IndicialFunction, mode: str, nonlinear: bool
             ) -> tuple[_Plant, NDArray]:
    if mode not in ("free", "prescribed", "clamped"):
        raise ValueError(f"mode must be 'free', 'prescribed' or 'clamped', got {mode!r}")
    parsed = tuple(t if isinstance(t, Term) else parse_term(t) for t in terms)
    coef = np.asarray(coefficients, dtype=float)
    if coef.ndim == 2:
        coef = coef[None]
    if coef.ndim != 3 or coef.shape[1:] != (2, len(parsed)):
        raise ValueError(f"coefficients must have shape (n_models, 2, {len(parsed)}), got {coef.shape}")
    plant = _Plant(structure, ref, wagner, kuessner, mode, bool(nonlinear), parsed)
    return plant, coef


def _outputs_from_state(plant: _Plant, x: NDArray, u: NDArray, acc_h: NDArray, acc_t: NDArray
                        ) -> dict[str, NDArray]:
    b = plant.ref.b
    out = {"dCL": x[..., 4] + u[..., 2], "dCM": x[..., 5] + u[..., 3]}
    if plant.mode == "free":
        out.update(h=x[..., 0] * b, theta=x[..., 1], h_dot=x[..., 2] * b, theta_dot=x[..., 3],
                   h_ddot=acc_h * b, theta_ddot=acc_t)
    return out


def _motion_outputs(plant: _Plant, cases: Sequence[CaseForcing], n_models: int, n_t: int
                    ) -> dict[str, NDArray]:
    """Outputs of prescribed / clamped modes that do not depend on the model (n_models, n_cases, n_t)."""
    out = {}
    for key in MOTION_KEYS:
        arr = np.full((n_models, len(cases), n_t), np.nan)
        for i, case in enumerate(cases):
            n = len(case.t)
            arr[:, i, :n] = case.motion[key][None, :] if plant.mode == "prescribed" else 0.0
        out[key] = arr
    return out


def coupled_rom(
    terms: Sequence[str],
    coefficients: NDArray,
    cases: Sequence[CaseForcing],
    *,
    structure: Structure,
    ref: Reference,
    wagner: IndicialFunction = WAGNER_JONES,
    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
    mode: Mode = "free",
    nonlinear_structure: bool = True,
    outputs: Sequence[str] = OUTPUTS,
    divergence_bound: float = DIVERGENCE_BOUND,
) -> RomResult:
    """Simulate n_models gust-load models on n_cases forcings, all in one batched integration.

    terms: n_terms term names shared by all models; coefficients: (n_models, 2, n_terms) (or (2, n_terms));
    cases: forcings on uniform grids with the SAME dt (lengths may differ: padded, NaN past each end).
    mode: "free" integrates Eq. 1 coupled with the model; "prescribed" feeds the measured motion of
    each case to the model (no Eq. 1); "clamped": no motion at all.
    outputs: which RomResult fields to fill (others None) -- pass ("dCL", "dCM") to save memory for big
    batches. A (model, case) whose state becomes non-finite or exceeds ``divergence_bound`` is flagged in
    ``diverged`` (outputs NaN from then on); nothing is raised.
    """
    plant, coef = _prepare(terms, coefficients, structure, ref, wagner, kuessner, mode, nonlinear_structure)
    bad_out = sorted(set(outputs) - set(OUTPUTS))
    if bad_out:
        raise ValueError(f"unknown outputs {bad_out}; known: {OUTPUTS}")
    U, dt, n_samples = _inputs(plant, cases)
    n_m, n_c, n_t, n_x = coef.shape[0], len(cases), U.shape[1], plant.n_x

    import scipy.linalg  # lazy: importing scipy.linalg costs CLI start-up on every run

    A, B = _linear_part(plant, coef)
    # exact FOH discretization: expm([[A, I, 0], [0, 0, I], [0, 0, 0]] dt) per model
    G = np.zeros((3 * n_x, 3 * n_x))
    G[:n_x, n_x:2 * n_x] = np.eye(n_x)
    G[n_x:2 * n_x, 2 * n_x:] = np.eye(n_x)
    Phi = np.empty((n_m, n_x, n_x))
    Gam0 = np.empty((n_m, n_x, n_x))
    Gam1 = np.empty((n_m, n_x, n_x))
    finite = np.all(np.isfinite(A), axis=(1, 2))
    with np.errstate(all="ignore"):
        for m in range(n_m):
            if not finite[m]:
                continue
            G[:n_x, :n_x] = A[m]
            E = scipy.linalg.expm(G * dt)
            Phi[m] = E[:n_x, :n_x]
            Gam1[m] = E[:n_x, 2 * n_x:] / dt
            Gam0[m] = E[:n_x, n_x:2 * n_x] - Gam1[m]
        W = np.concatenate([Phi, Gam0 @ B, Gam1 @ B], axis=2)  # (m, n_x, n_x + 2 n_U)
    finite &= np.all(np.isfinite(W), axis=(1, 2))
    W[~finite] = 0.0
    Wt = np.ascontiguousarray(np.swapaxes(W, 1, 2))

    want = [o for o in OUTPUTS if o in outputs]
    state_outputs = {"dCL", "dCM"} if mode != "free" else set(OUTPUTS)
    store = {o: np.empty((n_m, n_c, n_t)) for o in want if o in state_outputs}  # NaN-filled in _finish
    div_step = np.full((n_m, n_c), n_t, dtype=np.int64)
    div_step[~finite, :] = 1
    need_acc = mode == "free" and ("h_ddot" in want or "theta_ddot" in want)
    remainder = _FastRemainder(plant, coef) if plant.has_remainder else None
    if remainder is not None:
        rows = remainder.rows
        G0t = np.ascontiguousarray(np.swapaxes(Gam0[:, :, rows], 1, 2))  # (m, k, n_x)
        G1t = np.ascontiguousarray(np.swapaxes(Gam1[:, :, rows], 1, 2))
        G0t[~finite] = 0.0
        G1t[~finite] = 0.0
    b = ref.b

    # outputs are collected per step in (chunk, m, c) buffers and flushed as blocks into (m, c, n_t):
    # one cache-friendly transposed copy instead of a strided write per step
    chunk = 64
    bufs = {o: np.empty((chunk, n_m, n_c)) for o in store}

    def flush(n_end: int) -> None:
        k = (n_end - 1) % chunk + 1
        for o, arr in store.items():
            arr[:, :, n_end - k:n_end] = np.moveaxis(bufs[o][:k], 0, -1)

    def record(n: int, xv: NDArray, uv: NDArray, ah: NDArray | None, at: NDArray | None) -> None:
        if not store:
            return
        if need_acc and ah is None:
            _, ah, at = _rhs(plant, coef, xv, uv, linear=not plant.nonlinear)
        j = n % chunk
        if "dCL" in store:
            np.add(xv[..., 4], uv[..., 2], out=bufs["dCL"][j])
        if "dCM" in store:
            np.add(xv[..., 5], uv[..., 3], out=bufs["dCM"][j])
        if mode == "free":
            for o, k, scale in (("h", 0, b), ("theta", 1, 1.0), ("h_dot", 2, b), ("theta_dot", 3, 1.0)):
                if o in store:
                    np.multiply(xv[..., k], scale, out=bufs[o][j])
            if "h_ddot" in store:
                np.multiply(ah, b, out=bufs["h_ddot"][j])
            if "theta_ddot" in store:
                bufs["theta_ddot"][j] = at
        if j == chunk - 1 or n == n_t - 1:
            flush(n + 1)

    x = np.zeros((n_m, n_c, n_x))
    bound = divergence_bound
    with np.errstate(all="ignore"):
        u_n = U[None, :, 0, :]
        ah = at = None
        if remainder is not None:
            r_n, ah, at = remainder(x, u_n)
        record(0, x, u_n, ah, at)
        buf = np.empty((n_m, n_c, n_x + 2 * _N_U))
        for n in range(n_t - 1):
            u_next = U[None, :, n + 1, :]
            buf[..., :n_x] = x
            buf[..., n_x:n_x + _N_U] = u_n
            buf[..., n_x + _N_U:] = u_next
            x = np.matmul(buf, Wt)
            if remainder is not None:
                x += np.matmul(r_n, G0t)
                r_pred, _, _ = remainder(x + np.matmul(r_n, G1t), u_next)
                x += np.matmul(r_pred, G1t)
                r_n, ah, at = remainder(x, u_next)
            # cheap divergence check on the loads every step, on the whole state every 64 steps
            bad = ~(np.abs(x[..., 4]) <= bound) | ~(np.abs(x[..., 5]) <= bound)
            if n % 64 == 63 or n == n_t - 2:
                bad |= ~(np.abs(x) <= bound).all(axis=-1)
            if bad.any():
                newly = bad & (div_step > n + 1)
                div_step[newly] = n + 1
                x[bad] = 0.0
                if remainder is not None:
                    r_n[bad] = 0.0
            record(n + 1, x, u_next, ah, at)
            u_n = u_next

    return _finish(plant, cases, store, want, div_step, n_samples, n_m, n_t, dt)


def _finish(plant: _Plant, cases: Sequence[CaseForcing], store: dict[str, NDArray], want: list[str],
            div_step: NDArray, n_samples: NDArray, n_m: int, n_t: int, dt: float) -> RomResult:
    """Arrays in ``store`` are (n_models, n_cases, n_t); NaN past each case's end / from divergence on."""
    if plant.mode != "free":
        motion = _motion_outputs(plant, cases, n_m, n_t)
        store.update({k: v for k, v in motion.items() if k in want})
    steps = np.arange(n_t)[None, None, :]
    invalid = (steps >= n_samples[None, :, None]) | (steps >= div_step[:, :, None])
    fields: dict[str, NDArray | None] = {}
    for o in OUTPUTS:
        if o in store:
            arr = store[o]
            arr[invalid] = np.nan
            fields[o] = arr
        else:
            fields[o] = None
    diverged = div_step < np.minimum(n_samples[None, :], n_t)
    return RomResult(t=np.arange(n_t) * dt, diverged=diverged, n_samples=n_samples, **fields)


def coupled_rom_reference(
    terms: Sequence[str],
    coefficients: NDArray,
    cases: Sequence[CaseForcing],
    *,
    structure: Structure,
    ref: Reference,
    wagner: IndicialFunction = WAGNER_JONES,
    kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS,
    mode: Mode = "free",
    nonlinear_structure: bool = True,
    outputs: Sequence[str] = OUTPUTS,
    divergence_bound: float = DIVERGENCE_BOUND,
    rtol: float = 1e-10,
    atol: float = 1e-14,
    stack_cases: bool = False,
) -> RomResult:
    """The same ROM integrated by ``scipy.integrate.solve_ivp`` (DOP853) for ONE model.

    Inputs are interpolated linearly between the samples, exactly as in :func:`coupled_rom`, so both
    integrate the same ODE. ``stack_cases=False`` (default, the naive baseline): one solve_ivp call per
    case; ``True``: all cases stacked into one ODE (one call, same error control per component; faster
    for tests because the cases share the grid and so the input kinks). Returns n_models = 1.
    """
    from scipy.integrate import solve_ivp  # lazy: scipy.integrate costs CLI start-up on every run

    plant, coef = _prepare(terms, coefficients, structure, ref, wagner, kuessner, mode, nonlinear_structure)
    if coef.shape[0] != 1:
        raise ValueError("coupled_rom_reference simulates one model")
    U, dt, n_samples = _inputs(plant, cases)
    n_c, n_t, n_x = len(cases), U.shape[1], plant.n_x
    want = [o for o in OUTPUTS if o in outputs]
    state_outputs = {"dCL", "dCM"} if mode != "free" else set(OUTPUTS)
    store = {o: np.full((1, n_c, n_t), np.nan) for o in want if o in state_outputs}
    div_step = np.full((1, n_c), n_t, dtype=np.int64)
    groups = [list(range(n_c))] if stack_cases else [[i] for i in range(n_c)]
    for group in groups:
        n = int(n_samples[group].max())
        Ug = U[group, :n]  # (g, n, n_U)

        def u_at(t: float, Ug: NDArray = Ug, n: int = n) -> NDArray:
            pos = min(max(t / dt, 0.0), n - 1.0)
            k = min(int(pos), n - 2)
            frac = pos - k
            return Ug[:, k] + frac * (Ug[:, k + 1] - Ug[:, k])

        def fun(t: float, y: NDArray, u_at=u_at, g: int = len(group)) -> NDArray:
            dx, _, _ = _rhs(plant, coef, y.reshape(1, g, n_x), u_at(t)[None], linear=False)
            return dx.ravel()

        def blowup(t: float, y: NDArray) -> float:
            return divergence_bound - np.max(np.abs(y))

        blowup.terminal = True  # type: ignore[attr-defined]
        t_eval = np.arange(n) * dt
        with np.errstate(all="ignore"):
            sol = solve_ivp(fun, (0.0, t_eval[-1]), np.zeros(len(group) * n_x), method="DOP853",
                            t_eval=t_eval, rtol=rtol, atol=atol, events=blowup)
        ys = sol.y.T.reshape(-1, len(group), n_x)  # (m, g, n_x)
        m = ys.shape[0]
        finite = np.all(np.isfinite(ys), axis=(1, 2))
        if not finite.all():
            m = int(np.argmin(finite))
        for j, i in enumerate(group):
            ni = int(n_samples[i])
            if m < ni:
                div_step[0, i] = m
            mi = min(m, ni)
            xs = ys[None, :mi, j]
            us = U[i, :mi][None]
            _, ah, at = _rhs(plant, coef, xs, us, linear=False)
            vals = _outputs_from_state(plant, xs, us, ah, at)
            for o, arr in store.items():
                arr[0, i, :mi] = vals[o][0]
    return _finish(plant, cases, store, want, div_step, n_samples, 1, n_t, dt)
