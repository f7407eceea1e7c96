"""The 2-DOF heave-pitch structure of the paper (Eq. 1-3).

Conventions: h (m) positive UP, theta (rad) positive nose-UP, both about the elastic axis
(50% chord); the centre of gravity is ``x_theta`` semichords AHEAD of it (40% chord:
x_theta = 0.2). Loads: ``dCL`` lift coefficient increment (positive up), ``dCM`` pitching-moment
coefficient increment about the elastic axis (positive nose-up), forcing Eq. 1 through
``q S dCL / (m b)`` and ``q S c dCM / (m b^2)`` (both 1/s^2).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from svgpipe.physics.reference import Reference


@dataclass(frozen=True)
class Structure:
    """Decoupled parameters of Eq. 1: the system with x_theta = 0 would have these frequencies and dampings.

    x_theta: static unbalance (semichords, CG ahead of the elastic axis positive); r2: squared radius of
    gyration about the elastic axis (semichords^2); mass: section mass (kg); g: gravity (m/s^2);
    omega_h, omega_theta: decoupled natural frequencies (rad/s); zeta_h, zeta_theta: decoupled damping ratios.

    Table 3 of the paper is not self-consistent in zeta: solving the decoupled parameters from its
    eigenvalues (-0.619 +- 31.3i, -2.95 +- 134i) with x_theta = 0.2, r2 = 0.333 gives omega_h = 31.43,
    omega_theta = 125.2 rad/s, zeta_h = 0.0200, zeta_theta = 0.0201, while its listed zeta_h = 0.0185,
    zeta_theta = 0.0220 (with those omegas) give eigenvalues about -0.573 +- 31.30i and -3.22 +- 134.0i.
    :data:`PAPER_STRUCTURE` takes the eigenvalues as the specification (:meth:`from_eigenvalues`).
    """

    x_theta: float
    r2: float
    mass: float
    g: float
    omega_h: float
    omega_theta: float
    zeta_h: float
    zeta_theta: float

    def __post_init__(self) -> None:
        for name in ("x_theta", "r2", "mass", "g", "omega_h", "omega_theta", "zeta_h", "zeta_theta"):
            v = getattr(self, name)
            if not np.isfinite(v):
                raise ValueError(f"Structure.{name} must be finite, got {v!r}")
        if self.r2 <= self.x_theta**2:
            raise ValueError("Structure: r2 must exceed x_theta^2 (positive-definite mass matrix)")
        if self.mass <= 0 or self.omega_h <= 0 or self.omega_theta <= 0:
            raise ValueError("Structure: mass, omega_h and omega_theta must be > 0")

    @classmethod
    def from_eigenvalues(
        cls, lam_h: complex, lam_theta: complex, *, x_theta: float, r2: float, mass: float, g: float
    ) -> Structure:
        """Solve the decoupled omega/zeta so that Eq. 3 has eigenvalues lam_h, lam_theta (and conjugates), 1/s.

        Matches the coefficients of ``det(M s^2 + C s + K) / r2`` with ``(1 - x^2/r2) prod (s - lam)``;
        Newton (scipy fsolve) from the decoupled guess; the result reproduces the eigenvalues to ~1e-12.
        """
        from scipy.optimize import fsolve  # lazy: scipy.optimize costs CLI start-up

        lam = np.array([lam_h, np.conj(lam_h), lam_theta, np.conj(lam_theta)], dtype=complex)
        eps = x_theta**2 / r2
        s3, s2, s1, s0 = (1.0 - eps) * np.real(np.poly(lam))[1:]

        def residual(p: NDArray) -> NDArray:
            a1, a0, b1, b0 = p
            return np.array([a1 + b1 - s3, a0 + b0 + a1 * b1 - s2, a1 * b0 + a0 * b1 - s1, a0 * b0 - s0])

        target = np.array([s3, s2, s1, s0])
        found = None
        for f in (1.0, 1.0 - eps, 1.0 / (1.0 - eps)):  # decoupled guesses, then scaled ones
            guess = np.array([-2 * lam_h.real, abs(lam_h) ** 2 * f, -2 * lam_theta.real, abs(lam_theta) ** 2 * f])
            scale = np.abs(guess)
            sol = fsolve(lambda q, scale=scale: residual(q * scale) / target, np.ones(4), xtol=1e-13)
            p = sol * scale
            if np.all(np.isfinite(p)) and min(p[1], p[3]) > 0 and np.max(np.abs(residual(p) / target)) < 1e-11:
                found = p
                break
        if found is None:
            raise ValueError("Structure.from_eigenvalues: no decoupled parameters reproduce these eigenvalues")
        a1, a0, b1, b0 = found
        omega_h, omega_theta = float(np.sqrt(a0)), float(np.sqrt(b0))
        return cls(x_theta=x_theta, r2=r2, mass=mass, g=g, omega_h=omega_h, omega_theta=omega_theta,
                   zeta_h=float(a1 / (2 * omega_h)), zeta_theta=float(b1 / (2 * omega_theta)))

    @property
    def mass_matrix(self) -> NDArray[np.float64]:
        """Linearized M of Eq. 2 (theta = 0)."""
        return np.array([[1.0, self.x_theta], [self.x_theta, self.r2]])

    @property
    def damping_matrix(self) -> NDArray[np.float64]:
        """C of Eq. 2 (1/s)."""
        return np.diag([2 * self.zeta_h * self.omega_h, 2 * self.zeta_theta * self.omega_theta * self.r2])

    @property
    def stiffness_matrix(self) -> NDArray[np.float64]:
        """K of Eq. 2 (1/s^2)."""
        return np.diag([self.omega_h**2, self.omega_theta**2 * self.r2])

    def eigenvalues(self) -> NDArray[np.complex128]:
        """Eigenvalues of Eq. 3 (1/s), sorted by |imag| then real."""
        ev = np.linalg.eigvals(system_matrix(self))
        return ev[np.lexsort((ev.imag, np.abs(ev.imag)))]


#: The paper's coupled eigenvalues (Table 3), 1/s, as (real, imag): the specification of the structure.
TABLE3_EIGENVALUES: dict[str, tuple[float, float]] = {"heave": (-0.619, 31.3), "pitch": (-2.95, 134.0)}


@cache
def paper_structure() -> Structure:
    """The paper's section (Table 3 eigenvalues, x_theta 0.2, r2 0.333, m 50 kg, g 9.81 m/s^2)."""
    return Structure.from_eigenvalues(
        complex(*TABLE3_EIGENVALUES["heave"]), complex(*TABLE3_EIGENVALUES["pitch"]),
        x_theta=0.2, r2=0.333, mass=50.0, g=9.81,
    )


def __getattr__(name: str) -> Structure:
    # PAPER_STRUCTURE is solved on first use, not at import (scipy.optimize costs CLI start-up)
    if name == "PAPER_STRUCTURE":
        return paper_structure()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
"""The paper's structure (Table 3), solved from its eigenvalues (see the :class:`Structure` docstring)."""


def system_matrix(struct: Structure) -> NDArray[np.float64]:
    """A of Eq. 3 for the state ``[h/b, theta, h'/b, theta']`` (1/s)."""
    Minv = np.linalg.inv(struct.mass_matrix)
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -Minv @ struct.stiffness_matrix
    A[2:, 2:] = -Minv @ struct.damping_matrix
    return A


def structural_accelerations(
    struct: Structure,
    ref: Reference,
    h_b: ArrayLike,
    theta: ArrayLike,
    hdot_b: ArrayLike,
    theta_dot: ArrayLike,
    dCL: ArrayLike,
    dCM: ArrayLike,
    *,
    nonlinear: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Eq. 1 solved for ``(h''/b, theta'')`` (1/s^2, rad/s^2); arrays broadcast.

    h_b = h/b, hdot_b = h'/b (1/s), theta (rad), theta_dot (rad/s), dCL/dCM load increments (see module
    docstring). nonlinear=True keeps cos(theta) in M, the ``sin(theta) x_theta theta'^2`` and the gravity
    term ``(g/b) x_theta (1 - cos theta)`` exactly as printed in Eq. 1; False linearizes at theta = 0.
    """
    h_b, theta, hdot_b, theta_dot, dCL, dCM = (np.asarray(v, dtype=float)
                                               for v in (h_b, theta, hdot_b, theta_dot, dCL, dCM))
    x, r2 = struct.x_theta, struct.r2
    b = ref.b
    qS = ref.q * ref.S
    f_h = (qS / (struct.mass * b)) * dCL - 2 * struct.zeta_h * struct.omega_h * hdot_b - struct.omega_h**2 * h_b
    f_t = ((qS * ref.chord / (struct.mass * b * b)) * dCM
           - r2 * (2 * struct.zeta_theta * struct.omega_theta * theta_dot + struct.omega_theta**2 * theta))
    if nonlinear:
        c, s = np.cos(theta), np.sin(theta)
        f_h = f_h + s * x * theta_dot**2
        f_t = f_t + (struct.g / b) * x * (1.0 - c)
        m12 = x * c
    else:
        m12 = x
    det = r2 - m12 * m12
    return (r2 * f_h - m12 * f_t) / det, (f_t - m12 * f_h) / det
