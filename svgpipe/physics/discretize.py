"""Exact discretisations of linear systems with inputs linear between samples (first-order hold, FOH).

For ``x' = A x + B u`` with ``u`` linear over a step of length ``h`` from ``u_0`` to ``u_1``::

    x(h) = Phi x(0) + G0 u_0 + G1 u_1,
    Phi = e^{A h},  G1 = (1/h) int_0^h e^{A s} (h - s) ds B,  G0 = int_0^h e^{A s} ds B - G1,

read off one matrix exponential of the augmented matrix ``[[A, B, 0], [0, 0, I], [0, 0, 0]] h`` (Van Loan).
This is the scheme of the coupled ROM (:mod:`svgpipe.physics.rom_stepping`, batched there); units follow
A (1/s) and h (s).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.lpv import batched_expm


def foh(A: NDArray, B: NDArray, h: float) -> tuple[NDArray, NDArray, NDArray]:
    """``(Phi, G0, G1)`` of the FOH step of ``x' = A x + B u`` (A (n, n), B (n, m), h > 0 in s)."""
    import scipy.linalg  # lazy: scipy.linalg costs CLI start-up

    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A
    M[:n, n:n + m] = B
    M[n:n + m, n + m:] = np.eye(m)
    E = scipy.linalg.expm(M * h)
    G1 = E[:n, n + m:] / h
    return E[:n, :n], E[:n, n:n + m] - G1, G1


def foh_batched(A: NDArray, b: NDArray, h: float) -> tuple[NDArray, NDArray, NDArray]:
    """FOH steps of a stack of single-input systems: A (K, n, n), b (K, n) -> Phi (K, n, n), g0, g1 (K, n).

    Uses :func:`svgpipe.physics.lpv.batched_expm` (Taylor with scaling and squaring, ~1e-16 relative).
    """
    K, n = b.shape
    M = np.zeros((K, n + 2, n + 2))
    M[:, :n, :n] = A * h
    M[:, :n, n] = b * h
    M[:, n, n + 1] = 1.0
    E = batched_expm(M)
    g1 = E[:, :n, n + 1]
    return E[:, :n, :n], E[:, :n, n] - g1, g1
