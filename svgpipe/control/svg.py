"""The SVG subsystem: theta_SVG -> Kuessner filter -> p = u -> LPV model (Eq. 18) -> y = [dC_L, dC_M].

theta_SVG (rad, 0 = flush) is taken as LINEAR between the controller's time levels: a command sets the angle
at the next time level (what a CFD solver does when it rotates the overset mesh to the commanded angle for its
next time step). p = u = z_K(theta_SVG) is the exact Kuessner filter of :mod:`svgpipe.physics.indicial`
(first-order hold), and the LPV state is advanced by :func:`svgpipe.physics.lpv.lpv_step_maps` with p linear
between time levels: stepping it reproduces :func:`svgpipe.synth.truth.svg_loads` (the batch path) to round-off.
The loads y do not depend on the wing's state; they are added to the gust model's loads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.indicial import IndicialFunction
from svgpipe.physics.lpv import LpvModel, batched_expm, lpv_step_maps
from svgpipe.physics.reference import Reference


@dataclass(frozen=True, eq=False)
class SvgSubsystem:
    """The LPV model of the SVG loads with its scheduling filter (``kuessner``) and reference (time scale).

    Requires one input and two outputs (u = p, y = [dC_L, dC_M]).
    """

    lpv: LpvModel
    kuessner: IndicialFunction
    ref: Reference

    def __post_init__(self) -> None:
        if self.lpv.n_u != 1 or self.lpv.n_y != 2:
            raise ValueError(f"the SVG LPV model must have 1 input and 2 outputs, got {self.lpv.n_u} and "
                             f"{self.lpv.n_y}")

    @property
    def n_w(self) -> int:
        """Kuessner filter states."""
        return self.kuessner.n_states

    @property
    def n_x(self) -> int:
        """LPV hidden states."""
        return self.lpv.n_x

    def filter_step(self, h: float | NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """FOH coefficients of the Kuessner filter states over a step h (s): ``w1 = e w0 + c0 th0 + c1 th1``."""
        return self.kuessner.foh_step(self.ref.time_scale, h)

    def p_of(self, w: NDArray, theta: NDArray | float) -> NDArray:
        """p = sum(w) + phi0 theta (rad); w (..., n_w)."""
        return np.sum(w, axis=-1) + self.kuessner.phi0 * np.asarray(theta)

    def loads(self, x: NDArray, p: NDArray | float) -> NDArray:
        """y = (C0 + p C1) x + (D0 + p D1) p: x (..., n_x), p (...) -> (..., 2)."""
        m = self.lpv
        p = np.asarray(p, dtype=float)[..., None]
        return x @ m.C0.T + p * (x @ m.C1.T) + p * m.D0[:, 0] + p * p * m.D1[:, 0]


class FrozenSteps:
    """Step maps of the LPV state equation with A, B frozen at a step's midpoint p (rad), tabulated.

    For ``x' = A(p) x + v`` with v linear over a step h (s): ``x1 = Phi x0 + Gam0 v0 + Gam1 v1`` (FOH,
    :mod:`svgpipe.physics.discretize`). The maps are smooth in p, so they are computed once on ``n`` points of
    [p_min, p_max] and interpolated linearly (error ~ (A1 h dp)^2 / 8, about 1e-8 here); p outside is clipped.
    This is the MPC's own (second-order) scheme; the plant uses the fourth-order Magnus steps of
    :func:`~svgpipe.physics.lpv.lpv_step_maps`.
    """

    def __init__(self, lpv: LpvModel, h: float, p_min: float, p_max: float, n: int = 257) -> None:
        k = lpv.n_x
        self.p = np.linspace(p_min, p_max, n)
        M = np.zeros((n, 3 * k, 3 * k))
        M[:, :k, :k] = (lpv.A0[None] + self.p[:, None, None] * lpv.A1[None]) * h
        M[:, :k, k:2 * k] = np.eye(k) * h
        M[:, k:2 * k, 2 * k:] = np.eye(k) * h
        E = batched_expm(M)
        G1 = E[:, :k, 2 * k:] / h
        self._table = np.stack([E[:, :k, :k], E[:, :k, k:2 * k] - G1, G1], axis=1)  # (n, 3, k, k)
        self._dp = (p_max - p_min) / (n - 1)
        self._n = n

    def __call__(self, p_mid: NDArray) -> NDArray:
        """(K, 3, n_x, n_x): [Phi, Gam0, Gam1] of each step with midpoint p_mid (K,), rad."""
        pos = np.clip((np.asarray(p_mid, dtype=float) - self.p[0]) / self._dp, 0.0, self._n - 1.0)
        i = np.minimum(pos.astype(int), self._n - 2)
        f = (pos - i)[:, None, None, None]
        return self._table[i] + f * (self._table[i + 1] - self._table[i])


class SvgStepper:
    """The SVG subsystem advanced one period ``dt`` (s) at a time from rest (theta = 0, zero states).

    Without ``frozen`` the LPV state takes the fourth-order Magnus steps of
    :func:`~svgpipe.physics.lpv.lpv_step_maps` (what the synthetic truth's batch simulation does); with a
    :class:`FrozenSteps` table for ``dt``, the MPC's own cheaper midpoint-frozen steps.
    """

    def __init__(self, svg: SvgSubsystem, dt: float, frozen: FrozenSteps | None = None) -> None:
        self.svg = svg
        self.dt = float(dt)
        self.frozen = frozen
        self._e, self._c0, self._c1 = svg.filter_step(self.dt)
        self._t = np.array([0.0, self.dt])
        self.reset()

    def reset(self) -> None:
        self.theta = 0.0
        self.w = np.zeros(self.svg.n_w)
        self.x = np.zeros(self.svg.n_x)
        self.p = 0.0

    def step(self, theta_next: float) -> None:
        """Advance to the next time level, where the angle is ``theta_next`` (rad), linear in between."""
        w1 = self._e * self.w + self._c0 * self.theta + self._c1 * theta_next
        p1 = float(self.svg.p_of(w1, theta_next))
        if self.frozen is None:
            pp = np.array([self.p, p1])
            Phi, g = lpv_step_maps(self.svg.lpv, self._t, pp, pp)
            self.x = Phi[0] @ self.x + g[0]
        else:
            m, pm = self.svg.lpv, 0.5 * (self.p + p1)
            Phi, G0, G1 = self.frozen(np.array([pm]))[0]
            B = m.B0[:, 0] + pm * m.B1[:, 0]
            self.x = Phi @ self.x + G0 @ (B * self.p) + G1 @ (B * p1)
        self.w, self.p, self.theta = w1, p1, float(theta_next)

    def loads(self) -> NDArray:
        """[dC_L, dC_M] of the SVG at the current time level."""
        return self.svg.loads(self.x, self.p)
