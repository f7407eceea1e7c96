"""The cubic hold of the indicial filters: a sampled input held between samples as its cubic spline.

The lag state of an indicial filter obeys ``w' = -a w + v`` (a in 1/s, :mod:`svgpipe.physics.indicial`). With
``v`` on a step of length h the cubic Hermite piece through ``(v0, v0')`` and ``(v1, v1')``
(``v(sigma h) = v0 H00 + h v0' H10 + v1 H01 + h v1' H11``, sigma in [0, 1]) the step is exact::

    w(t + h) = e w(t) + g0 v0 + g1 v1 + gd0 v0' + gd1 v1',      e = exp(-a h),
    g0 = h G00(x), g1 = h G01(x), gd0 = h^2 G10(x), gd1 = h^2 G11(x),  G_j(x) = int_0^1 exp(-x (1 - sigma)) H_j d sigma

with x = a h; the G_j and their x-derivatives by 32-point Gauss-Legendre quadrature, exact to round-off for the
x <= 10 the fitted rates' bounds allow (the integrand is entire; :func:`svgpipe.ident.sindy.indicial_fit.
resolved_rates` keeps a h <= 1). The slopes v' are those of the not-a-knot cubic spline through the samples
(:func:`spline_slopes`): the held input is the spline, as the linear hold's is the polyline. Its error is
O((omega h)^4) of the input's content at omega, against O((omega h)^2) for the linear hold.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["cubic_lag_sensitivity", "hermite_coefficients", "spline_slopes", "unit_lag"]


@lru_cache(maxsize=1)
def _quadrature() -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Nodes sigma (32,), weights (32,) on [0, 1] and the Hermite basis H (32, 4) = (H00, H01, H10, H11)."""
    x, w = np.polynomial.legendre.leggauss(32)
    s = 0.5 * (x + 1.0)
    basis = np.column_stack([2 * s**3 - 3 * s**2 + 1, -2 * s**3 + 3 * s**2, s**3 - 2 * s**2 + s, s**3 - s**2])
    return s, 0.5 * w, basis


def hermite_coefficients(a: ArrayLike, h: ArrayLike, *, derivative: bool = False
                         ) -> tuple[NDArray[np.float64], ...]:
    """``(e, g0, g1, gd0, gd1)`` of the exact step of ``w' = -a w + v`` with v cubic Hermite over the step (module
    docstring), broadcasting ``a`` (1/s) against ``h`` (s); with ``derivative`` also their derivatives with
    respect to a, ``(de, dg0, dg1, dgd0, dgd1)`` (10 arrays). Scalars (a uniform grid) are cached."""
    if np.ndim(a) == 0 and np.ndim(h) == 0:
        return _scalar_coefficients(float(a), float(h), derivative)
    return _coefficients(a, h, derivative)


@lru_cache(maxsize=256)
def _scalar_coefficients(a: float, h: float, derivative: bool) -> tuple[NDArray[np.float64], ...]:
    return _coefficients(a, h, derivative)


def _coefficients(a: ArrayLike, h: ArrayLike, derivative: bool) -> tuple[NDArray[np.float64], ...]:
    s, w, basis = _quadrature()
    hh = np.asarray(h, dtype=float)
    x = np.asarray(a, dtype=float) * hh
    kern = np.exp(-x[..., None] * (1.0 - s)) * w  # (..., 32)
    g = kern @ basis  # (..., 4): G00, G01, G10, G11
    e = np.exp(-x)
    scale = (hh, hh, hh**2, hh**2)
    out = [e] + [g[..., j] * scale[j] for j in range(4)]
    if derivative:  # d/da = h d/dx; dG/dx = -int (1 - sigma) exp(-x (1 - sigma)) H
        dg = -(kern * (1.0 - s)) @ basis
        out += [-hh * e] + [dg[..., j] * scale[j] * hh for j in range(4)]
    return tuple(out)


def spline_slopes(t: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """dy/dt at the samples of the not-a-knot cubic spline through ``(t, y)`` (axis 0; y (n_t,) or (n_t, m),
    t s increasing): the slopes of the cubic hold. Fewer than 4 samples: ``numpy.gradient``."""
    if len(t) < 4:
        return np.gradient(y, t, axis=0) if len(t) > 1 else np.zeros_like(y)
    from scipy.interpolate import CubicSpline  # lazy: scipy.interpolate costs CLI start-up

    return np.asarray(CubicSpline(t, y, axis=0, bc_type="not-a-knot")(t, 1), dtype=float)


def unit_lag(e: NDArray, c0: NDArray, c1: NDArray, u: NDArray) -> NDArray:
    """``w[n+1] = e_n w[n] + c0_n u[n] + c1_n u[n+1]``, ``w[0] = 0`` (axis 0; scalars e, c0, c1 on a uniform
    grid run in scipy.signal.lfilter, per-step arrays (n_t - 1,) in a Python loop)."""
    w = np.zeros_like(u)
    if u.shape[0] < 2:
        return w
    if np.ndim(e) == 0:
        from scipy.signal import lfilter  # lazy: scipy.signal costs CLI start-up

        w[1:] = lfilter([1.0], [1.0, -float(e)], c0 * u[:-1] + c1 * u[1:], axis=0)
        return w
    for n in range(u.shape[0] - 1):
        w[n + 1] = e[n] * w[n] + c0[n] * u[n] + c1[n] * u[n + 1]
    return w


def cubic_lag_sensitivity(a: float, h: NDArray, y: NDArray, slopes: NDArray) -> tuple[NDArray, NDArray]:
    """The unit lag ``u' = a (y - u)`` of y under the cubic hold and ``du/da`` (both like y, zero at t[0]); h the
    step (scalar: uniform grid) or steps (n_t - 1, 1)."""
    c = hermite_coefficients(a, h, derivative=True)
    e, de = (v if np.ndim(v) == 0 else v[:, 0] for v in (c[0], c[5]))
    k = [a * c[j] for j in range(1, 5)]  # the unit lag's forcing coefficients a g_j and their a-derivatives
    dk = [c[j] + a * c[5 + j] for j in range(1, 5)]

    def step_forcing(kk: list) -> NDArray:
        g = np.zeros_like(y)
        g[1:] = kk[0] * y[:-1] + kk[1] * y[1:] + kk[2] * slopes[:-1] + kk[3] * slopes[1:]
        return g

    ones = 1.0 if np.ndim(e) == 0 else np.ones_like(e)
    u = unit_lag(e, 0.0 * ones, ones, step_forcing(k))
    g = step_forcing(dk)
    g[1:] += (de if np.ndim(de) == 0 else de[:, None]) * u[:-1]
    return u, unit_lag(e, 0.0 * ones, ones, g)
