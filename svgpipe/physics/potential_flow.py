"""Potential-flow references: the Lee, Price & Wong (1999) typical section and rigid-airfoil gust lift.

These are checks and synthetic truths, not part of the identified model. The typical section uses
the classic conventions: reduced time tau = U t / b, xi = h/b positive DOWN, alpha positive nose-up,
``a`` the elastic axis aft of mid-chord in semichords, U* = U / (b omega_alpha), omega_bar =
omega_xi / omega_alpha, mu = m / (pi rho b^2). The circulatory loads use the Wagner filter on
Q = xi' + alpha + (1/2 - a) alpha' (``C_L = pi (xi'' - a alpha'' + alpha') + 2 pi z_W(Q)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.special
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad
from scipy.optimize import brentq

from svgpipe.physics.indicial import KUESSNER_SEARS_SPARKS, WAGNER_JONES, IndicialFunction, theodorsen


@dataclass(frozen=True)
class TypicalSection:
    """Non-dimensional typical section (Lee, Price & Wong 1999); defaults: their flutter regression case."""

    mu: float = 100.0
    a: float = -0.5
    x_alpha: float = 0.25
    r_alpha: float = 0.5
    omega_bar: float = 0.2
    zeta_xi: float = 0.0
    zeta_alpha: float = 0.0


def typical_section_matrix(
    section: TypicalSection, u_star: float, wagner: IndicialFunction = WAGNER_JONES
) -> NDArray[np.float64]:
    """State matrix (per unit tau) of the Wagner-augmented section, state [xi, alpha, xi', alpha', w_1..w_n]."""
    s, n = section, wagner.n_states
    mu, a, xa, r2 = s.mu, s.a, s.x_alpha, s.r_alpha**2
    eps = np.asarray(wagner.rates)
    psi = np.asarray(wagner.amplitudes)
    phi0 = wagner.phi0
    # z_W(Q) = phi0 Q + sum w,  Q = xi' + alpha + (1/2 - a) alpha'   (row vector on [xi, alpha, xi', alpha', w])
    nx = 4 + n
    Q = np.zeros(nx)
    Q[1], Q[2], Q[3] = 1.0, 1.0, 0.5 - a
    zW = phi0 * Q
    zW[4:] = 1.0
    # mass matrix on [xi'', alpha''] and the rest moved to the right-hand side
    M = np.array([[1 + 1 / mu, xa - a / mu],
                  [xa / r2 - a / (mu * r2), 1 + (a * a + 1 / 8) / (mu * r2)]])
    F = np.zeros((2, nx))
    F[0, 0] = -(s.omega_bar / u_star) ** 2
    F[0, 2] = -2 * s.zeta_xi * s.omega_bar / u_star
    F[0, 3] = -1 / mu
    F[0] -= (2 / mu) * zW
    F[1, 1] = -1 / u_star**2
    F[1, 3] = -2 * s.zeta_alpha / u_star - (0.5 - a) / (mu * r2)
    F[1] += ((1 + 2 * a) / (mu * r2)) * zW
    acc = np.linalg.solve(M, F)
    A = np.zeros((nx, nx))
    A[0, 2] = A[1, 3] = 1.0
    A[2:4] = acc
    for i in range(n):
        A[4 + i] = psi[i] * eps[i] * Q
        A[4 + i, 4 + i] -= eps[i]
    return A


def flutter_speed(
    section: TypicalSection, wagner: IndicialFunction = WAGNER_JONES, bracket: tuple[float, float] = (0.5, 20.0)
) -> float:
    """Linear flutter speed U* where the largest real part of the eigenvalues crosses zero (brentq)."""

    def growth(u: float) -> float:
        return float(np.max(np.linalg.eigvals(typical_section_matrix(section, u, wagner)).real))

    grid = np.linspace(*bracket, 200)
    g = np.array([growth(u) for u in grid])
    idx = np.nonzero((g[:-1] < 0) & (g[1:] >= 0))[0]
    if idx.size == 0:
        raise ValueError(f"no flutter crossing in U* in {bracket}")
    i = int(idx[0])
    return float(brentq(growth, grid[i], grid[i + 1], xtol=1e-12, rtol=1e-14))


def rigid_gust_lift(
    s: ArrayLike, w_over_u: ArrayLike, kuessner: IndicialFunction = KUESSNER_SEARS_SPARKS
) -> NDArray[np.float64]:
    """C_L(s) = 2 pi z_K(w_g/U) of a rigid airfoil on a reduced-time grid s (gust front at s[0] = 0)."""
    from svgpipe.physics.indicial import indicial_filter
    from svgpipe.physics.reference import Reference

    unit = Reference(chord=2.0, span=1.0, u_inf=1.0, rho=1.0)  # b = 1, u = 1: t == s
    z, _ = indicial_filter(kuessner, s, w_over_u, unit)
    return 2 * np.pi * z


def sears_leading_edge(k: float) -> complex:
    """Sears function referred to the gust front at the LEADING edge: ``S_mid(k) exp(-i k)``,
    ``S_mid = C(k) (J0(k) - i J1(k)) + i J1(k)`` (lift per gust velocity at mid-chord)."""
    c = theodorsen(k)
    s_mid = c * (scipy.special.j0(k) - 1j * scipy.special.j1(k)) + 1j * scipy.special.j1(k)
    return complex(s_mid * np.exp(-1j * k))


def _step_from_frequency_response(G, s: float) -> float:
    """Step response of a causal system from Re G(ik): ``1 + (2/pi) int_0^inf (Re G - 1)/k sin(k s) dk``
    (valid for G(0) = 1); quadrature by QUADPACK's Fourier rules (scipy.integrate.quad, weight='sin')."""
    if s <= 0:
        return 0.0

    def f(k: float) -> float:
        k = max(k, 1e-12)
        return (np.real(G(k)) - 1.0) / k

    near = quad(f, 0.0, 50.0, weight="sin", wvar=s, limit=500)[0]
    far = quad(f, 50.0, np.inf, weight="sin", wvar=s, limit=500)[0]
    return 1.0 + (2.0 / np.pi) * (near + far)


def wagner_exact(s: ArrayLike) -> NDArray[np.float64]:
    """Exact Wagner function phi(s) by Fourier inversion of Theodorsen's C(k) (slow: quadrature per point)."""
    s_arr = np.atleast_1d(np.asarray(s, dtype=float))
    return np.array([_step_from_frequency_response(theodorsen, float(v)) for v in s_arr]).reshape(np.shape(s))


def kuessner_exact(s: ArrayLike) -> NDArray[np.float64]:
    """Exact Kuessner function psi(s) (gust front at the leading edge at s = 0) by Fourier inversion of
    the Sears function (slow: quadrature per point)."""
    s_arr = np.atleast_1d(np.asarray(s, dtype=float))
    return np.array([_step_from_frequency_response(sears_leading_edge, float(v))
                     for v in s_arr]).reshape(np.shape(s))
