"""The discrete 1-cos gust of the paper (Eq. 4).

``u_g`` is the vertical gust velocity in m/s, positive UP (it raises the angle of attack).
The gust front reaches the leading edge at ``t0``; ``s_g = u_inf (t - t0)`` (m) is the
distance it has travelled past the leading edge; the gust is ``2 H`` long (``H`` the gust
half length, m) and its reduced frequency is ``k = pi b / H``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from svgpipe.physics.reference import Reference


def gust_H_from_k(k: float | ArrayLike, ref: Reference) -> float | NDArray[np.float64]:
    """Gust half length H = pi b / k (m) from reduced frequency k."""
    k_arr = np.asarray(k, dtype=float)
    if np.any(k_arr <= 0):
        raise ValueError(f"reduced frequency k must be > 0, got {k!r}")
    out = np.pi * ref.b / k_arr
    return float(out) if out.ndim == 0 else out


def gust_k_from_H(H: float | ArrayLike, ref: Reference) -> float | NDArray[np.float64]:
    """Reduced frequency k = pi b / H from gust half length H (m)."""
    H_arr = np.asarray(H, dtype=float)
    if np.any(H_arr <= 0):
        raise ValueError(f"gust half length H must be > 0, got {H!r}")
    out = np.pi * ref.b / H_arr
    return float(out) if out.ndim == 0 else out


K_SPLIT = 0.4
"""The paper's split of the gust cases (section III.A): reduced frequency k <= 0.4 "low", else "high"."""

K_RTOL = 1e-3
"""Relative tolerance of the k-class boundary: Table 4 lists H to 3 digits, and the k = 0.4 case's
``pi b / H = pi * 1.77 / 13.9 = 0.40004`` must still be "low" (k <= 0.4) as the paper intends."""


def k_class(k: float, k_split: float = K_SPLIT, rtol: float = K_RTOL) -> str:
    """``"low"`` for reduced frequency ``k <= k_split (1 + rtol)`` (paper: k <= 0.4), else ``"high"``."""
    return "low" if k <= k_split * (1.0 + rtol) else "high"


def gust_1cos(
    t: ArrayLike, *, amplitude: float, H: float, t0: float, ref: Reference
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """1-cos gust (Eq. 4): ``u_g = A/2 (1 - cos(pi s_g / H))`` for ``0 <= s_g <= 2H``, else 0.

    t: time (s); amplitude: A_g (m/s, the PEAK gust velocity, negative for a down gust);
    H: gust half length (m); t0: time the gust front reaches the leading edge (s).
    Returns ``(u_g, u_g_dot)`` in m/s and m/s^2. ``u_g_dot`` is continuous (zero at both ends).
    """
    if H <= 0:
        raise ValueError(f"gust half length H must be > 0, got {H!r}")
    t_arr = np.asarray(t, dtype=float)
    s_g = ref.u_inf * (t_arr - t0)
    inside = (s_g >= 0.0) & (s_g <= 2.0 * H)
    u_g = np.zeros(t_arr.shape)
    u_g_dot = np.zeros(t_arr.shape)
    phase = np.pi * s_g[inside] / H  # the trigonometry only where the gust is (a long record is mostly outside)
    u_g[inside] = 0.5 * amplitude * (1.0 - np.cos(phase))
    u_g_dot[inside] = 0.5 * amplitude * (np.pi * ref.u_inf / H) * np.sin(phase)
    return u_g, u_g_dot


@dataclass(frozen=True)
class OneMinusCosGust:
    """The 1-cos gust of Eq. 4 as an analytic signal: what an integrator needs to treat it exactly.

    amplitude: A_g, the signed peak gust velocity (m/s, positive up); H: gust half length (m); t0: time the
    gust front reaches the leading edge (s); u_inf: freestream speed (m/s). In time the gust is a constant plus
    a harmonic on ``[t0, t0 + 2H/u_inf]``: ``u_g = A/2 (1 - cos(omega (t - t0)))``, ``omega = pi u_inf / H``
    (rad/s), zero outside. :meth:`velocity` gives the same samples as :func:`gust_1cos`.
    """

    amplitude: float
    H: float
    t0: float
    u_inf: float

    def __post_init__(self) -> None:
        for name in ("amplitude", "H", "t0", "u_inf"):
            if not np.isfinite(getattr(self, name)):
                raise ValueError(f"OneMinusCosGust.{name} must be finite, got {getattr(self, name)!r}")
        if self.H <= 0 or self.u_inf <= 0:
            raise ValueError(f"gust half length H and u_inf must be > 0, got H={self.H!r}, u_inf={self.u_inf!r}")

    @classmethod
    def from_k(cls, k: float, sign: int, amplitude: float, t0: float, ref: Reference) -> OneMinusCosGust:
        """The gust of reduced frequency k (H = pi b / k), sign +1 (up) or -1 and peak speed ``amplitude`` > 0."""
        return cls(sign * amplitude, float(gust_H_from_k(k, ref)), t0, ref.u_inf)

    @property
    def omega(self) -> float:
        """Angular frequency of the harmonic, rad/s."""
        return np.pi * self.u_inf / self.H

    @property
    def t_end(self) -> float:
        """Time the gust's tail passes the leading edge, s."""
        return self.t0 + 2.0 * self.H / self.u_inf

    def velocity(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(u_g, u_g_dot)`` (m/s, m/s^2) at times t (s): Eq. 4, bit for bit as :func:`gust_1cos`."""
        return gust_1cos(t, amplitude=self.amplitude, H=self.H, t0=self.t0, ref=Reference(u_inf=self.u_inf))
