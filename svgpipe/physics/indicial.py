"""Indicial (step-response) functions of unsteady thin-airfoil theory and their exact filters.

An indicial function is ``phi(s) = 1 - sum_i A_i exp(-beta_i s)`` for reduced time ``s >= 0``
(``s = u_inf t / b``, see :mod:`svgpipe.physics.reference`) and 0 for ``s < 0``. Its impulse
response (in physical time) is ``h(t) = phi0 delta(t) + sum_i A_i beta_i (u_inf/b) exp(-beta_i u_inf t / b)``
with the feed-through ``phi0 = phi(0+) = 1 - sum_i A_i``.

The Duhamel integral ``z = y * h`` is realised exactly as the linear filter

    z = phi0 y + sum_i w_i,      w_i' = -a_i w_i + A_i a_i y,      a_i = beta_i u_inf / b,

with zero states at ``t[0]`` (``y`` is taken as 0 before ``t[0]``: a jump to ``y[0]`` at ``t[0]``
gives ``z[0] = phi0 y[0]``).

Between samples the input is held as a function's :attr:`IndicialFunction.hold` says: ``"linear"`` (first-order
hold, the default) or ``"cubic"``: the not-a-knot cubic spline through the samples (:func:`spline_slopes`, exact
integrals of the lag against the cubic Hermite pieces, :func:`hermite_coefficients`). The linear hold's error is
O((omega dt)^2) of a signal's content at omega (0.5 % at omega dt = 0.25, a free wing's pitch mode at 2 ms),
the cubic's O((omega dt)^4): a fitted function's shape would absorb the first (``library.indicial: fit``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from svgpipe.physics.indicial_hold import cubic_lag_sensitivity, hermite_coefficients, spline_slopes, unit_lag
from svgpipe.physics.reference import Reference

HOLDS = ("linear", "cubic")


@dataclass(frozen=True)
class IndicialFunction:
    """``phi(s) = 1 - sum_i amplitudes[i] exp(-rates[i] s)``, s reduced time (dimensionless)."""

    name: str
    amplitudes: tuple[float, ...]
    rates: tuple[float, ...]
    hold: str = "linear"
    """How :func:`indicial_filter` holds a sampled input between samples: ``"linear"`` or ``"cubic"`` (module
    docstring); a discretization choice of the filter, not part of the function (model files do not store it)."""

    def __post_init__(self) -> None:
        if self.hold not in HOLDS:
            raise ValueError(f"{self.name}: hold must be one of {HOLDS}, got {self.hold!r}")
        object.__setattr__(self, "amplitudes", tuple(float(a) for a in self.amplitudes))
        object.__setattr__(self, "rates", tuple(float(r) for r in self.rates))
        if len(self.amplitudes) != len(self.rates):
            raise ValueError(f"{self.name}: {len(self.amplitudes)} amplitudes but {len(self.rates)} rates")
        if not all(np.isfinite(a) for a in self.amplitudes):
            raise ValueError(f"{self.name}: amplitudes must be finite")
        if not all(np.isfinite(r) and r > 0 for r in self.rates):
            raise ValueError(f"{self.name}: rates must be positive and finite")

    @property
    def n_states(self) -> int:
        return len(self.rates)

    @property
    def phi0(self) -> float:
        """Feed-through ``phi(0+) = 1 - sum A_i``."""
        return 1.0 - float(sum(self.amplitudes))

    def __call__(self, s: ArrayLike) -> NDArray[np.float64]:
        """phi(s) for reduced time s; 0 for s < 0."""
        s_arr = np.asarray(s, dtype=float)
        out = np.ones_like(s_arr)
        for a, r in zip(self.amplitudes, self.rates, strict=True):
            out = out - a * np.exp(-r * np.maximum(s_arr, 0.0))
        return np.where(s_arr >= 0.0, out, 0.0)

    def transfer(self, p: ArrayLike) -> NDArray[np.complex128]:
        """Transfer function in the reduced Laplace variable p (d/ds): ``phi0 + sum A_i beta_i/(p+beta_i)``.

        ``transfer(1j k)`` is the frequency response at reduced frequency k (for Wagner: the
        approximation of Theodorsen's C(k)).
        """
        p_arr = np.asarray(p, dtype=complex)
        out = np.full_like(p_arr, self.phi0)
        for a, r in zip(self.amplitudes, self.rates, strict=True):
            out = out + a * r / (p_arr + r)
        return out

    def foh_step(self, time_scale: float, h: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """``(e, c0, c1)`` of the filter's lag states over a step h (s) with the input linear over it:
        ``w_i(t + h) = e_i w_i(t) + c0_i y(t) + c1_i y(t + h)``; ``time_scale`` = u_inf / b (1/s) turns the
        rates (per unit s) into 1/s. The recursion :func:`indicial_filter` runs (:func:`foh_coefficients`)."""
        a = np.asarray(self.rates) * time_scale
        e, g0, g1 = foh_coefficients(a, np.asarray(h, dtype=float))
        c = np.asarray(self.amplitudes) * a
        return e, c * g0, c * g1

    def statespace(self, ref: Reference) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """``(A, B, C, D)`` of the PHYSICAL-time LTI filter whose step response is ``phi(u_inf t / b)``.

        State w (n_states,), ``w' = A w + B y``, ``z = C w + D y``; A in 1/s.
        """
        a = np.asarray(self.rates) * ref.time_scale
        A = np.diag(-a)
        B = (np.asarray(self.amplitudes) * a).reshape(-1, 1)
        C = np.ones((1, self.n_states))
        D = np.array([[self.phi0]])
        return A, B, C, D


WAGNER_JONES = IndicialFunction("wagner_jones", (0.165, 0.335), (0.0455, 0.3))
"""R.T. Jones' approximation of Wagner's function (phi0 = 0.5)."""

KUESSNER_SEARS_SPARKS = IndicialFunction("kuessner_sears_sparks", (0.5, 0.5), (0.13, 1.0))
"""Sears-Sparks approximation of Kuessner's function (psi0 = 0); time 0 = gust front at the leading edge."""

KUESSNER_3TERM = IndicialFunction("kuessner_3term", (0.236, 0.513, 0.171), (0.058, 0.364, 2.42))
"""Three-term fit of Kuessner's function (max error ~0.015 against exact; psi0 = 0.08)."""


def _phi1(x: NDArray) -> NDArray:
    """(1 - e^-x)/x, accurate for small x."""
    small = np.abs(x) < 1e-8
    xs = np.where(small, 1.0, x)
    return np.where(small, 1.0 - 0.5 * x, -np.expm1(-xs) / xs)


def _phi2(x: NDArray) -> NDArray:
    """(x - 1 + e^-x)/x^2, accurate for small x (series below 1e-3)."""
    small = np.abs(x) < 1e-3
    xs = np.where(small, 1.0, x)
    series = 0.5 - x / 6.0 + x**2 / 24.0 - x**3 / 120.0
    return np.where(small, series, (xs + np.expm1(-xs)) / xs**2)


def foh_coefficients(a: NDArray, h: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Exact first-order-hold step of ``w' = -a w + v`` with v linear over a step of length h.

    Returns ``(e, g0, g1)`` with ``w(t+h) = e w(t) + g0 v(t) + g1 v(t+h)``; broadcasting a against h.
    """
    x = a * h
    e = np.exp(-x)
    g1 = h * _phi2(x)
    g0 = h * _phi1(x) - g1
    return e, g0, g1


def _is_uniform(dt: NDArray) -> bool:
    return bool(dt.size == 0 or np.all(np.abs(dt - dt.mean()) <= 1e-9 * abs(dt.mean())))


def indicial_filter(
    fn: IndicialFunction,
    t: ArrayLike,
    y: ArrayLike,
    ref: Reference,
    *,
    y_dot: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Duhamel integral ``z = y * h`` of the indicial function ``fn`` and its time derivative.

    t: strictly increasing time grid (s), uniform or not, shape (n_t,).
    y: signal on t, shape (n_t,) or (n_t, n_signals) (filtered column-wise), any unit.
    y_dot: dy/dt on t (unit of y per second). Default ``numpy.gradient(y, t)`` (second-order; at the
        nodes of a piecewise-linear y on a uniform grid it is the mean of the two segment slopes).

    ``z`` is exact (to round-off) for y piecewise linear between the samples (first-order hold,
    exact exponential discretization; no truncated convolution), with zero filter states at t[0]; for y the
    cubic spline through them when ``fn.hold == "cubic"`` (module docstring; y_dot is not used for z).
    ``z_dot = phi0 y_dot + sum_i (-a_i w_i + A_i a_i y)``; it excludes the impulse ``phi0 y[0] delta(t-t0)``
    of the initial jump. Returns ``(z, z_dot)`` shaped like y.

    Speed: on a uniform grid the recursion runs in scipy.signal.lfilter (C); on a non-uniform grid a
    Python loop over steps (vectorized over modes and signals).
    """
    t_arr = np.asarray(t, dtype=float)
    y_arr = np.asarray(y, dtype=float)
    if t_arr.ndim != 1 or y_arr.shape[:1] != t_arr.shape:
        raise ValueError(f"y must have shape (n_t, ...) matching t {t_arr.shape}, got {y_arr.shape}")
    dt = np.diff(t_arr)
    if np.any(dt <= 0):
        raise ValueError("t must be strictly increasing")
    squeeze = y_arr.ndim == 1
    y2 = y_arr.reshape(len(t_arr), -1)
    if y_dot is None:
        yd2 = np.gradient(y2, t_arr, axis=0) if len(t_arr) > 1 else np.zeros_like(y2)
    else:
        yd2 = np.asarray(y_dot, dtype=float).reshape(y2.shape)
    a_all = np.asarray(fn.rates) * ref.time_scale
    z = fn.phi0 * y2
    z_dot = fn.phi0 * yd2
    n_t = len(t_arr)
    slopes = spline_slopes(t_arr, y2) if fn.hold == "cubic" and n_t > 1 else None
    for a, amp in zip(a_all, fn.amplitudes, strict=True):
        c = amp * a
        if n_t == 1:
            w = np.zeros_like(y2)
        elif slopes is not None:  # the cubic hold (indicial_hold): the step's forcing, then the same recursion
            h = (t_arr[-1] - t_arr[0]) / (n_t - 1) if _is_uniform(dt) else dt
            e, g0, g1, gd0, gd1 = (v if np.ndim(v) == 0 else v[:, None] for v in hermite_coefficients(a, h))
            g = np.zeros_like(y2)
            g[1:] = c * (g0 * y2[:-1] + g1 * y2[1:] + gd0 * slopes[:-1] + gd1 * slopes[1:])
            w = unit_lag(e, 0.0, 1.0, g) if np.ndim(e) == 0 else unit_lag(e[:, 0], 0 * e[:, 0], 1 + 0 * e[:, 0], g)
        elif _is_uniform(dt):
            h = (t_arr[-1] - t_arr[0]) / (n_t - 1)
            e, g0, g1 = foh_coefficients(np.asarray(a), np.asarray(h))
            g = c * (g0 * y2[:-1] + g1 * y2[1:])
            w = np.empty_like(y2)
            w[0] = 0.0
            from scipy.signal import lfilter  # lazy: scipy.signal costs ~0.4 s of CLI start-up

            w[1:] = lfilter([1.0], [1.0, -float(e)], g, axis=0)
        else:
            e, g0, g1 = foh_coefficients(np.asarray(a), dt)
            w = np.empty_like(y2)
            w[0] = 0.0
            for n in range(n_t - 1):
                w[n + 1] = e[n] * w[n] + c * (g0[n] * y2[n] + g1[n] * y2[n + 1])
        z = z + w
        z_dot = z_dot + (-a * w + c * y2)
    if squeeze:
        return z[:, 0], z_dot[:, 0]
    return z.reshape(y_arr.shape), z_dot.reshape(y_arr.shape)


def wagner_filter(
    t: ArrayLike,
    y: ArrayLike,
    ref: Reference,
    *,
    y_dot: ArrayLike | None = None,
    fn: IndicialFunction = WAGNER_JONES,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(z_W(y), dz_W/dt)``: y filtered by the Wagner impulse response (see :func:`indicial_filter`)."""
    return indicial_filter(fn, t, y, ref, y_dot=y_dot)


def kuessner_filter(
    t: ArrayLike,
    y: ArrayLike,
    ref: Reference,
    *,
    y_dot: ArrayLike | None = None,
    fn: IndicialFunction = KUESSNER_SEARS_SPARKS,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(z_K(y), dz_K/dt)``: y filtered by the Kuessner impulse response (see :func:`indicial_filter`).

    Time zero of a gust is the gust front reaching the leading edge (y = u_g/u_inf there).
    """
    return indicial_filter(fn, t, y, ref, y_dot=y_dot)


def theodorsen(k: ArrayLike) -> NDArray[np.complex128] | complex:
    """Theodorsen's function ``C(k) = H1(2)(k) / (H1(2)(k) + i H0(2)(k))`` (exact, Hankel functions), k > 0."""
    import scipy.special  # lazy: scipy.special costs CLI start-up

    k_arr = np.asarray(k, dtype=float)
    safe = np.where(k_arr > 0, k_arr, 1.0)
    h1 = scipy.special.hankel2(1, safe)
    h0 = scipy.special.hankel2(0, safe)
    out = np.where(k_arr > 0, h1 / (h1 + 1j * h0), 1.0 + 0j)  # C(0) = 1 (limit)
    return complex(out) if out.ndim == 0 else out


def jones_C(k: ArrayLike) -> NDArray[np.complex128] | complex:
    """R.T. Jones' approximation of C(k): the frequency response of WAGNER_JONES at p = i k.

    ``(0.5 p^2 + 0.2807575 p + 0.01365) / (p^2 + 0.3455 p + 0.01365)``.
    """
    out = WAGNER_JONES.transfer(1j * np.asarray(k, dtype=float))
    return complex(out) if np.ndim(out) == 0 else out


def indicial_from_lists(name: str, amplitudes: Sequence[float], rates: Sequence[float]) -> IndicialFunction:
    """Convenience constructor from lists (e.g. a model file)."""
    return IndicialFunction(name, tuple(amplitudes), tuple(rates))


def sears(k: ArrayLike) -> NDArray[np.complex128] | complex:
    """Sears' function ``S(k) = (J0(k) - i J1(k)) C(k) + i J1(k)`` (exact, Bessel and Hankel functions),
    k > 0: the lift response to a sinusoidal gust whose phase is referenced at MID-CHORD. With time zero at
    the gust front reaching the LEADING edge (this package's convention) the response is
    ``S(k) exp(-i k)`` (the gust reaches mid-chord one semichord later)."""
    import scipy.special  # lazy: scipy.special costs CLI start-up

    k_arr = np.asarray(k, dtype=float)
    safe = np.where(k_arr > 0, k_arr, 1.0)
    c = np.asarray(theodorsen(safe))
    out = (scipy.special.j0(safe) - 1j * scipy.special.j1(safe)) * c + 1j * scipy.special.j1(safe)
    out = np.where(k_arr > 0, out, 1.0 + 0j)  # S(0) = 1 (limit)
    return complex(out) if out.ndim == 0 else out


def _continued_bessel_k(x: NDArray[np.float64]) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """``e^{p} K0(p)`` and ``e^{p} K1(p)`` at ``p = -x + i0`` (x > 0, just above the branch cut), from the
    exponentially scaled Bessel functions (no overflow): K0(-x + i0) = K0(x) - i pi I0(x),
    K1(-x + i0) = -K1(x) - i pi I1(x) (analytic continuation, Abramowitz & Stegun 9.6.31)."""
    import scipy.special as sp  # lazy: scipy.special costs CLI start-up

    e = np.exp(-2.0 * x)
    return sp.k0e(x) * e - 1j * np.pi * sp.i0e(x), -sp.k1e(x) * e - 1j * np.pi * sp.i1e(x)


def _step_from_branch_cut(transfer_on_cut: object, s: ArrayLike) -> NDArray[np.float64]:
    """Step response ``1 + (1/pi) int_0^inf Im H(-x + i0) / x e^{-x s} dx`` of a transfer function H(p) in
    the reduced Laplace variable with H(0) = 1 whose only singularity off the origin is the branch cut of
    K0, K1 along the negative real axis (the Bromwich contour folded onto the cut): a non-oscillatory,
    exponentially decaying integrand for s > 0. 0 for s <= 0.

    One adaptive quadrature for every s at once (``scipy.integrate.quad_vec``, the integrand vectorised over
    s): the same values as a ``quad`` per point to 1e-14, about 30x faster on a figure's 161 points.
    """
    from scipy.integrate import quad_vec  # lazy: scipy.integrate costs CLI start-up

    s_arr = np.asarray(s, dtype=float)
    out = np.zeros(s_arr.shape)
    positive = s_arr > 0
    if not positive.any():
        return out
    sp = s_arr[positive]

    def f(x: float) -> NDArray[np.float64]:
        return np.imag(transfer_on_cut(np.asarray(x))) / x * np.exp(-x * sp)  # type: ignore[operator]

    integral, _ = quad_vec(f, 0.0, np.inf, epsabs=1e-11, epsrel=1e-10, limit=2000)
    out[positive] = 1.0 + integral / np.pi
    return out


def wagner_exact(s: ArrayLike) -> NDArray[np.float64]:
    """Wagner's function phi(s) (exact): the step response of Theodorsen's C(p) = K1(p) / (K0(p) + K1(p)),
    by the branch-cut integral (equal to the Fourier sine integral of Re C(k) / k); phi(0+) = 0.5,
    phi(inf) = 1; 0 for s <= 0. s reduced time."""

    def c_on_cut(x: NDArray[np.float64]) -> NDArray[np.complex128]:
        k0, k1 = _continued_bessel_k(x)
        return k1 / (k0 + k1)

    return _step_from_branch_cut(c_on_cut, s)


def kuessner_exact(s: ArrayLike) -> NDArray[np.float64]:
    """Kuessner's function psi(s) (exact, gust front at the leading edge at s = 0): the step response of
    Sears' function in Laplace form with the one-semichord delay to mid-chord,
    ``S(p) e^{-p} = e^{-p} / (p (K0(p) + K1(p)))`` (the Wronskian I0 K1 + I1 K0 = 1/p turns
    (I0 - I1) C + I1 into it); psi(0) = 0, psi(inf) = 1. s reduced time."""

    def s_on_cut(x: NDArray[np.float64]) -> NDArray[np.complex128]:
        k0, k1 = _continued_bessel_k(x)
        return 1.0 / (-x * (k0 + k1))  # e^{-p} / (p (K0 + K1)) with e^{-p} absorbed in the scaling

    return _step_from_branch_cut(s_on_cut, s)


def _dq1(x: NDArray) -> NDArray:
    """d/dx of ``q1(x) = (x - 1 + e^-x)/x``: ``(1 - e^-x (1 + x))/x^2`` (series below 1e-3)."""
    small = np.abs(x) < 1e-3
    xs = np.where(small, 1.0, x)
    series = 0.5 - x / 3.0 + x**2 / 8.0 - x**3 / 30.0
    return np.where(small, series, -np.expm1(-xs) / xs**2 - np.exp(-xs) / xs)


def indicial_filter_sensitivities(
    fn: IndicialFunction,
    t: ArrayLike,
    y: ArrayLike,
    ref: Reference,
    *,
    y_dot: ArrayLike | None = None,
    slopes: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`indicial_filter` and its exact derivatives with respect to the amplitudes and rates of ``fn``
    (``slopes``: the cubic hold's :func:`~svgpipe.physics.indicial_hold.spline_slopes` of y, when known).

    Returns ``(z, z_dot, dz, dz_dot)``: z, z_dot shaped ``(n_t, n_signals)``; dz, dz_dot shaped
    ``(2 n, n_t, n_signals)`` (n = ``fn.n_states``), the derivatives of the same discrete recursion with
    respect to ``A_1 .. A_n`` (phi0 = 1 - sum A follows) then ``beta_1 .. beta_n`` (per unit reduced time).
    ``y`` is (n_t,) or (n_t, n_signals); a 1-D y gives n_signals = 1.

    The filters are linear in their inputs: with ``u_i`` the unit-amplitude lag state
    (``z = phi0 y + sum A_i u_i``), ``dz/dA_i = u_i - y`` and ``dz/dbeta_i = A_i (u_u/b) du_i/da_i``, where
    ``du_i/da_i`` obeys the recursion of ``u_i`` differentiated with respect to its rate: one extra filter
    pass per rate, with the same pole. Used by the variable-projection fit of ``library.indicial: fit``.
    """
    t_arr = np.asarray(t, dtype=float)
    y2 = np.asarray(y, dtype=float).reshape(len(t_arr), -1)
    if y_dot is None:
        yd2 = np.gradient(y2, t_arr, axis=0) if len(t_arr) > 1 else np.zeros_like(y2)
    else:
        yd2 = np.asarray(y_dot, dtype=float).reshape(y2.shape)
    dt = np.diff(t_arr)
    if np.any(dt <= 0):
        raise ValueError("t must be strictly increasing")
    h = np.asarray((t_arr[-1] - t_arr[0]) / max(len(t_arr) - 1, 1)) if _is_uniform(dt) else dt
    tau = ref.time_scale
    n = fn.n_states
    z = fn.phi0 * y2
    z_dot = fn.phi0 * yd2
    dz = np.empty((2 * n, *y2.shape))
    dz_dot = np.empty_like(dz)
    hh = h if np.ndim(h) == 0 else h[:, None]
    if fn.hold == "cubic":
        slopes = spline_slopes(t_arr, y2) if slopes is None else np.asarray(slopes, dtype=float).reshape(y2.shape)
    else:
        slopes = None
    for i, (amp, beta) in enumerate(zip(fn.amplitudes, fn.rates, strict=True)):
        a = beta * tau
        if slopes is not None:
            u, v = cubic_lag_sensitivity(a, hh, y2, slopes)
            z = z + amp * u
            z_dot = z_dot + amp * a * (y2 - u)
            dz[i], dz_dot[i] = u - y2, -yd2 + a * (y2 - u)
            dz[n + i], dz_dot[n + i] = amp * tau * v, amp * tau * ((y2 - u) - a * v)
            continue
        x = a * hh
        e = np.exp(-x)
        c1 = a * hh * _phi2(x)
        c0 = a * hh * _phi1(x) - c1
        de, dc1 = -hh * e, hh * _dq1(x)
        dc0 = hh * e - dc1
        if np.ndim(h) != 0:  # per-step coefficients, broadcast over the signals in the loop
            e, c0, c1, de, dc0, dc1 = (v[:, 0] for v in (e, c0, c1, de, dc0, dc1))
        u = unit_lag(e, c0, c1, y2)
        # du/da: v[n+1] = e v[n] + de u[n] + dc0 y[n] + dc1 y[n+1]; the u and y parts as one forcing
        g = np.zeros_like(y2)
        g[1:] = (de if np.ndim(de) == 0 else de[:, None]) * u[:-1]
        v = unit_lag(e, dc0, dc1, y2) + unit_lag(e, np.zeros_like(e), np.ones_like(e), g)
        z = z + amp * u
        z_dot = z_dot + amp * a * (y2 - u)
        dz[i] = u - y2
        dz_dot[i] = -yd2 + a * (y2 - u)
        dz[n + i] = amp * tau * v
        dz_dot[n + i] = amp * tau * ((y2 - u) - a * v)
    return z, z_dot, dz, dz_dot

