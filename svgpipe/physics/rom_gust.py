"""The exact response of the coupled ROM's linear part to an analytic 1-cos gust (Eq. 4).

Between the samples the first-order hold of :mod:`svgpipe.physics.rom_stepping` treats u_g as piecewise
linear, a second-order error for a gust known in closed form (1.9e-4 of the peak at dt = 1 ms for k = 2). On
``[t0, t0 + T]`` (T = 2H/u_inf) the gust channels of the input are a constant plus a harmonic,

    [u_g/u_inf, u_g'/u_inf] = E w(t),   w = [1, cos(omega tau), sin(omega tau)],   tau = t - t0,
    E = [[a, -a, 0], [0, 0, a omega]],   a = A_g / (2 u_inf),
    dw/dt = S w,   S = [[0, 0, 0], [0, 0, -omega], [0, omega, 0]]

(an exosystem), so over a step that lies inside the gust the gust's contribution to the state is exact:
``q_n = P(dt) w(tau_n)`` with P(h) the top-right block of ``expm([[A, B_g E], [0, S]] h)``. A step cut by the
gust's start or end is split there: ``q_n = expm(A (t_{n+1} - b)) P(b - a) w(a - t0)`` for the gust's part
[a, b] of the step. Outside the gust the contribution is zero. The integrators add q_n to the first-order
hold of the other inputs (whose gust channels are then zero); the nonlinear remainder still sees the exact
samples of u_g. Units: t in s, omega in rad/s, u_g in m/s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.gust import OneMinusCosGust
from svgpipe.physics.rom_types import CaseForcing

GUST_CHANNELS = (0, 1)
"""u_g/u_inf and u_g'/u_inf in the ROM's input vector."""


@dataclass(frozen=True)
class GustIncrements:
    """Per step n: the exact state increment of the analytic gusts (module docstring), for every (model, case).

    P: (m, c, n_x, 3) the full-step gain; w: (n_t - 1, c, 3) the exosystem state at the start of each step
    that lies wholly inside its case's gust (zero elsewhere); edges: step -> (m, c, n_x) increments of the steps
    cut by a gust's start or end; active: (n_t - 1,) a step with any contribution.
    """

    P: NDArray[np.float64]
    w: NDArray[np.float64]
    edges: dict[int, NDArray[np.float64]]
    active: NDArray[np.bool_]

    def at(self, n: int, models: NDArray[np.int64] | None = None) -> NDArray[np.float64] | None:
        """The increment of step n (n -> n + 1) for ``models`` (default all), (m, c, n_x); None when zero."""
        if not self.active[n]:
            return None
        P = self.P if models is None else self.P[models]
        q = np.matmul(P, self.w[n][None, :, :, None])[..., 0]
        if n in self.edges:
            q += self.edges[n] if models is None else self.edges[n][models]
        return q


def gust_increments(A: NDArray, B: NDArray, cases: Sequence[CaseForcing], dt: float, u_inf: float, n_t: int
                    ) -> GustIncrements | None:
    """The exact gust increments for the cases with an analytic gust (None if there is none).

    A (m, n_x, n_x), B (m, n_x, n_U): the linear part of each model (1/s); u_inf: the speed the ROM's gust
    channels are normalized by (m/s); n_t: steps + 1 of the batch.
    """
    gusts = [c.gust for c in cases]
    if all(g is None for g in gusts):
        return None
    import scipy.linalg  # lazy: importing scipy.linalg costs CLI start-up on every run

    n_m, n_x, n_c = A.shape[0], A.shape[1], len(cases)
    P = np.zeros((n_m, n_c, n_x, 3))
    w = np.zeros((n_t - 1, n_c, 3))
    edges: dict[int, NDArray] = {}
    finite = np.all(np.isfinite(A), axis=(1, 2)) & np.all(np.isfinite(B), axis=(1, 2))
    for i, (case, g) in enumerate(zip(cases, gusts, strict=True)):
        if g is None:
            continue
        M = _augmented(A, B, g, u_inf)  # (m, n_x + 3, n_x + 3)

        def gain(h: float, M: NDArray = M) -> NDArray:
            out = np.zeros((n_m, n_x, 3))
            for m in np.flatnonzero(finite):
                out[m] = scipy.linalg.expm(M[m] * h)[:n_x, n_x:]
            return out

        P[:, i] = gain(dt)
        t = case.t
        n_steps = len(t) - 1
        start, end = t[:-1], t[1:]
        inside = (start >= g.t0) & (end <= g.t_end)
        tau = start[inside] - g.t0
        w[:n_steps][inside, i] = np.stack([np.ones_like(tau), np.cos(g.omega * tau), np.sin(g.omega * tau)], -1)
        cut = np.flatnonzero(~inside & (end > g.t0) & (start < g.t_end))
        for n in cut:
            a, b = max(start[n], g.t0), min(end[n], g.t_end)
            wa = np.array([1.0, np.cos(g.omega * (a - g.t0)), np.sin(g.omega * (a - g.t0))])
            q = gain(b - a) @ wa  # the gust's part of the step, from rest at a to b
            for m in np.flatnonzero(finite):
                q[m] = scipy.linalg.expm(A[m] * (end[n] - b)) @ q[m]  # then free to the step's end
            edges.setdefault(int(n), np.zeros((n_m, n_c, n_x)))[:, i] = q
    active = np.any(w != 0, axis=(1, 2))
    active[list(edges)] = True
    return GustIncrements(P, w, edges, active)


def _augmented(A: NDArray, B: NDArray, g: OneMinusCosGust, u_inf: float) -> NDArray:
    """[[A, B_g E], [0, S]] for each model (module docstring)."""
    n_m, n_x = A.shape[0], A.shape[1]
    a, om = g.amplitude / (2.0 * u_inf), g.omega
    E = np.array([[a, -a, 0.0], [0.0, 0.0, a * om]])
    M = np.zeros((n_m, n_x + 3, n_x + 3))
    M[:, :n_x, :n_x] = A
    M[:, :n_x, n_x:] = B[:, :, list(GUST_CHANNELS)] @ E
    M[:, n_x + 1, n_x + 2] = -om
    M[:, n_x + 2, n_x + 1] = om
    return M


def hold_inputs(U: NDArray, cases: Sequence[CaseForcing]) -> NDArray:
    """The inputs the first-order hold sees: U with the gust channels of the cases with an analytic gust zeroed."""
    if all(c.gust is None for c in cases):
        return U
    out = U.copy()
    for i, case in enumerate(cases):
        if case.gust is not None:
            out[i, :, list(GUST_CHANNELS)] = 0.0
    return out


__all__ = ["GUST_CHANNELS", "GustIncrements", "gust_increments", "hold_inputs"]
