"""The MPC's prediction model on a coarse grid tau_j = t + j h, j = 0..N (h the prediction step, s).

Outputs z_j = [dC_L, dC_M, h, theta] (total load increments, h in m up, theta in rad nose-up), j = 1..N:

    z = O x_0 + G_g g + G_y y + g_b                              (:class:`WingPrediction`, LTI)
    y = y_bar + J_y (theta - theta_bar)                          (:class:`SvgPrediction`, LTV)

x_0 is the wing-gust ROM state now (:mod:`svgpipe.physics.rom_equations` order), g = [u_g/u_inf, u_g'/u_inf]
at the grid points, y = [dC_L, dC_M] of the SVG, theta (rad) the SVG angle at the grid points, linear in
between (so |theta_j - theta_{j-1}| <= rate h bounds the rate everywhere). The wing part is the exact linear
part of the ROM (:func:`~svgpipe.physics.rom_equations.linearized_rom`: structure linearised at theta = 0),
discretised exactly with inputs linear between grid points; the SVG part is the LPV model linearised along a
nominal angle history theta_bar (its nominal loads y_bar from :func:`~svgpipe.physics.lpv.lpv_step_maps`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from svgpipe.control.svg import FrozenSteps, SvgSubsystem
from svgpipe.models.gust_file import GustModelFile
from svgpipe.physics.discretize import foh
from svgpipe.physics.rom_equations import linearized_rom

N_Z = 4
"""outputs per grid point: dCL, dCM, h, theta"""
_GUST, _SVG, _BIAS = (0, 1), (2, 3), (9,)


class WingPrediction:
    """The linear wing-gust ROM over N steps of h (s); output rows (j - 1) * 4 + i, j = 1..N.

    ``toeplitz=True`` builds the condensed matrices O, G_g, G_y, g_b (module docstring) once, for the MPC's
    short horizon; :meth:`response` computes the same products by running the recursion instead (for the
    offline optimum's long horizon, where the matrices would be large).
    """

    def __init__(self, gust: GustModelFile, h: float, N: int, *, toeplitz: bool = True) -> None:
        m = gust.model
        if gust.mode == "prescribed":
            raise ValueError("the prediction model needs a gust model in mode 'free' or 'clamped'")
        A, B = linearized_rom(m.terms, m.coefficients, structure=gust.structure, ref=gust.reference,
                              wagner=gust.wagner, kuessner=gust.kuessner, mode=gust.mode)  # type: ignore[arg-type]
        n_x = A.shape[-1]
        cols = list(_GUST + _SVG + _BIAS)
        self.Phi, self.G0, self.G1 = foh(A[0], B[0][:, cols], h)
        self.Cz = np.zeros((N_Z, n_x))
        self.Cz[0, 4], self.Cz[1, 5], self.Cz[2, 0], self.Cz[3, 1] = 1.0, 1.0, gust.reference.b, 1.0
        self.Dz = np.zeros((N_Z, len(cols)))
        self.Dz[0, 2], self.Dz[1, 3] = 1.0, 1.0  # the SVG loads add to the measured loads
        self.h, self.N, self.n_x = float(h), int(N), n_x
        if toeplitz:
            self._build_toeplitz()

    def _build_toeplitz(self) -> None:
        Phi, G0, G1, Cz, Dz, N, n_x = self.Phi, self.G0, self.G1, self.Cz, self.Dz, self.N, self.n_x
        n_u = G0.shape[1]
        powers = [np.eye(n_x)]
        for _ in range(N):
            powers.append(Phi @ powers[-1])
        Pw = np.array(powers)  # Phi^m, m = 0..N
        # x_j = Phi^j x_0 + Phi^(j-1) G0 u_0 + sum_{i=1..j} H_(j-i) u_i,  H_0 = G1, H_m = Phi^(m-1) G0 + Phi^m G1
        H = np.empty((N + 1, n_x, n_u))
        H[0] = G1
        H[1:] = Pw[:-1] @ G0 + Pw[1:] @ G1
        j = np.arange(1, N + 1)[:, None]
        i = np.arange(N + 1)[None, :]
        T = np.where(((i >= 1) & (i <= j))[..., None, None], H[np.clip(j - i, 0, N)], 0.0)  # (N, N+1, n_x, n_u)
        T[:, 0] = Pw[:-1] @ G0
        Tz = np.einsum("zx,jixc->jzic", Cz, T)
        Tz[np.arange(N), :, np.arange(1, N + 1), :] += Dz  # direct feed-through of u_j into z_j
        Tz = Tz.reshape(N * N_Z, N + 1, n_u)
        self.O = np.einsum("zx,jxy->jzy", Cz, Pw[1:]).reshape(N * N_Z, n_x)
        self.Gg = Tz[:, :, :2].reshape(N * N_Z, -1)  # columns (i, [u_g/u_inf, u_g'/u_inf])
        self.Gy = np.ascontiguousarray(Tz[:, :, 2:4].reshape(N * N_Z, -1))  # columns (i, [dCL, dCM])
        self.gb = Tz[:, :, 4].sum(axis=1)  # the bias input is 1 at every grid point

    def free(self, x0: NDArray, g: NDArray) -> NDArray:
        """z without SVG loads: x0 (n_x,), g (N + 1, 2) -> (N * 4,)."""
        return self.O @ x0 + self.Gg @ g.ravel() + self.gb

    def response(self, g: NDArray | None, y: NDArray | None, bias: bool) -> NDArray:
        """z (N 4, k) from zero state for k input histories at once: g and y (N + 1, 2, k) or None (zero),
        ``bias``: the bias input 1 (else 0). Same as the condensed products, by recursion."""
        k = next(a.shape[2] for a in (g, y) if a is not None) if (g is not None or y is not None) else 1
        u = np.zeros((self.N + 1, self.G0.shape[1], k))
        if g is not None:
            u[:, 0:2] = g
        if y is not None:
            u[:, 2:4] = y
        if bias:
            u[:, 4] = 1.0
        v = self.G0 @ u[:-1] + self.G1 @ u[1:]  # (N, n_x, k)
        x = np.zeros((self.N + 1, self.n_x, k))
        for j in range(self.N):
            x[j + 1] = self.Phi @ x[j] + v[j]
        z = self.Cz @ x[1:] + self.Dz @ u[1:]  # (N, 4, k)
        return z.reshape(self.N * N_Z, k)


class SvgPrediction:
    """The SVG loads on the grid, linearised along a nominal angle history (module docstring).

    p_max (rad): the largest p expected (theta_max: the Kuessner step response rises monotonically to 1), the
    range of the tabulated step maps (:class:`~svgpipe.control.svg.FrozenSteps`).
    """

    def __init__(self, svg: SvgSubsystem, h: float, N: int, p_max: float) -> None:
        e, c0, c1 = svg.filter_step(h)
        n_w = svg.n_w
        # p_j = sum_i w_j,i + phi0 theta_j with w_j = e w_(j-1) + c0 theta_(j-1) + c1 theta_j
        Pw = np.empty((N + 1, n_w))
        Pt = np.zeros((N + 1, N + 1))
        W = np.zeros((n_w, N + 1))  # d w_j / d theta
        Pw[0] = 1.0
        Pt[0, 0] = svg.kuessner.phi0
        for j in range(1, N + 1):
            W = e[:, None] * W
            W[:, j - 1] += c0
            W[:, j] += c1
            Pw[j] = e**j
            Pt[j] = W.sum(axis=0)
            Pt[j, j] += svg.kuessner.phi0
        self.Pw, self.Pt = Pw, Pt
        self.svg, self.h, self.N = svg, float(h), int(N)
        self.t = np.arange(N + 1) * self.h
        # banded storage of I - sub(Phi): Phi_j[r, c] sits at row (j + 1) n + r, column j n + c
        n = svg.n_x
        self._ab = np.zeros((2 * n, (N + 1) * n))
        self._ab[0] = 1.0
        j, r, c = np.meshgrid(np.arange(N), np.arange(n), np.arange(n), indexing="ij")
        self._ab_rows = ((j + 1) * n + r - (j * n + c)).ravel()
        self._ab_cols = (j * n + c).ravel()
        self._Pt1 = np.ascontiguousarray(Pt[:, 1:])  # theta_0 is fixed: derivatives w.r.t. theta_1..theta_N
        self.frozen = FrozenSteps(svg.lpv, h, -0.05 * p_max, 1.05 * p_max)

    def p_of(self, w0: NDArray, theta: NDArray) -> NDArray:
        """p (N + 1,) on the grid from the filter state now (n_w,) and the angles theta (N + 1,), rad."""
        return self.Pw @ w0 + self.Pt @ theta

    def _solve(self, Phi: NDArray, rhs: NDArray) -> NDArray:
        """Solve x_0 = rhs_0, x_(j+1) = Phi_j x_j + rhs_(j+1) for all columns of rhs ((N + 1) n_x, k) at once:
        (I - sub(Phi)) x = rhs is unit lower triangular and banded (LAPACK dtbtrs)."""
        from scipy.linalg.lapack import dtbtrs  # lazy: scipy.linalg costs CLI start-up

        ab = self._ab
        ab[self._ab_rows, self._ab_cols] = -Phi.ravel()
        x, info = dtbtrs(ab, rhs, uplo="L", diag="U")
        if info != 0:
            raise FloatingPointError(f"dtbtrs failed (info {info})")
        return x

    def nominal(self, w0: NDArray, x0: NDArray, theta: NDArray) -> tuple[NDArray, NDArray, NDArray, tuple]:
        """(p, x (N + 1, n_x), y (N + 1, 2), step maps) of the nonlinear SVG model along theta (N + 1,).

        Each step has the LPV matrices frozen at its midpoint p (second order in h; the pipeline's simulations use
        the fourth-order Magnus scheme of :func:`~svgpipe.physics.lpv.lpv_step_maps`).
        """
        m, n = self.svg.lpv, self.svg.n_x
        p = self.p_of(w0, theta)
        pm = 0.5 * (p[1:] + p[:-1])
        Phi, G0, G1 = steps = np.moveaxis(self.frozen(pm), 1, 0)
        Bm = m.B0[:, 0][None] + pm[:, None] * m.B1[:, 0][None]  # B(p_mid), u = p
        rhs = np.empty((self.N + 1, n))
        rhs[0] = x0
        rhs[1:] = (G0 @ (Bm * p[:-1, None])[..., None] + G1 @ (Bm * p[1:, None])[..., None])[..., 0]
        x = self._solve(Phi, rhs.reshape(-1, 1)).reshape(self.N + 1, n)
        return p, x, self.svg.loads(x, p), steps

    def linearise(self, w0: NDArray, x0: NDArray, theta: NDArray, basis: NDArray | None = None
                  ) -> tuple[NDArray, NDArray]:
        """(y_bar (N + 1, 2), J basis ((N + 1) 2, m)): the loads along theta (N + 1,) and their derivatives with
        respect to theta_1 .. theta_N (theta_0, the angle now, is fixed) times ``basis`` (N, m; default the
        identity, m = N); rows 2 j + channel.

        d x_(j+1) = Phi_j d x_j + Gam0_j b_j d p_j + Gam1_j b_j d p_(j+1), b_j = d(x')/dp at the step's midpoint;
        solved for all basis columns at once as one unit-lower-triangular banded system (LAPACK dtbtrs).
        """
        m = self.svg.lpv
        p, x, y, (Phi, G0, G1) = self.nominal(w0, x0, theta)
        N, n = self.N, self.svg.n_x
        Pt = self._Pt1 if basis is None else self._Pt1 @ basis  # d p / d(basis coordinates), (N + 1, k)
        k = Pt.shape[1]
        pm = 0.5 * (p[1:] + p[:-1])
        xm = 0.5 * (x[1:] + x[:-1])
        b = xm @ m.A1.T + m.B0[:, 0] + 2.0 * pm[:, None] * m.B1[:, 0]  # d(x')/dp with u = p
        g0 = (G0 @ b[..., None])[..., 0]
        g1 = (G1 @ b[..., None])[..., 0]
        R = np.zeros(((N + 1) * n, k))
        R[n:] = (g0[:, :, None] * Pt[:-1, None, :] + g1[:, :, None] * Pt[1:, None, :]).reshape(N * n, k)
        D = self._solve(Phi, R).reshape(N + 1, n, k)
        Cl = m.C0[None] + p[:, None, None] * m.C1[None]
        dl = x @ m.C1.T + m.D0[:, 0] + 2.0 * p[:, None] * m.D1[:, 0]  # dy/dp
        J = Cl @ D + dl[:, :, None] * Pt[:, None, :]
        return y, J.reshape((N + 1) * 2, k)
