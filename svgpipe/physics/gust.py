"""The discrete 1-cos gust of the paper (Eq. 4).

``u_g`` is the vertical gust velocity in m/s, positive UP (it raises the angle of attack).
The gust front reaches the leading edge at ``t0``; ``s_g = u_inf (t - t0)`` (m) is the
distance it has travelled past the leading edge; the gust is ``2 H`` long (``H`` the gust
half length, m) and its reduced frequency is ``k = pi b / H``.
"""

from __future__ import annotations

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
    phase = np.pi * s_g / H
    u_g = np.where(inside, 0.5 * amplitude * (1.0 - np.cos(phase)), 0.0)
    u_g_dot = np.where(inside, 0.5 * amplitude * (np.pi * ref.u_inf / H) * np.sin(phase), 0.0)
    return u_g, u_g_dot
