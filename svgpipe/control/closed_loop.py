"""Closed-loop simulation: a controller and a :class:`~svgpipe.control.plant.CoupledPlant` in a 1-cos gust (or in
continuous turbulence, :class:`~svgpipe.control.disturbance.TurbulenceSpec`).

The loop, per period dt (the controller's), is what a CFD coupling does: measure the plant at t_n, hand the
controller the measurement and the gust preview u_g(t_n + i dt), i < preview_steps (at the leading edge,
known from upstream sensing), and advance the plant to t_(n+1), where the SVG angle is the command.
Signs and units: h m up, theta rad nose-up, u_g m/s up, theta_SVG rad (0 = flush), loads are increments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from svgpipe.control.plant import MEASURED, CoupledPlant
from svgpipe.models.simulate import time_grid as uniform_grid
from svgpipe.physics.gust import OneMinusCosGust
from svgpipe.physics.reference import Reference

EASA_AMPLITUDE = 7.62
"""A_g in m/s (the paper's gust amplitude)"""


@dataclass(frozen=True)
class GustSpec:
    """A 1-cos gust (Eq. 4): reduced frequency k = pi b / H, sign +1 (up) / -1 (down), amplitude A_g (m/s), front
    at the leading edge at t0 (s); the simulation lasts until ``tail`` s after the gust has passed. Defaults: the
    EASA amplitude 7.62 m/s, the front at 0.5 s, a 1 s tail. Requires k > 0, sign +-1, amplitude > 0 (finite)."""

    k: float
    sign: int
    amplitude: float = EASA_AMPLITUDE
    t0: float = 0.5
    tail: float = 1.0

    def __post_init__(self) -> None:
        if not (self.k > 0 and math.isfinite(self.k)):
            raise ValueError(f"gust k must be > 0, got {self.k!r}")
        if self.sign not in (1, -1):
            raise ValueError(f"gust sign must be +1 or -1, got {self.sign!r}")
        if not (self.amplitude > 0 and math.isfinite(self.amplitude)):
            raise ValueError(f"gust amplitude must be > 0 (m/s), got {self.amplitude!r}")

    @property
    def label(self) -> str:
        return f"k{self.k:g}{'+' if self.sign > 0 else '-'}"

    def t_end(self, ref: Reference) -> float:
        """Time (s) at which the gust has passed the leading edge: t0 + 2 H / u_inf."""
        return self.exact(ref).t_end

    def exact(self, ref: Reference) -> OneMinusCosGust:
        """The gust as the analytic signal the plant integrates exactly (:mod:`svgpipe.physics.rom_gust`)."""
        return OneMinusCosGust.from_k(self.k, self.sign, self.amplitude, self.t0, ref)

    def signal(self, t: NDArray, ref: Reference) -> tuple[NDArray, NDArray]:
        """(u_g, u_g') in m/s, m/s^2 at the leading edge on t (s)."""
        return self.exact(ref).velocity(t)


@dataclass(frozen=True)
class ClosedLoopResult:
    """Time histories on t (s): the measured signals, the SVG angle (rad) and the gust (m/s), plus the
    controller's counters (:class:`~svgpipe.control.mpc.SolveStats`)."""

    t: NDArray
    signals: dict[str, NDArray]
    theta_svg: NDArray
    u_g: NDArray
    stats: Any


def time_grid(gust: Any, ref: Reference, dt: float) -> NDArray:
    """0, dt, ... up to ``gust.tail`` s after the gust has passed (the grid rule of ``svgpipe simulate``)."""
    return uniform_grid(gust.t_end(ref) + gust.tail, dt)


def simulate_closed_loop(controller: Any, plant: CoupledPlant, gust: Any,
                         noise: tuple[dict[str, float], int] | None = None) -> ClosedLoopResult:
    """Run ``controller`` on ``plant`` (both reset first) through ``gust`` (a :class:`GustSpec` or a
    :class:`~svgpipe.control.disturbance.TurbulenceSpec`); deterministic.

    A controller with ``uses_measurements = False`` (the baselines: their commands depend on the gust only) is
    run first and the plant then simulated in one batch (:meth:`CoupledPlant.simulate_schedule`, equal to
    stepping to round-off). ``noise`` = ({signal: std}, seed): white measurement noise added to what the controller
    is given (of :data:`~svgpipe.control.plant.MEASURED`, in their units); the result holds the true signals.
    """
    dt = controller.dt
    if abs(plant.dt - dt) > 1e-12 * dt:
        raise ValueError(f"controller period {dt} s and plant step {plant.dt} s differ")
    ref = plant.rom.plant.ref
    t = time_grid(gust, ref, dt)
    n_t, n_p = len(t), controller.preview_steps
    u_g, u_g_dot = gust.signal(np.arange(n_t + n_p) * dt, ref)
    controller.reset()
    if not getattr(controller, "uses_measurements", True):  # an open-loop schedule: one batch simulation
        theta = np.zeros(n_t)
        for n in range(n_t - 1):
            theta[n + 1] = controller.step(None, u_g[n:n + n_p])
        out = plant.simulate_schedule(theta, u_g[:n_t], u_g_dot[:n_t], gust.exact(ref))
        return ClosedLoopResult(t, out, theta, u_g[:n_t], controller.stats)
    noisy = None if noise is None else (np.random.default_rng(noise[1]), noise[0])
    plant.reset(u_g[0], u_g_dot[0], gust=gust.exact(ref), n_steps=n_t - 1)
    out = {k: np.empty(n_t) for k in MEASURED}
    theta = np.empty(n_t)
    for n in range(n_t):
        y = plant.measure()
        for k in MEASURED:
            out[k][n] = y[k]
        theta[n] = plant.theta_svg
        if n + 1 == n_t:
            break
        if noisy is not None:
            y = {k: v + noisy[1].get(k, 0.0) * noisy[0].standard_normal() for k, v in y.items()}
        cmd = controller.step(y, u_g[n:n + n_p])
        plant.step(cmd, u_g[n + 1], u_g_dot[n + 1])
    return ClosedLoopResult(t, out, theta, u_g[:n_t], controller.stats)
