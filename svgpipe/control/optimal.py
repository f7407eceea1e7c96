"""The offline optimum: the MPC's cost minimised ONCE over the whole gust, with the whole gust known.

"Full knowledge": the plant's own models (for a synthetic dataset the truth) and the gust from start to end.
The decision is the SVG angle at knots every ``knot_steps`` (at least 1) prediction steps over the whole run
from rest (theta_SVG = 0 at t = 0), linear in between, under the same limits; the grid has N steps, the
smallest multiple of ``knot_steps`` that covers the run. It is found by sequential quadratic programming:
linearise the nonlinear (LPV) SVG loads along the current angle history, solve the QP with OSQP (quiet,
tolerances 1e-9, at most 20,000 iterations, no polishing, warm-started at the current knots), and accept the
first of the steps 1, 1/2, 1/4, ... (down to 1e-3) towards its answer that lowers the nonlinear cost; stop when
the cost falls by at most ``rtol`` times itself, after ``max_iterations`` QPs, or when a QP fails or no step
lowers the cost. The wing is the exact linear part of the ROM (structure linearised at theta = 0; the sin/cos
terms of Eq. 1 change the loads by far less than the tolerances here).

The result is replayed on the closed-loop plant like any controller (:class:`~svgpipe.control.baselines
.ScheduleController`): the command for [t_n, t_(n+1)] is the optimal angle at t_(n+1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from svgpipe.control.closed_loop import GustSpec, time_grid
from svgpipe.control.prediction import SvgPrediction, WingPrediction
from svgpipe.control.qp import CondensedQp
from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.models.gust_file import GustModelFile


@dataclass(frozen=True)
class OptimumResult:
    """commands (rad, one per controller period), the knot angles, the cost after each SQP iteration and the
    OSQP iterations of each QP."""

    commands: NDArray
    grid_angles: NDArray
    costs: tuple[float, ...]
    qp_iterations: tuple[int, ...]

    @property
    def sqp_iterations(self) -> int:
        return len(self.qp_iterations)


class _Problem:
    """The whole-gust prediction from rest: z(theta) and its linearisation."""

    def __init__(self, gust_file: GustModelFile, svg: SvgSubsystem, s: ControllerSettings, gust: GustSpec) -> None:
        ref = gust_file.reference
        M = int(round(s.prediction_step / s.dt))
        self.h = h = M * s.dt
        self.t_fine = time_grid(gust, ref, s.dt)
        B = max(1, int(s.knot_steps))
        N = B * int(math.ceil(self.t_fine[-1] / (B * h) - 1e-9))
        self.wing = WingPrediction(gust_file, h, N, toeplitz=False)
        self.svg = SvgPrediction(svg, h, N, s.limits.theta_max, rate_max=s.limits.rate_max, wing=self.wing)
        self.cqp = CondensedQp(N, B, h, s.weights, s.limits)
        u, ud = gust.signal(np.arange(N + 1) * h, ref)
        g = np.column_stack([u, ud])[:, :, None] / ref.u_inf
        self.z_free = self.wing.response(g, None, True)[:, 0]
        self.zero = np.zeros(svg.n_w), np.zeros(svg.n_x)
        self.N = N

    def outputs(self, theta: NDArray) -> NDArray:
        y = self.svg.coupled_loads(*self.zero, theta, self.z_free)  # with the motion the loads cause, if needed
        return self.z_free + self.wing.response(None, y[:, :, None], False)[:, 0]

    def cost(self, theta: NDArray) -> float:
        return self.cqp.cost(self.outputs(theta), theta)

    def condensed(self, theta: NDArray) -> tuple[NDArray, NDArray]:
        """(S, c) of z = c + S v linearised along theta (grid angles)."""
        basis = np.concatenate([self.cqp.E, (-theta[1:])[:, None]], axis=1)
        y, J = self.svg.linearise(*self.zero, theta, basis, free=self.z_free)
        Jr = J.reshape(self.N + 1, 2, -1)
        Z = self.wing.response(None, np.concatenate([Jr, y[:, :, None]], axis=2), False)
        return Z[:, :-2], self.z_free + Z[:, -1] + Z[:, -2]


def offline_optimum(gust_file: GustModelFile, svg: SvgSubsystem, settings: ControllerSettings, gust: GustSpec, *,
                    max_iterations: int = 20, rtol: float = 1e-6) -> OptimumResult:
    """Minimise the MPC cost over the whole gust (module docstring; defaults: 20 QPs at most, rtol 1e-6);
    deterministic."""
    import osqp
    import scipy.sparse as sp

    pb = _Problem(gust_file, svg, settings, gust)
    cqp = pb.cqp
    A, l, u = cqp.constraints()
    rows, cols = np.triu_indices(cqp.K)
    theta = np.zeros(pb.N + 1)
    costs = [pb.cost(theta)]
    iters: list[int] = []
    v = np.zeros(cqp.K)
    for _ in range(max_iterations):
        S, c = pb.condensed(theta)
        P, q = cqp.pq(S, c, 0.0)
        solver = osqp.OSQP()
        solver.setup(sp.csc_matrix((P[rows, cols], (rows, cols)), shape=P.shape), q, A, l, u, verbose=False,
                     eps_abs=1e-9, eps_rel=1e-9, max_iter=20000, polishing=False)
        solver.warm_start(x=v)
        res = solver.solve(raise_error=False)
        iters.append(int(res.info.iter))
        if res.x is None or not np.all(np.isfinite(res.x)):
            break
        step, best = 1.0, None
        while step > 1e-3:
            trial_v = np.clip(v + step * (res.x - v), 0.0, cqp.theta_max)
            trial = cqp.grid_angles(trial_v, 0.0)
            cost = pb.cost(trial)
            if cost < costs[-1]:
                best = (trial_v, trial, cost)
                break
            step *= 0.5
        if best is None:
            break
        v, theta, cost = best
        done = costs[-1] - cost <= rtol * costs[-1]
        costs.append(cost)
        if done:
            break
    t_next = pb.t_fine[1:]
    commands = np.interp(t_next, np.arange(pb.N + 1) * pb.h, theta)
    return OptimumResult(commands, theta, tuple(costs), tuple(iters))
