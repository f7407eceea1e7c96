"""The condensed QP shared by the MPC and the offline optimum: cost and constraints in the knot angles v.

Decision v = (v_1 .. v_K): the SVG angle (rad) at every ``B``-th grid point tau_(B k) (grid step h, s); the
angle is linear in between, from theta_0 (now, fixed) to v_1 and on, so on the grid theta = E v + e0 theta_0.
With the outputs condensed to z = c + S v (:mod:`svgpipe.control.prediction`) the cost

    h sum_j [w_dCL dCL_j^2 + w_dCM dCM_j^2 + w_h h_j^2 + w_theta theta_j^2 + w_svg theta_SVG,j^2
             + w_svg_rate ((theta_SVG,j - theta_SVG,j-1) / h)^2]

is ``1/2 v' P v + q' v + const`` and the limits are 0 <= v_k <= theta_max, |v_k - v_(k-1)| <= rate_max B h
(v_0 = theta_0); the angle on the grid then satisfies them too (it is a convex combination of the knots).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from svgpipe.models.controller_file import Limits, Weights


class CondensedQp:
    """The fixed parts of the QP over N grid steps (N a multiple of B) and ``pq(S, c, theta0) -> (P, q)``."""

    def __init__(self, N: int, B: int, h: float, weights: Weights, limits: Limits) -> None:
        if N % B:
            raise ValueError(f"N = {N} must be a multiple of B = {B}")
        K = N // B
        j = np.arange(1, N + 1)
        k, f = (j - 1) // B, ((j - 1) % B + 1) / B
        E = np.zeros((N, K))
        E[j - 1, k] = f
        later = k >= 1
        E[j[later] - 1, k[later] - 1] = 1.0 - f[later]
        e0 = np.where(k == 0, 1.0 - f, 0.0)
        Dg = np.eye(N + 1)[1:] - np.eye(N + 1)[:-1]  # grid differences of (theta_0, theta_1 .. theta_N)
        F = Dg[:, 1:] @ E / h
        f0 = (Dg[:, 0] + Dg[:, 1:] @ e0) / h
        w = weights
        self.E, self.e0 = E, e0
        self.w_svg, self.w_rate = w.svg, w.svg_rate
        self.P_fixed = 2.0 * h * (w.svg * E.T @ E + w.svg_rate * F.T @ F)
        self.q_theta0 = 2.0 * h * (w.svg * E.T @ e0 + w.svg_rate * F.T @ f0)
        self.wz = np.tile([w.dCL, w.dCM, w.h, w.theta], N) * h
        self.theta_max = limits.theta_max
        self.rate_knot = limits.rate_max * B * h
        self.N, self.B, self.K, self.h = N, B, K, h

    def constraints(self) -> tuple:
        """(A (sparse CSC, 2K - 1 rows), l, u) for theta_0 = 0; :meth:`first_bounds` moves row 0's bounds."""
        import scipy.sparse as sp

        K = self.K
        Dv = np.eye(K)[1:] - np.eye(K)[:-1]
        A = sp.vstack([sp.eye(K), sp.csc_matrix(Dv)], format="csc")
        l = np.concatenate([np.zeros(K), np.full(K - 1, -self.rate_knot)])
        u = np.concatenate([np.full(K, self.theta_max), np.full(K - 1, self.rate_knot)])
        l[0], u[0] = self.first_bounds(0.0)
        return A, l, u

    def first_bounds(self, theta0: float) -> tuple[float, float]:
        """Bounds of v_1: the box and the rate limit from theta_0 (rad)."""
        return max(0.0, theta0 - self.rate_knot), min(self.theta_max, theta0 + self.rate_knot)

    def pq(self, S: NDArray, c: NDArray, theta0: float) -> tuple[NDArray, NDArray]:
        """(P (K, K) dense, q (K,)) for z = c + S v (rows (j - 1) 4 + output) and the angle theta_0 now."""
        SW = S * self.wz[:, None]
        return 2.0 * (S.T @ SW) + self.P_fixed, 2.0 * (SW.T @ c) + self.q_theta0 * theta0

    def grid_angles(self, v: NDArray, theta0: float) -> NDArray:
        """theta on the grid (N + 1,) from the knots."""
        return np.concatenate([[theta0], self.E @ v + self.e0 * theta0])

    def cost(self, z: NDArray, theta: NDArray) -> float:
        """The cost of outputs z (N 4,) and grid angles theta (N + 1,) (what ``pq`` expands, constant included)."""
        h = self.h
        rate = np.diff(theta) / h
        return float(np.sum(self.wz * z * z) + h * (self.w_svg * np.sum(theta[1:] ** 2)
                                                   + self.w_rate * np.sum(rate ** 2)))
