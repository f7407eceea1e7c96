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

from svgpipe.control.svg import RATE_SIGNAL, SvgSubsystem, angle_function, step_maps
from svgpipe.models.controller_file import Limits
from svgpipe.models.gust_file import GustModelFile
from svgpipe.physics.discretize import foh
from svgpipe.physics.rom_equations import linearized_rom
from svgpipe.physics.svg_coupling import MOTION_SIGNALS, PAPER_SIGNAL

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


def _bmm(a: NDArray, b: NDArray) -> NDArray:
    """Batched a @ b, (K, r, m) @ (K, m, c); an outer product when m = 1 (cheaper than numpy's matmul loop)."""
    return a * b if a.shape[-1] == 1 else a @ b


def motion_gain(wing: WingPrediction) -> NDArray:
    """G_m ((N + 1) 2, (N + 1) 2): the wing's [h (m), theta (rad)] at the grid points j = 0..N (rows 2 j + c) per
    unit SVG load [dC_L, dC_M] at grid point i (columns 2 i + channel); row block j = 0 is zero (the motion now
    is measured). The wing is time-invariant, so the responses to a load at i = 0 and at i = 1 give every
    column (a load at i >= 1 acts from z_i on, shifted)."""
    N = wing.N
    unit = np.zeros((N + 1, 2, 4))
    unit[0, 0, 0] = unit[0, 1, 1] = unit[1, 0, 2] = unit[1, 1, 3] = 1.0
    r = wing.response(None, unit, False).reshape(N, N_Z, 4)[:, 2:4]  # (output j - 1, motion, column)
    G = np.zeros((N + 1, 2, N + 1, 2))
    G[1:, :, 0, :] = r[:, :, 0:2]
    j, i = np.meshgrid(np.arange(1, N + 1), np.arange(1, N + 1), indexing="ij")
    keep = j >= i
    G[j[keep], :, i[keep], :] = r[(j - i)[keep], :, 2:4]
    return G.reshape((N + 1) * 2, (N + 1) * 2)


class SvgPrediction:
    """The SVG loads on the grid, linearised along a nominal angle history (module docstring), for any LPV model
    of :class:`~svgpipe.control.svg.SvgSubsystem` (its signals on the grid as in :class:`~svgpipe.control.svg
    .SvgStepper`: the rate |theta_j - theta_(j-1)| / h over the grid step ending at j).

    p_max (rad): theta_max, the largest SVG angle (it bounds the tabulated step maps,
    :func:`~svgpipe.control.svg.step_maps`); rate_max (rad/s): the rate limit (default :class:`~svgpipe.models
    .controller_file.Limits`'s). ``wing``: the wing's prediction, needed when the model is scheduled on the
    wing's motion (h, theta), which then depends on the SVG loads themselves (:meth:`linearise`).
    """

    def __init__(self, svg: SvgSubsystem, h: float, N: int, p_max: float, *, rate_max: float | None = None,
                 wing: WingPrediction | None = None) -> None:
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
        self.theta_max = float(p_max)
        self.rate_max = Limits().rate_max if rate_max is None else float(rate_max)
        # banded storage of I - sub(Phi): Phi_j[r, c] sits at row (j + 1) n + r, column j n + c
        n = svg.n_x
        self._ab = np.zeros((2 * n, (N + 1) * n))
        self._ab[0] = 1.0
        j, r, c = np.meshgrid(np.arange(N), np.arange(n), np.arange(n), indexing="ij")
        self._ab_rows = ((j + 1) * n + r - (j * n + c)).ravel()
        self._ab_cols = (j * n + c).ravel()
        self._Pt1 = np.ascontiguousarray(Pt[:, 1:])  # theta_0 is fixed: derivatives w.r.t. theta_1..theta_N
        self.frozen = step_maps(svg, h, self.theta_max, self.rate_max)
        # a step's frozen signals: the mean of its ends; the rate: its own, (theta_(j+1) - theta_j) / h (the
        # angle is linear over the step: the mean with the previous step's rate would lag it by h / 2)
        rate = np.array([n == RATE_SIGNAL for n in svg.names])
        self._mid0, self._mid1 = np.where(rate, 0.0, 0.5), np.where(rate, 1.0, 0.5)
        self._unique = tuple(dict.fromkeys(svg.names))
        self._fold = np.array([[float(n == v) for v in self._unique] for n in svg.names])  # names -> distinct
        self.Gm = None
        if svg.needs_motion:
            if wing is None:
                raise ValueError(f"an LPV model scheduled on {', '.join(svg.signals)} needs the wing's prediction")
            self.Gm = motion_gain(wing)
        self._fast = len(self._unique) == 1 and svg.n_p == 1 and self.Gm is None  # u = p: _linearise_one

    def p_of(self, w0: NDArray, theta: NDArray) -> NDArray:
        """z_K (N + 1,) on the grid from the filter state now (n_w,) and the angles theta (N + 1,), rad."""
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

    def signals(self, w0: NDArray, theta: NDArray, rate0: float = 0.0, motion: NDArray | None = None) -> NDArray:
        """(N + 1, n_p + 1): the scheduling signals and the input on the grid; rate0 (rad/s): the rate now,
        motion (N + 1, 2): the wing's [h (m), theta (rad)] on the grid (zero if None)."""
        z_k = self.p_of(w0, theta)
        if self.svg.paper:
            return self.svg.schedule(theta, z_k, z_k, z_k, z_k)  # only z_K is used
        rate = np.empty(self.N + 1)
        rate[0] = rate0
        rate[1:] = np.abs(np.diff(theta)) / self.h
        m = np.zeros((self.N + 1, 2)) if motion is None else motion
        return self.svg.schedule(theta, z_k, rate, m[:, 0], m[:, 1])

    def nominal(self, w0: NDArray, x0: NDArray, theta: NDArray, *, rate0: float = 0.0,
                motion: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray, tuple]:
        """(signals (N + 1, n_p + 1), x (N + 1, n_x), y (N + 1, 2), step maps) of the nonlinear SVG model along
        theta (N + 1,), the wing's motion given (:meth:`signals`).

        Each step has the LPV matrices frozen at its midpoint (second order in h; the pipeline's simulations use
        the fourth-order Magnus scheme of :func:`~svgpipe.physics.lpv.lpv_step_maps`).
        """
        m, n = self.svg.multi, self.svg.n_x
        S = self.signals(w0, theta, rate0, motion)
        Sm = self._mid0 * S[:-1] + self._mid1 * S[1:]
        self._Pm = Sm[:, :-1]  # kept for the step maps' derivatives (linearise)
        maps = self.frozen(self._Pm)
        Phi, G0, G1 = steps = maps[:, 0], maps[:, 1], maps[:, 2]
        Bm = m.B0[:, 0][None] + self._Pm @ m.Bp[:, :, 0]  # B(p_mid)
        v = np.empty((self.N, 3 * n, 1))  # [x_j, B u_j, B u_(j+1)] per step, x_j filled in below
        v[:, n:2 * n, 0], v[:, 2 * n:, 0] = Bm * S[:-1, -1:], Bm * S[1:, -1:]
        self._Bv = Bm, v  # kept for linearise
        rhs = np.empty((self.N + 1, n))
        rhs[0] = x0
        rhs[1:] = (G0 @ v[:, n:2 * n] + G1 @ v[:, 2 * n:])[..., 0]
        x = self._solve(Phi, rhs.reshape(-1, 1)).reshape(self.N + 1, n)
        return S, x, self.svg.loads(x, S), steps

    def free_motion(self, free: NDArray, motion0: tuple[float, float]) -> NDArray:
        """The wing's motion (N + 1, 2) without SVG loads: now (motion0) and the rows h, theta of ``free``."""
        out = np.empty((self.N + 1, 2))
        out[0] = motion0
        out[1:] = np.asarray(free).reshape(self.N, N_Z)[:, 2:4]
        return out

    def coupled_loads(self, w0: NDArray, x0: NDArray, theta: NDArray, free: NDArray, *, rate0: float = 0.0,
                      motion0: tuple[float, float] = (0.0, 0.0), tol: float = 1e-13, max_passes: int = 50
                      ) -> NDArray:
        """y (N + 1, 2) along theta with the wing's motion that these loads cause (free: the wing's outputs
        without SVG loads, (N 4,)): the fixed point y = Y(theta, m_free + G_m y), by passes until y changes by
        at most ``tol``; the plain nominal loads for a model that is not scheduled on the motion."""
        if self.Gm is None:
            return self.nominal(w0, x0, theta, rate0=rate0)[2]
        m_free = self.free_motion(free, motion0)
        y = np.zeros((self.N + 1, 2))
        for _ in range(max_passes):
            y_new = self.nominal(w0, x0, theta, rate0=rate0, motion=m_free + (self.Gm @ y.ravel()).reshape(-1, 2))[2]
            change, y = float(np.max(np.abs(y_new - y))), y_new
            if change <= tol:
                break
        return y

    def _signal_derivatives(self, theta: NDArray, basis: NDArray | None) -> NDArray:
        """d(signals, input) / d(coordinates) (N + 1, n_unique, k [+ 2 N]), one row per distinct name of the
        signals and the input (the paper's u = p: one): the basis coordinates, then (for a
        model scheduled on the wing's motion) the wing's h and theta at the grid points 1..N (columns 2 (j-1) + c).

        |theta_svg'| = |theta_j - theta_(j-1)| / h is not differentiable where the nominal rate is zero, and no
        linear model holds on both sides (moving either angle, in either direction, raises the rate; even at a
        limit, where the angles can move one way only, the difference can take either sign). There the
        derivative is 0, the mean of the two one-sided derivatives (the least-biased linear model of the V);
        elsewhere it is sign(theta_j - theta_(j-1)) / h, exact. The MPC re-linearises every period along its
        shifted plan, so a planned move is linearised on its own branch from the next period on.
        """
        N, h = self.N, self.h
        k = N if basis is None else basis.shape[1]
        if self._unique == (PAPER_SIGNAL,):  # the paper's form: z_K's filter only
            return (self._Pt1 if basis is None else self._Pt1 @ basis)[:, None, :]
        Bz = np.zeros((N + 1, k))
        Bz[1:] = np.eye(N) if basis is None else basis  # d theta_j / d coordinates
        n_m = 2 * N if self.Gm is not None else 0
        out = np.zeros((N + 1, len(self._unique), k + n_m))
        for i, name in enumerate(self._unique):
            if name == PAPER_SIGNAL:
                d = self._Pt1 if basis is None else self._Pt1 @ basis
            elif name == RATE_SIGNAL:
                dth = np.diff(theta)
                sign = np.where(np.abs(dth) <= 1e-12, 0.0, np.sign(dth))
                d = np.zeros((N + 1, k))
                d[1:] = (sign / h)[:, None] * (Bz[1:] - Bz[:-1])
            elif name in MOTION_SIGNALS:
                d = np.zeros((N + 1, k))
                c = MOTION_SIGNALS.index(name)
                out[np.arange(1, N + 1), i, k + 2 * np.arange(N) + c] = 1.0
            else:
                d = angle_function(name, theta)[1][:, None] * Bz
            out[:, i, :k] = d
        return out

    def _linearise_one(self, y: NDArray, x: NDArray, S: NDArray, c: NDArray, G0: NDArray, G1: NDArray,
                       Bm: NDArray, u0: NDArray, u1: NDArray, Phi: NDArray, dS: NDArray) -> tuple[NDArray, NDArray]:
        """:meth:`linearise` for one signal that is also the input (u = p, the paper's form): the same
        products, with every (signal, input) column folded into one (fewer small numpy calls per MPC step)."""
        mm, N, n = self.svg.multi, self.N, self.svg.n_x
        b1 = mm.Bp[0, :, 0]
        t0 = G0 @ np.stack([b1 * u0, Bm], axis=2)  # (N, n, 2): Gam0 B_1 u_j, Gam0 B(p_mid)
        t1 = G1 @ np.stack([b1 * u1, Bm], axis=2)
        e = c[:, :, 0] + t0[:, :, 0] + t1[:, :, 0]  # d step / d p_mid
        q0 = self._mid0[0] * e + t0[:, :, 1]
        q1 = self._mid1[0] * e + t1[:, :, 1]
        d = dS[:, 0, :]
        R = np.zeros(((N + 1) * n, d.shape[1]))
        R[n:] = (q0[:, :, None] * d[:-1, None, :] + q1[:, :, None] * d[1:, None, :]).reshape(N * n, -1)
        D = self._solve(Phi, R).reshape(N + 1, n, -1)
        p = S[:, :1]
        Cl = mm.C0[None] + p[:, :, None] * mm.Cp[0][None]
        dl = x @ mm.Cp[0].T + mm.D0[:, 0] + 2.0 * p * mm.Dp[0, :, 0]  # dy/dp with u = p
        J = Cl @ D + dl[:, :, None] * d[:, None, :]
        return y, J.reshape((N + 1) * 2, -1)

    def linearise(self, w0: NDArray, x0: NDArray, theta: NDArray, basis: NDArray | None = None, *,
                  rate0: float = 0.0, motion0: tuple[float, float] = (0.0, 0.0), free: NDArray | None = None,
                  motion_passes: int = 1) -> tuple[NDArray, NDArray]:
        """(y_bar (N + 1, 2), J basis ((N + 1) 2, m)): the loads along theta (N + 1,) and their derivatives with
        respect to theta_1 .. theta_N (theta_0, the angle now, is fixed) times ``basis`` (N, m; default the
        identity, m = N); rows 2 j + channel. rate0 (rad/s), motion0 (h m, theta rad): the SVG rate and the wing's
        motion now; free (N 4,): the wing's outputs without SVG loads (:meth:`WingPrediction.free`), needed for
        a model scheduled on the motion.

        The exact derivative of :meth:`nominal`'s steps x_(j+1) = Phi_j x_j + Gam0_j B_j u_j + Gam1_j B_j u_(j+1)
        (maps and B_j at the step's midpoint signals, their derivatives from the step maps), through the signals'
        chains of :meth:`_signal_derivatives`; solved for all columns at once as one unit-lower-triangular banded
        system (LAPACK dtbtrs). With the motion m as a signal, y = Y(theta, m) and m = m_free + G_m y: the loads
        are linearised at (theta, m_bar), m_bar after ``motion_passes`` passes of that fixed point from m_free
        (the MPC: one; the Jacobian is then first-order accurate in the passes' remaining change), and the linear
        coupling solved exactly, y = (I - J_m G_m)^-1 (y_bar + J_m (m_free - m_bar) + J_theta d theta).
        """
        mm = self.svg.multi
        m_free = m_bar = None
        if self.Gm is not None:
            if free is None:
                raise ValueError("a model scheduled on the wing's motion needs the wing's free response")
            m_free = m_bar = self.free_motion(free, motion0)
            for _ in range(motion_passes):
                y0 = self.nominal(w0, x0, theta, rate0=rate0, motion=m_bar)[2]
                m_bar = m_free + (self.Gm @ y0.ravel()).reshape(-1, 2)
        S, x, y, (Phi, G0, G1) = self.nominal(w0, x0, theta, rate0=rate0, motion=m_bar)
        N, n = self.N, self.svg.n_x
        dS = self._signal_derivatives(theta, basis)  # (N + 1, n_s, K)
        K = dS.shape[2]
        u0, u1 = S[:-1, -1:], S[1:, -1:]
        Bm, v = self._Bv
        # the step's derivatives in its midpoint p_i (exact, of the maps used): dPhi x_j + dGam0 v0 + dGam1 v1
        # + (Gam0 u_j + Gam1 u_(j+1)) B_i, half to each end; in the input: Gam0 B(p_mid), Gam1 B(p_mid)
        n_p = mm.n_p
        v[:, :n, 0] = x[:-1]
        c = (self.frozen.derivative_rows(self._Pm) @ v).reshape(N, n_p, n).transpose(0, 2, 1)
        if self._fast:
            return self._linearise_one(y, x, S, c, G0, G1, Bm, u0, u1, Phi, dS)
        # [Gam0 Gam1] @ [[B_i u_j, B(p_mid), 0], [B_i u_(j+1), 0, B(p_mid)]]: the rest of c and the input's columns
        W = np.zeros((N, 2 * n, n_p + 2))
        W[:, :n, :n_p] = mm.Bp[:, :, 0].T[None] * u0[:, :, None]
        W[:, n:, :n_p] = mm.Bp[:, :, 0].T[None] * u1[:, :, None]
        W[:, :n, n_p], W[:, n:, n_p + 1] = Bm, Bm
        GW = np.concatenate([G0, G1], axis=2) @ W
        c += GW[:, :, :n_p]
        Q0 = np.concatenate([self._mid0[:-1] * c, GW[:, :, n_p:n_p + 1]], axis=2) @ self._fold  # (N, n, n_unique)
        Q1 = np.concatenate([self._mid1[:-1] * c, GW[:, :, n_p + 1:]], axis=2) @ self._fold
        R = np.zeros(((N + 1) * n, K))
        R[n:] = _bmm(Q0, dS[:-1]).reshape(N * n, K)
        R[n:] += _bmm(Q1, dS[1:]).reshape(N * n, K)
        D = self._solve(Phi, R).reshape(N + 1, n, K)
        P, u = S[:, :-1], S[:, -1:]
        Cl = mm.C0[None] + (P @ mm.Cp.reshape(n_p, -1)).reshape(N + 1, 2, n)
        Dl = mm.D0[None, :, 0] + P @ mm.Dp[:, :, 0]  # D(p) (N + 1, 2)
        Cx = (x @ mm.Cp.transpose(2, 0, 1).reshape(n, n_p * 2)).reshape(N + 1, n_p, 2).transpose(0, 2, 1)
        dl = np.concatenate([Cx + mm.Dp[:, :, 0].T[None] * u[:, :, None], Dl[:, :, None]],
                            axis=2) @ self._fold  # dy/d(signals, input) (N + 1, 2, n_unique)
        J = (Cl @ D + _bmm(dl, dS)).reshape((N + 1) * 2, K)
        if self.Gm is None:
            return y, J
        k = K - 2 * N
        Jt, Jm = J[:, :k], J[:, k:]
        L = np.eye((N + 1) * 2) - Jm @ self.Gm[2:]
        rhs = np.column_stack([y.ravel() + Jm @ (m_free - m_bar)[1:].ravel(), Jt])
        sol = np.linalg.solve(L, rhs)
        return sol[:, 0].reshape(N + 1, 2), sol[:, 1:]
