"""The SVG subsystem: theta_SVG -> scheduling signals p_1..p_n_p and input u -> LPV model (Eq. 17-18) -> y.

Any LPV model of an ``svgpipe.lpv/1`` file: one or several scheduling signals and an input, each one of
:data:`svgpipe.physics.svg_coupling.SCHEDULING_SIGNALS`, computed at every time level from

- the SVG angle theta_SVG (rad, 0 = flush), LINEAR between the controller's time levels (a command sets the
  angle at the next time level, what a CFD solver does when it rotates the overset mesh for its next step):
  ``theta_svg``, ``theta_svg^2``, ``sin(theta_svg)``;
- its Kuessner filter states w: ``z_K(theta_svg)`` = sum(w) + phi0 theta_SVG, the exact filter of
  :mod:`svgpipe.physics.indicial` (first-order hold);
- the rate of the piecewise-linear angle: ``|theta_svg'|`` at level k is |theta_k - theta_(k-1)| / dt, the
  rate over the step that ENDS there (causal: known when the level is reached; 0 at rest at the first level);
- the wing's motion at the level: ``h`` (m, up) and ``theta`` (rad, nose-up), which the plant and the
  prediction model have (:mod:`svgpipe.control.plant`, :mod:`svgpipe.control.prediction`).

The LPV state is advanced by :func:`svgpipe.physics.lpv.lpv_step_maps` with p and u linear between time levels:
stepping it reproduces the batch path (:meth:`SvgSubsystem.batch_loads`, ``synth.truth.svg_loads`` given the
same rate samples) to round-off. The loads y = [dC_L, dC_M] are added to the gust model's loads.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from svgpipe.physics.indicial import IndicialFunction, kuessner_filter
from svgpipe.physics.lpv import _SQRT3_6, AnyLpvModel, MultiLpvModel, batched_expm, lpv_step_maps, simulate_lpv
from svgpipe.physics.reference import Reference
from svgpipe.physics.svg_coupling import (
    MOTION_SIGNALS,
    PAPER_SIGNAL,
    SCHEDULING_SIGNALS,
    SvgRecord,
    scheduling_inputs,
)

RATE_SIGNAL = "|theta_svg'|"
ANGLE_SIGNALS: tuple[str, ...] = ("theta_svg", "theta_svg^2", "sin(theta_svg)")
"""Signals that are a pointwise function of the angle."""


def angle_function(name: str, theta: NDArray) -> tuple[NDArray, NDArray]:
    """(value, derivative d/dtheta) of an :data:`ANGLE_SIGNALS` signal at theta (rad)."""
    if name == "theta_svg":
        return theta, np.ones_like(theta)
    if name == "theta_svg^2":
        return theta * theta, 2.0 * theta
    if name == "sin(theta_svg)":
        return np.sin(theta), np.cos(theta)
    raise ValueError(f"{name!r} is not a function of the SVG angle alone")


@dataclass(frozen=True, eq=False)
class SvgSubsystem:
    """The LPV model of the SVG loads, the names of its scheduling ``signals`` (one per p_i, matrix order) and
    ``input``, the Kuessner filter of ``z_K(theta_svg)`` and the reference (its time scale).

    Requires one input and two outputs (y = [dC_L, dC_M]); default: the paper's p = u = z_K(theta_svg).
    Frozen; compared and hashed by identity (its arrays have no value equality). Made from those five fields
    only: the arrays derived from them in ``__post_init__`` are neither arguments nor in its repr.
    """

    lpv: AnyLpvModel
    kuessner: IndicialFunction
    ref: Reference
    signals: tuple[str, ...] = (PAPER_SIGNAL,)
    input: str = PAPER_SIGNAL

    def __post_init__(self) -> None:
        if self.lpv.n_u != 1 or self.lpv.n_y != 2:
            raise ValueError(f"the SVG LPV model must have 1 input and 2 outputs, got {self.lpv.n_u} and "
                             f"{self.lpv.n_y}")
        object.__setattr__(self, "signals", tuple(self.signals))
        unknown = [n for n in (*self.signals, self.input) if n not in SCHEDULING_SIGNALS]
        if unknown:
            raise ValueError(f"unknown scheduling signal {unknown[0]!r}; known: {', '.join(SCHEDULING_SIGNALS)}")
        if len(self.signals) != self.lpv.n_p:
            raise ValueError(f"{len(self.signals)} scheduling signals named for a model with {self.lpv.n_p}")
        m = self.lpv.as_multi()
        object.__setattr__(self, "multi", m)
        C = np.concatenate([m.C0[None], m.Cp]).transpose(2, 0, 1).reshape(m.n_x, -1)  # (n_x, (n_p + 1) 2)
        D = np.concatenate([m.D0[None], m.Dp])[:, :, 0].reshape(1, -1)
        object.__setattr__(self, "_CD", np.concatenate([C, D]))
        for key, value in (("_C0T", m.C0.T), ("_C1T", m.Cp[0].T if m.n_p else None),
                           ("_D0", m.D0[:, 0]), ("_D1", m.Dp[0, :, 0] if m.n_p else None)):
            object.__setattr__(self, key, value)

    multi: MultiLpvModel = field(init=False, repr=False)
    """the model as a :class:`~svgpipe.physics.lpv.MultiLpvModel` (set in __post_init__)"""
    _CD: NDArray = field(init=False, repr=False)
    _C0T: NDArray = field(init=False, repr=False)
    _C1T: NDArray = field(init=False, repr=False)
    _D0: NDArray = field(init=False, repr=False)
    _D1: NDArray = field(init=False, repr=False)

    @property
    def n_w(self) -> int:
        """Kuessner filter states."""
        return self.kuessner.n_states

    @property
    def n_x(self) -> int:
        """LPV hidden states."""
        return self.lpv.n_x

    @property
    def n_p(self) -> int:
        return self.lpv.n_p

    @property
    def paper(self) -> bool:
        """p = u = z_K(theta_svg), one signal (the paper's Eq. 18)."""
        return self.signals == (PAPER_SIGNAL,) and self.input == PAPER_SIGNAL

    @property
    def needs_motion(self) -> bool:
        """A signal or the input is the wing's heave or pitch."""
        return any(n in MOTION_SIGNALS for n in (*self.signals, self.input))

    @property
    def names(self) -> tuple[str, ...]:
        """The signals, then the input: the columns of :meth:`schedule`."""
        return (*self.signals, self.input)

    def filter_step(self, h: float | NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """FOH coefficients of the Kuessner filter states over a step h (s): ``w1 = e w0 + c0 th0 + c1 th1``."""
        return self.kuessner.foh_step(self.ref.time_scale, h)

    def p_of(self, w: NDArray, theta: NDArray | float) -> NDArray:
        """z_K (rad) = sum(w) + phi0 theta; w (..., n_w)."""
        return np.sum(w, axis=-1) + self.kuessner.phi0 * np.asarray(theta)

    def signal(self, name: str, theta: NDArray, z_k: NDArray, rate: NDArray, h: NDArray, pitch: NDArray
               ) -> NDArray:
        """One signal from the SVG angle theta (rad), its Kuessner filter z_k (rad), its rate (rad/s, >= 0)
        and the wing's heave h (m) and pitch (rad), all of the same shape."""
        if name == PAPER_SIGNAL:
            return z_k
        if name == RATE_SIGNAL:
            return rate
        if name == "h":
            return h
        if name == "theta":
            return pitch
        return angle_function(name, theta)[0]

    def schedule(self, theta: NDArray, z_k: NDArray, rate: NDArray, h: NDArray, pitch: NDArray) -> NDArray:
        """(..., n_p + 1): the signals p_1..p_n_p and the input u (:meth:`signal`)."""
        if self.paper:  # the fast path of the paper's p = u = z_K
            z = np.asarray(z_k, dtype=float)
            out = np.empty((*z.shape, 2))
            out[..., 0] = out[..., 1] = z
            return out
        args = [np.asarray(a, dtype=float) for a in (theta, z_k, rate, h, pitch)]
        return np.stack([self.signal(n, *args) for n in self.names], axis=-1)

    def loads(self, x: NDArray, s: NDArray) -> NDArray:
        """y = C(p) x + D(p) u: x (..., n_x), s (..., n_p + 1) = [p, u] -> (..., 2)."""
        m = self.multi
        if self.paper:  # (C0 + p C1) x + (D0 + p D1) u (u = p when s comes from :meth:`schedule`)
            p, u = s[..., :1], s[..., 1:]
            return x @ self._C0T + p * (x @ self._C1T) + u * self._D0 + p * u * self._D1
        # one product for all blocks: [x, u] @ [[C0, C1, ...], [D0, D1, ...]]^T, then weighted by [1, p_1, ...]
        xu = np.concatenate([x, s[..., -1:]], axis=-1)
        blocks = (xu @ self._CD).reshape(*xu.shape[:-1], m.n_p + 1, 2)
        weights = np.concatenate([np.ones_like(s[..., :1]), s[..., :-1]], axis=-1)
        return np.einsum("...i,...iy->...y", weights, blocks) if m.n_p != 1 else (
            blocks[..., 0, :] + s[..., :1] * blocks[..., 1, :])

    def batch_loads(self, t: NDArray, theta: NDArray, h: NDArray | None = None, pitch: NDArray | None = None
                    ) -> NDArray:
        """y (n_t, 2) along a KNOWN angle history theta (rad) on the time levels t (s, uniform, from rest), the
        rate by backward differences as in :class:`SvgStepper`; h, pitch: the wing's motion (zero if None)."""
        t = np.asarray(t, dtype=float)
        theta = np.asarray(theta, dtype=float)
        if self.paper:  # the paper's form: one filter pass, u = p
            p, _ = kuessner_filter(t - t[0], theta, self.ref, fn=self.kuessner)
            return np.asarray(simulate_lpv(self.lpv, t, p, p)[0])
        rate = np.zeros_like(theta)
        rate[1:] = np.abs(np.diff(theta)) / np.diff(t)
        zeros = np.zeros_like(theta)
        record = SvgRecord(t, np.zeros((len(t), 2)), theta, rate, zeros if h is None else h,
                           zeros if pitch is None else pitch)
        P, u = scheduling_inputs(self.signals, self.input, record, ref=self.ref, kuessner=self.kuessner)
        return np.asarray(simulate_lpv(self.lpv, t, P, u)[0])

    def signal_range(self, name: str, theta_max: float, rate_max: float) -> tuple[float, float] | None:
        """[lo, hi] a signal can take under the SVG limits (rad, rad/s); None for the wing's motion."""
        if name in MOTION_SIGNALS:
            return None
        hi = {PAPER_SIGNAL: theta_max, "theta_svg": theta_max, "theta_svg^2": theta_max**2,
              "sin(theta_svg)": float(np.sin(min(theta_max, np.pi / 2))), RATE_SIGNAL: rate_max}[name]
        return 0.0, hi


class FrozenSteps:
    """Step maps of the LPV state equation with A frozen at a step's midpoint p, tabulated (one signal).

    For ``x' = A(p) x + v`` with v linear over a step h (s): ``x1 = Phi x0 + Gam0 v0 + Gam1 v1`` (FOH,
    :mod:`svgpipe.physics.discretize`). The maps are smooth in p, so they are computed once on ``n`` points of
    [p_min, p_max] (default n = 257) and interpolated linearly (error ~ (A1 h dp)^2 / 8, about 1e-8 here); p
    outside is clipped to the range.
    This is the MPC's own (second-order) scheme; the plant uses the fourth-order Magnus steps of
    :func:`~svgpipe.physics.lpv.lpv_step_maps`.
    """

    def __init__(self, lpv: AnyLpvModel, h: float, p_min: float, p_max: float, n: int = 257) -> None:
        m = lpv.as_multi()
        if m.n_p != 1:
            raise ValueError(f"a table over p needs one scheduling signal, the model has {m.n_p}")
        self.p = np.linspace(p_min, p_max, n)
        self._table = _foh_maps(m.A0[None] + self.p[:, None, None] * m.Ap[0][None], h)  # (n, 3, k, k)
        self._dp = (p_max - p_min) / (n - 1)
        self._n = n
        k = m.n_x
        self._slope = (self._table[1:] - self._table[:-1]) / self._dp  # (n - 1, 3, k, k)
        self._last: tuple = (None, None)
        self._slope_rows = np.ascontiguousarray(self._slope.transpose(0, 2, 1, 3).reshape(n - 1, k, 3 * k))

    def _where(self, p_mid: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        if p_mid is self._last[0]:  # the same array as the last call (the MPC's nominal, then its Jacobian)
            return self._last[1]
        raw = (np.asarray(p_mid, dtype=float).reshape(-1) - self.p[0]) / self._dp
        pos = np.minimum(np.maximum(raw, 0.0), self._n - 1.0)
        i = np.minimum(pos.astype(int), self._n - 2)
        self._last = (p_mid, (pos, i, raw == pos))
        return self._last[1]

    def __call__(self, p_mid: NDArray) -> NDArray:
        """(K, 3, n_x, n_x): [Phi, Gam0, Gam1] of each step with midpoint p_mid (K,) or (K, 1)."""
        pos, i, _ = self._where(p_mid)
        return self._table[i] + ((pos - i) * self._dp)[:, None, None, None] * self._slope[i]

    def derivative(self, p_mid: NDArray) -> NDArray:
        """(K, 1, 3, n_x, n_x): d[Phi, Gam0, Gam1]/dp of what :meth:`__call__` returns (the slope of the
        interpolation; zero where p is clipped)."""
        _, i, inside = self._where(p_mid)
        return (self._slope[i] * inside[:, None, None, None])[:, None]

    def derivative_rows(self, p_mid: NDArray) -> NDArray:
        """(K, n_x, 3 n_x): [dPhi, dGam0, dGam1]/dp side by side (the layout that multiplies [x; v0; v1])."""
        _, i, inside = self._where(p_mid)
        return self._slope_rows[i] * inside[:, None, None]


class DirectSteps:
    """The same maps as :class:`FrozenSteps` for any number of signals, computed for each call (several
    signals: a table over n_p dimensions would be large; the wing's motion: unbounded), and their exact
    derivatives in p_i: the Frechet derivative of the exponential, the corner block of
    exp([[M, dM], [0, M]]) (Van Loan)."""

    def __init__(self, lpv: AnyLpvModel, h: float) -> None:
        self.m, self.h = lpv.as_multi(), float(h)

    def _A(self, P: NDArray) -> NDArray:
        P = np.asarray(P, dtype=float).reshape(-1, self.m.n_p)
        return self.m.A0[None] + np.einsum("ki,iab->kab", P, self.m.Ap)

    def __call__(self, P: NDArray) -> NDArray:
        """(K, 3, n_x, n_x) for midpoints P (K, n_p)."""
        return _foh_maps(self._A(P), self.h)

    def derivative(self, P: NDArray) -> NDArray:
        """(K, n_p, 3, n_x, n_x): d[Phi, Gam0, Gam1]/dp_i."""
        A, h, k, n_p = self._A(P), self.h, self.m.n_x, self.m.n_p
        K = A.shape[0]
        M = np.zeros((K, n_p, 6 * k, 6 * k))
        for off in (0, 3 * k):
            M[:, :, off:off + k, off:off + k] = (A * h)[:, None]
            M[:, :, off:off + k, off + k:off + 2 * k] = np.eye(k) * h
            M[:, :, off + k:off + 2 * k, off + 2 * k:off + 3 * k] = np.eye(k) * h
        M[:, :, :k, 3 * k:4 * k] = self.m.Ap[None] * h
        dE = batched_expm(M)[..., :k, 3 * k:]
        dG1 = dE[..., 2 * k:] / h
        return np.stack([dE[..., :k], dE[..., k:2 * k] - dG1, dG1], axis=2)

    def derivative_rows(self, P: NDArray) -> NDArray:
        """(K, n_p n_x, 3 n_x): [dPhi, dGam0, dGam1]/dp_i side by side, signal after signal."""
        d = self.derivative(P)
        K, n_p, _, k, _ = d.shape
        return d.transpose(0, 1, 3, 2, 4).reshape(K, n_p * k, 3 * k)


def _foh_maps(A: NDArray, h: float) -> NDArray:
    """(K, 3, k, k) [Phi, Gam0, Gam1] of x' = A x + v, v linear over h, for a stack A (K, k, k)."""
    K, k = A.shape[0], A.shape[-1]
    M = np.zeros((K, 3 * k, 3 * k))
    M[:, :k, :k] = A * h
    M[:, :k, k:2 * k] = np.eye(k) * h
    M[:, k:2 * k, 2 * k:] = np.eye(k) * h
    E = batched_expm(M)
    G1 = E[:, :k, 2 * k:] / h
    return np.stack([E[:, :k, :k], E[:, :k, k:2 * k] - G1, G1], axis=1)


def step_maps(svg: SvgSubsystem, h: float, theta_max: float, rate_max: float) -> FrozenSteps | DirectSteps:
    """The midpoint-frozen steps of h (s) (call with midpoints P (K, n_p) -> [Phi, Gam0, Gam1] (K, 3, n_x, n_x);
    ``derivative`` -> (K, n_p, 3, n_x, n_x)): a :class:`FrozenSteps` table for one signal of bounded range (5 %
    margins), else :class:`DirectSteps`."""
    m = svg.multi
    rng = svg.signal_range(svg.signals[0], theta_max, rate_max) if m.n_p == 1 else None
    if rng is None:
        return DirectSteps(m, h)
    lo, hi = rng
    return FrozenSteps(m, h, lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))


class MagnusStep:
    """One step of :func:`~svgpipe.physics.lpv.lpv_step_maps` (the fourth-order Magnus step, p and u linear over
    the step h s), for the stepping plant: ``(s0, s1) -> (Phi (n_x, n_x), g (n_x,))`` from the [p, u] at the
    step's ends (:meth:`SvgSubsystem.schedule`).

    The same floating-point operations in the same order on one step's 2-D arrays (a single scheduling signal:
    the sums over it are one product), without the batch function's input checks and stacking; equal to it to
    the last bit (tests/control/test_svg.py). Several signals go through the batch function itself.
    """

    def __init__(self, m: MultiLpvModel, h: float) -> None:
        self.m, self.h, self.n = m, float(h), m.n_x
        self._t = np.array([0.0, self.h])
        self._one = m.n_p == 1 and m.n_u == 1
        if self._one:
            self._A0, self._A1 = m.A0, m.Ap[0]
            self._b0, self._b1 = m.B0[:, 0], m.Bp[0, :, 0]
        self._h = float(np.diff(self._t)[0])
        self._k1, self._k2 = 0.5 * self._h, (np.sqrt(3.0) / 12.0) * self._h**2

    def _generator(self, c: float, s0: NDArray, s1: NDArray) -> NDArray:
        n = self.n
        pc = s0[0] + c * (s1[0] - s0[0])
        uc = s0[1] + c * (s1[1] - s0[1])
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = self._A0 + pc * self._A1
        M[:n, n] = uc * self._b0 + pc * self._b1 * uc
        return M

    def __call__(self, s0: NDArray, s1: NDArray) -> tuple[NDArray, NDArray]:
        if not self._one:
            ss = np.stack([s0, s1])
            Phi, g = lpv_step_maps(self.m, self._t, ss[:, :-1], ss[:, -1])
            return Phi[0], g[0]
        M1 = self._generator(0.5 - _SQRT3_6, s0, s1)
        M2 = self._generator(0.5 + _SQRT3_6, s0, s1)
        E = batched_expm(self._k1 * (M1 + M2) + self._k2 * (M2 @ M1 - M1 @ M2))
        n = self.n
        return E[:n, :n], E[:n, n]


class SvgStepper:
    """The SVG subsystem advanced one period ``dt`` (s) at a time from rest (theta = 0, zero states).

    Without ``frozen`` the LPV state takes the fourth-order Magnus steps of
    :func:`~svgpipe.physics.lpv.lpv_step_maps` (what the batch simulation does); with step maps for ``dt``
    (:func:`step_maps`, :class:`FrozenSteps`), the MPC's own cheaper midpoint-frozen steps.
    """

    def __init__(self, svg: SvgSubsystem, dt: float, frozen: Callable[[NDArray], NDArray] | None = None) -> None:
        self.svg = svg
        self.dt = float(dt)
        self.frozen = frozen
        self._e, self._c0, self._c1 = svg.filter_step(self.dt)
        self._m = svg.multi
        self._B0, self._BpT = self._m.B0[:, 0], self._m.Bp[:, :, 0].T
        self._magnus = MagnusStep(svg.multi, self.dt)
        self.reset()

    def reset(self) -> None:
        self.theta = 0.0
        self.rate = 0.0
        self.motion = (0.0, 0.0)
        self.w = np.zeros(self.svg.n_w)
        self.x = np.zeros(self.svg.n_x)
        self.s = self.svg.schedule(0.0, 0.0, 0.0, 0.0, 0.0)

    @property
    def p(self) -> float:
        """The first scheduling signal now (the paper's p)."""
        return float(self.s[0])

    def step(self, theta_next: float, motion_next: tuple[float, float] = (0.0, 0.0)) -> None:
        """Advance to the next time level, where the angle is ``theta_next`` (rad), linear in between, and the
        wing's (h m, theta rad) is ``motion_next`` (used only by a model scheduled on them)."""
        w1 = self._e * self.w + self._c0 * self.theta + self._c1 * theta_next
        rate1 = abs(theta_next - self.theta) / self.dt
        s1 = self.svg.schedule(theta_next, self.svg.p_of(w1, theta_next), rate1, *motion_next)
        if self.frozen is None:
            Phi, g = self._magnus(self.s, s1)
            self.x = Phi @ self.x + g
        else:
            sm = 0.5 * (self.s + s1)
            Phi, G0, G1 = self.frozen(sm[:-1])[0]
            B = self._B0 + self._BpT @ sm[:-1]
            self.x = Phi @ self.x + G0 @ (B * self.s[-1]) + G1 @ (B * s1[-1])
        self.w, self.s, self.theta, self.rate = w1, s1, float(theta_next), rate1
        self.motion = (float(motion_next[0]), float(motion_next[1]))

    def loads(self) -> NDArray:
        """[dC_L, dC_M] of the SVG at the current time level."""
        return self.svg.loads(self.x, self.s)
