"""The equations of the coupled structural-aerodynamic ROM: Eq. 1 + a SINDYc gust-load model.

Augmented state (per model and case), in this order::

    [h/b, theta, h'/b, theta', dCL, dCM, w_W(theta) (n_W), w_W(h'/b) (n_W), w_W(theta') (n_W), w_K (n_K)]

and the known inputs per case::

    [u_g/u_inf, u_g'/u_inf, extra dCL, extra dCM, theta, theta', h'/b, h''/b, theta'' (prescribed only), 1]

so ``dx/dt = A_m x + B_m u(t) + r(x, u)``: A_m, B_m are the exact linear part for each model (the
structure linearized at theta = 0 and the linear library terms, :func:`linear_part`), r the small
remainder (the sin/cos/gravity terms of Eq. 1 and the nonlinear library terms, :class:`FastRemainder`).
:func:`rhs` is the whole right-hand side, written once; the integrators of :mod:`svgpipe.physics.rom`
and the tests use it. The Wagner and Kuessner convolutions are exact state-space filters.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES, IndicialFunction
from svgpipe.physics.reference import Reference
from svgpipe.physics.rom_types import Mode
from svgpipe.physics.structure import Structure, structural_accelerations
from svgpipe.physics.term_registry import (
    APPARENT_MASS_ACCELERATIONS,
    library_signal,
    library_signals,
    signal_names,
)
from svgpipe.physics.terms import Term, parse_term

N_INPUTS = 10
"""length of the known-input vector u (see the module docstring)"""

@dataclass(frozen=True, eq=False)
class Plant:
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

    @cached_property
    def apparent_mass(self) -> tuple[tuple[int, int], ...]:
        """(term index, acceleration index: 0 h''/b, 1 theta'') of the model's apparent-mass terms (the term
        registry's ``apparent_mass`` signals h'''/b, theta''': their coefficients are feed-throughs of the
        accelerations into the loads, module docstring)."""
        out = []
        for j, t in enumerate(self.terms):
            for name, _ in t.factors:
                acc = library_signal(name).apparent_mass
                if acc and not t.is_linear:
                    raise ValueError(f"apparent-mass signal {name!r} enters the ROM only linearly, not in {t}")
                if acc:
                    out.append((j, APPARENT_MASS_ACCELERATIONS.index(acc)))
        return tuple(out)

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


SIGNAL_ORDER: tuple[str, ...] = signal_names()
"""The library signals in the registry's order at import (:func:`svgpipe.physics.term_registry.signal_names`)."""


def apparent_mass_matrix(plant: Plant, coef: NDArray) -> NDArray | None:
    """(m, 2, 2) ``C[m, load, acc]``: the apparent-mass coefficients (s^2) of each model as a matrix from the
    accelerations (h''/b, theta'') to the loads (dCL, dCM); None when the plant has no apparent-mass term."""
    if not plant.apparent_mass:
        return None
    C = np.zeros(coef.shape[:-1] + (2,))
    for j, k in plant.apparent_mass:
        C[..., :, k] += coef[..., :, j]
    return C


def _solve_loop(plant: Plant, state: tuple[NDArray, ...], L0: NDArray, M0: NDArray, C: NDArray, nonlinear: bool
                ) -> tuple[NDArray, NDArray]:
    """The accelerations of Eq. 1 when the loads hold the apparent mass ``C`` (..., 2, 2): Eq. 1 is affine in the
    loads, ``a = a0 + J (L, M)``, with ``(L, M) = (L0, M0) + C a``; so ``(I - J C) a = a0(L0, M0)``, solved in
    closed form per point (J from two more evaluations of Eq. 1 at unit load steps, as synth.potential does)."""
    s, ref = plant.structure, plant.ref
    f0, f1, f2 = (structural_accelerations(s, ref, *state, L0 + dl, M0 + dm, nonlinear=nonlinear)
                  for dl, dm in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)))
    a0h, a0t = f0
    lh, lt = f1[0] - a0h, f1[1] - a0t
    mh, mt = f2[0] - a0h, f2[1] - a0t
    c00, c01, c10, c11 = C[..., 0, 0], C[..., 0, 1], C[..., 1, 0], C[..., 1, 1]
    m11, m12 = 1.0 - (lh * c00 + mh * c10), -(lh * c01 + mh * c11)
    m21, m22 = -(lt * c00 + mt * c10), 1.0 - (lt * c01 + mt * c11)
    det = m11 * m22 - m12 * m21
    return (m22 * a0h - m12 * a0t) / det, (m11 * a0t - m21 * a0h) / det


def _core(plant: Plant, x: NDArray, u: NDArray, *, linear: bool, am: NDArray | None = None
          ) -> tuple[dict[str, NDArray], dict[str, NDArray]]:
    """Signals of the library (every registered base signal, from the ROM quantities of
    :data:`svgpipe.physics.term_registry.ROM_QUANTITIES`) and the derivatives of the non-aero states, for
    x (..., n_x), u (..., n_U); ``am`` (..., 2, 2) the apparent-mass matrix (:func:`apparent_mass_matrix`,
    broadcast against x's leading axes): the gust-model loads are then ``x[4:6] + am (h''/b, theta'')``, and in
    mode free the accelerations solve the loop with Eq. 1 exactly. ``rates["loads"]``: those loads."""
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
        if am is None:
            acc_h, acc_t = structural_accelerations(
                p.structure, p.ref, hb, th, hbd, thd, dCL + u[..., 2], dCM + u[..., 3],
                nonlinear=p.nonlinear and not linear)
        else:
            acc_h, acc_t = _solve_loop(p, (hb, th, hbd, thd), dCL + u[..., 2], dCM + u[..., 3], am,
                                       p.nonlinear and not linear)
        th, thd, hbd = th + zero, thd + zero, hbd + zero
    elif p.mode == "prescribed":
        th, thd, hbd, acc_h, acc_t = (u[..., k] + zero for k in (4, 5, 6, 7, 8))
    else:
        th = thd = hbd = acc_h = acc_t = zero
    if am is not None:  # the apparent-mass loads: feed-through of the accelerations (zero in mode clamped)
        dCL = dCL + am[..., 0, 0] * acc_h + am[..., 0, 1] * acc_t
        dCM = dCM + am[..., 1, 0] * acc_h + am[..., 1, 1] * acc_t
    i0 = 6
    dw_th, zW_th = _filter_dot(p.wagner, x[..., i0:i0 + nW], th, aW, cW, thd)
    dw_hb, zW_hb = _filter_dot(p.wagner, x[..., i0 + nW:i0 + 2 * nW], hbd, aW, cW, acc_h)
    dw_td, zW_td = _filter_dot(p.wagner, x[..., i0 + 2 * nW:i0 + 3 * nW], thd, aW, cW, acc_t)
    dw_K, zK = _filter_dot(p.kuessner, x[..., i0 + 3 * nW:], ug, aK, cK, ugd)
    q = {"dCL": dCL, "dCM": dCM, "theta": th, "theta_dot": thd, "hdot_b": hbd, "h_ddot_b": acc_h + zero,
         "theta_ddot": acc_t + zero, "zW_theta": zW_th, "zW_hdot_b": zW_hb, "zW_theta_dot": zW_td,
         "ug_uinf": ug, "ug_dot_uinf": ugd, "zK": zK}
    signals = {s.name: s.rom(q) for s in library_signals()}
    rates = {"hbd": hbd, "thd": thd, "acc_h": q["h_ddot_b"], "acc_t": q["theta_ddot"], "dw_th": dw_th, "dw_hb": dw_hb,
             "dw_td": dw_td, "dw_K": dw_K, "loads": (dCL, dCM)}
    return signals, rates


def rhs(plant: Plant, coef: NDArray, x: NDArray, u: NDArray, *, linear: bool
         ) -> tuple[NDArray, NDArray, NDArray]:
    """dx/dt for x (m, c, n_x), u (m or 1, c, n_U), coef (m, 2, n_terms).

    linear=True: the linear part only (structure linearized, nonlinear terms dropped, the bias term
    multiplied by the input channel 9 so that the map is linear in (x, u)).
    Returns (dx, h''/b, theta'').
    """
    p = plant
    nW = p.nW
    signals, rates = _core(p, x, u, linear=linear, am=_am_of(p, coef))
    shape = rates["acc_h"].shape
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
        dx[..., 2], dx[..., 3] = rates["acc_h"], rates["acc_t"]
    else:
        dx[..., 0:4] = 0.0
    dx[..., 4:6] = aero
    i0 = 6
    dx[..., i0:i0 + nW] = rates["dw_th"]
    dx[..., i0 + nW:i0 + 2 * nW] = rates["dw_hb"]
    dx[..., i0 + 2 * nW:i0 + 3 * nW] = rates["dw_td"]
    dx[..., i0 + 3 * nW:] = rates["dw_K"]
    return dx, rates["acc_h"], rates["acc_t"]


def refuse_apparent_mass(plant: Plant, coef: NDArray, what: str) -> None:
    """ValueError when a model has non-zero apparent-mass coefficients: for the consumers of the ROM that read the
    loads as the states dCL, dCM (``what`` names the consumer) and do not have the feed-through yet."""
    C = apparent_mass_matrix(plant, coef)
    if C is not None and np.any(C != 0):
        names = [str(plant.terms[j]) for j, _ in plant.apparent_mass]
        raise ValueError(f"{what} does not support apparent-mass terms ({', '.join(names)}: their loads are a "
                         "feed-through of the accelerations); simulate such a model with svgpipe simulate")


def _am_of(plant: Plant, coef: NDArray) -> NDArray | None:
    """The apparent-mass matrix of ``coef`` (m, 2, n_terms) broadcast over the cases: (m, 1, 2, 2), or None."""
    C = apparent_mass_matrix(plant, coef)
    return None if C is None else C[:, None]


def gust_loads(plant: Plant, coef: NDArray, x: NDArray, u: NDArray, *, linear: bool) -> tuple[NDArray, NDArray]:
    """The gust model's loads (dCL, dCM) at x (m, c, n_x), u (m or 1, c, n_U), WITHOUT the extra loads: the states
    ``x[4:6]`` plus the apparent-mass feed-through (module docstring). ``linear``: Eq. 1 linearized."""
    C = _am_of(plant, coef)
    if C is None:
        return x[..., 4], x[..., 5]
    _, rates = _core(plant, x, u, linear=linear, am=C)
    return rates["loads"]


def load_matrices(plant: Plant, coef: NDArray) -> tuple[NDArray, NDArray]:
    """(Cx (m, n_x, 2), Du (m, n_U, 2)): the linear ROM's gust-model loads ``x Cx + u Du`` (:func:`gust_loads`
    with Eq. 1 linearized), by evaluating them on unit vectors."""
    n_x = plant.n_x
    eye = np.eye(n_x + N_INPUTS)
    x = np.broadcast_to(eye[:, :n_x], (coef.shape[0], n_x + N_INPUTS, n_x))
    dl, dm = gust_loads(plant, coef, x, eye[None, :, n_x:], linear=True)  # (m, n_x + n_U)
    both = np.stack([dl, dm], axis=-1)
    return both[:, :n_x], both[:, n_x:]


class FastRemainder:
    """r(x, u) = f(x, u) - A_m x - B_m u, computed only where it can be non-zero.

    Rows 2-3 (accelerations) carry the structural nonlinearity delta_acc = acc(theta) - acc_linear;
    rows 4-5 (aero) carry the linear terms' response to delta_acc plus the nonlinear library terms,
    whose signals come from one model-independent 2-D matmul. Own code (not rhs) because it is ~5x
    faster in the stepping loop; tests check it against solve_ivp of rhs. The degree-2 terms (products of
    two signals, the library's ``degree: 2``) enter through one product per model over ALL of the plant's
    degree-2 terms (a fixed size, so a model's result does not depend on its batch); other nonlinear terms
    one by one, left out where their coefficients are zero in every model of the batch (they add zero).
    """

    def __init__(self, plant: Plant, coef: NDArray) -> None:
        self.p = plant
        self.struct_nl = plant.nonlinear and plant.mode == "free"
        self.rows = np.array([2, 3, 4, 5] if self.struct_nl else [4, 5])
        C = apparent_mass_matrix(plant, coef)
        self.generic = C is not None and bool(np.any(C != 0))
        if self.generic:  # apparent mass: r = rhs - A x - B u (rhs solves the load loop; slower, exact)
            A, B = linear_part(plant, coef)
            self.coef, self.At, self.Bt = coef, np.swapaxes(A, 1, 2), np.swapaxes(B, 1, 2)
            return
        n_x = plant.n_x
        eye = np.eye(n_x + N_INPUTS)
        sig, _ = _core(plant, eye[:, :n_x], eye[:, n_x:], linear=True)  # each (n_x + n_U,)
        order = signal_names()
        self.S = np.stack([sig[k] for k in order], axis=1)  # (n_x + n_U, n_sig)
        idx = {k: i for i, k in enumerate(order)}
        quad = [(j, t) for j, t in enumerate(plant.terms) if t.degree == 2 and t.factors]
        self.q_i = np.array([idx[t.factors[0][0]] for _, t in quad], dtype=np.int64)
        self.q_j = np.array([idx[t.factors[-1][0]] for _, t in quad], dtype=np.int64)
        self.q_coef = np.ascontiguousarray(np.swapaxes(coef[:, :, [j for j, _ in quad]], 1, 2))  # (m, n_q, 2)
        self.nl = [(j, t) for j, t in enumerate(plant.terms)
                   if t.factors and not t.is_linear and t.degree != 2 and np.any(coef[..., j] != 0)]
        self.idx = idx
        phi0 = plant.wagner.phi0
        lin_coef = np.zeros_like(coef)
        for j, t in enumerate(plant.terms):
            if t.is_linear:
                lin_coef[..., j] = coef[..., j]
        names = [t.factors[0][0] if t.is_linear else None for t in plant.terms]

        def column(name: str) -> NDArray:
            return sum((lin_coef[..., j] for j, n in enumerate(names) if n == name), np.zeros(coef.shape[:2]))

        # each signal's sensitivity to the structural accelerations (the signals are linear in the ROM quantities;
        # h''/b and theta'' enter them directly and through the Wagner feed-through phi0)
        self.sens_h = _sensitivities({"h_ddot_b": 1.0, "zW_hdot_b": phi0})
        self.sens_t = _sensitivities({"theta_ddot": 1.0, "zW_theta_dot": phi0})
        # d(aero)/d(delta acc_h), d(aero)/d(delta acc_t): (m, 2)
        self.g_h = sum((c * column(n) for n, c in self.sens_h), np.zeros(coef.shape[:2]))[:, None, :]
        self.g_t = sum((c * column(n) for n, c in self.sens_t), np.zeros(coef.shape[:2]))[:, None, :]
        self.coef_nl = [coef[:, None, :, j] for j, _ in self.nl]  # each (m, 1, 2)
        s, ref = plant.structure, plant.ref
        self.kL = ref.q * ref.S / (s.mass * ref.b)
        self.kM = ref.q * ref.S * ref.chord / (s.mass * ref.b**2)

    def __call__(self, x: NDArray, u: NDArray) -> tuple[NDArray, NDArray | None, NDArray | None]:
        if self.generic:
            dx, acc_h, acc_t = rhs(self.p, self.coef, x, u, linear=False)
            r = dx - np.matmul(x, self.At) - np.matmul(u, self.Bt)
            return r[..., self.rows], (acc_h if self.struct_nl else None), (acc_t if self.struct_nl else None)
        p, s = self.p, self.p.structure
        out = np.zeros(x.shape[:-1] + (len(self.rows),))
        acc_h = acc_t = None
        need_signals = bool(self.nl) or self.q_i.size > 0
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
                for (n, c), d in [*((e, d_h) for e in self.sens_h), *((e, d_t) for e in self.sens_t)]:
                    sig[..., self.idx[n]] += d if c == 1.0 else c * d
            aero = out[..., -2:]
            if self.q_i.size:
                aero += np.matmul(sig[..., self.q_i] * sig[..., self.q_j], self.q_coef)
            for (_, term), c_nl in zip(self.nl, self.coef_nl, strict=True):
                n0, p0 = term.factors[0]
                v = sig[..., self.idx[n0]] ** p0
                for n, pw in term.factors[1:]:
                    v = v * sig[..., self.idx[n]] ** pw
                aero += c_nl * v[..., None]
        return out, acc_h, acc_t


def _sensitivities(quantities: dict[str, float]) -> list[tuple[str, float]]:
    """(signal, d signal / d a) of the registered signals that depend on a, where a changes the ROM quantities
    by ``quantities`` (d quantity / d a), from each signal's weights on the quantities (term registry)."""
    out = [(s.name, sum(w * quantities.get(k, 0.0) for k, w in s.rom_weights().items())) for s in library_signals()]
    return [(n, c) for n, c in out if c != 0.0]


def linear_part(plant: Plant, coef: NDArray) -> tuple[NDArray, NDArray]:
    """(A_m (m, n_x, n_x), B_m (m, n_x, n_U)) by evaluating the linear right-hand side on unit vectors."""
    n_x = plant.n_x
    n = n_x + N_INPUTS
    eye = np.eye(n)
    x = np.broadcast_to(eye[:, :n_x], (coef.shape[0], n, n_x))
    u = eye[None, :, n_x:]
    dx, _, _ = rhs(plant, coef, x, u, linear=True)  # (m, n, n_x): row j = column j of [A B]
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
    plant, coef = prepare(terms, coefficients, structure, ref, wagner, kuessner, mode, False)
    return linear_part(plant, coef)


def max_growth_rate(A: NDArray) -> NDArray[np.float64]:
    """Largest real part of the eigenvalues of each A (..., n, n), 1/s: < 0 means asymptotically stable."""
    return np.max(np.linalg.eigvals(A).real, axis=-1)




def prepare(terms: Sequence[str], coefficients: NDArray, structure: Structure, ref: Reference,
             wagner: IndicialFunction, kuessner: IndicialFunction, mode: str, nonlinear: bool
             ) -> tuple[Plant, NDArray]:
    if mode not in ("free", "prescribed", "clamped"):
        raise ValueError(f"mode must be 'free', 'prescribed' or 'clamped', got {mode!r}")
    parsed = tuple(t if isinstance(t, Term) else parse_term(t) for t in terms)
    coef = np.asarray(coefficients, dtype=float)
    if coef.ndim == 2:
        coef = coef[None]
    if coef.ndim != 3 or coef.shape[1:] != (2, len(parsed)):
        raise ValueError(f"coefficients must have shape (n_models, 2, {len(parsed)}), got {coef.shape}")
    plant = Plant(structure, ref, wagner, kuessner, mode, bool(nonlinear), parsed)
    return plant, coef


def outputs_from_state(plant: Plant, x: NDArray, u: NDArray, acc_h: NDArray, acc_t: NDArray,
                       coef: NDArray | None = None) -> dict[str, NDArray]:
    """The ROM outputs at x, u; ``coef``: the model's, needed for its apparent-mass loads (:func:`gust_loads`)."""
    b = plant.ref.b
    dl, dm = (x[..., 4], x[..., 5]) if coef is None else gust_loads(plant, coef, x, u, linear=not plant.nonlinear)
    out = {"dCL": dl + u[..., 2], "dCM": dm + u[..., 3]}
    if plant.mode == "free":
        out.update(h=x[..., 0] * b, theta=x[..., 1], h_dot=x[..., 2] * b, theta_dot=x[..., 3],
                   h_ddot=acc_h * b, theta_ddot=acc_t)
    return out
