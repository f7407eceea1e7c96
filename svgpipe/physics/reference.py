"""Reference quantities of the wing section and the one place where time is scaled.

All quantities are SI. Reduced time is ``s = u_inf t / b`` (dimensionless, ``b`` the
semichord); every conversion between physical and reduced time goes through
:func:`reduced_time` / :func:`physical_time`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class Reference:
    """Reference geometry and flow (paper Tables 1-2).

    chord: c (m); span: extruded span (m); u_inf: freestream speed (m/s); rho: density (kg/m^3).
    """

    chord: float = 3.54
    span: float = 0.708
    u_inf: float = 70.0
    rho: float = 1.225

    def __post_init__(self) -> None:
        for name in ("chord", "span", "u_inf", "rho"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"Reference.{name} must be a positive finite number, got {value!r}")

    @property
    def b(self) -> float:
        """Semichord b = c/2 (m)."""
        return 0.5 * self.chord

    @property
    def q(self) -> float:
        """Dynamic pressure q = rho u_inf^2 / 2 (Pa)."""
        return 0.5 * self.rho * self.u_inf**2

    @property
    def S(self) -> float:
        """Reference area S = chord * span (m^2)."""
        return self.chord * self.span

    @property
    def time_scale(self) -> float:
        """u_inf / b (1/s): ds/dt."""
        return self.u_inf / self.b


def reduced_time(t: ArrayLike, ref: Reference) -> NDArray[np.float64] | float:
    """Reduced time s = u_inf t / b (dimensionless) from physical time t (s)."""
    return np.asarray(t, dtype=float) * (ref.u_inf / ref.b)


def physical_time(s: ArrayLike, ref: Reference) -> NDArray[np.float64] | float:
    """Physical time t = b s / u_inf (s) from reduced time s."""
    return np.asarray(s, dtype=float) * (ref.b / ref.u_inf)
