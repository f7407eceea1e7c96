"""Model-predictive control of the SVG angle with gust preview: one OSQP QP per controller period (LTV-MPC).

At each period the controller

1. estimates the wing-gust ROM state (:mod:`svgpipe.control.estimation`) and keeps its own SVG model's state;
2. puts the previewed gust on the prediction grid tau_j = t + j h (h = ``prediction_step``; past the preview
   the last previewed value is held);
3. linearises the SVG LPV model along the previous period's plan shifted by one period
   (:class:`~svgpipe.control.prediction.SvgPrediction`) and condenses the prediction to z = c + S v in the
   decision v = (theta_1 .. theta_N), the SVG angle at the grid points (linear in between);
4. updates the QP built once at construction -- P, q and the bounds of the first knot, in place with OSQP's
   ``update`` -- warm-starts it with the shifted plan and solves it (``sqp_iterations`` > 1: re-linearise
   along the new plan and solve again, i.e. SQP);
5. returns theta(t + dt) of the plan, projected onto the limits (so the command always satisfies them).

Cost (continuous time, grid sums times h): weights of :class:`~svgpipe.models.controller_file.Weights`;
constraints 0 <= theta_j <= theta_max, |theta_j - theta_(j-1)| <= rate_max h.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from svgpipe.control.estimation import FilterEstimator
from svgpipe.control.prediction import SvgPrediction, WingPrediction
from svgpipe.control.qp import CondensedQp
from svgpipe.control.svg import SvgStepper, SvgSubsystem, step_maps
from svgpipe.control.threads import SingleThreaded
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.models.gust_file import GustModelFile

DIRECT_CALLS: tuple[str, ...] = ("update_data_vec", "update_data_mat", "warm_start", "solve", "info", "solution")
"""what :meth:`MpcController._solve_qp` calls on OSQP's solver object (osqp >= 1.0)"""


@dataclass
class SolveStats:
    """Per-step counters of a controller: QP iterations, failures, wall time of step() in s."""

    iterations: list[int] = field(default_factory=list)
    failures: int = 0
    step_times: list[float] = field(default_factory=list)
    cpu_times: list[float] = field(default_factory=list)
    """CPU time of this thread per step (s): less sensitive than the wall time to other processes on the machine"""
    raw_violation: float = 0.0
    """largest amount (rad) by which a QP solution broke a limit before the projection"""


def preview_steps(distance: float, u_inf: float, dt: float) -> int:
    """Gust samples a controller wants: at t, t + dt, ..., covering ``distance`` m upstream (u_inf m/s)."""
    return 1 + int(round(distance / (u_inf * dt)))


def project_command(theta: float, previous: float, theta_max: float, rate_step: float) -> float:
    """theta (rad) clipped to [0, theta_max] and to within rate_step of the previous command."""
    lo = max(0.0, previous - rate_step)
    hi = min(theta_max, previous + rate_step)
    return float(min(max(theta, lo), hi))


class MpcController:
    """The MPC (module docstring). ``step(y, preview) -> theta_svg`` [rad]; see :mod:`svgpipe.control`."""

    kind = "mpc"

    def __init__(self, gust: GustModelFile, svg: SvgSubsystem, settings: ControllerSettings) -> None:
        s = settings
        self.settings = s
        self.dt = float(s.dt)
        self.M = int(round(s.prediction_step / s.dt))
        self.h = self.M * self.dt
        self.B = max(1, int(s.knot_steps))
        self.N = N = self.B * max(1, int(math.ceil(s.horizon / (self.B * self.h) - 1e-9)))
        self.u_inf = gust.reference.u_inf
        self.preview_steps = preview_steps(s.preview_distance, self.u_inf, self.dt)
        self._grid_idx = np.arange(self.N + 1) * self.M
        self._grid = np.arange(self.N + 1) * self.h
        self._grid_next = self._grid + self.dt
        self._plans: dict[int, tuple[NDArray, NDArray, NDArray, NDArray]] = {}
        self.wing = WingPrediction(gust, self.h, N)
        theta_max = s.limits.theta_max
        rate_max = s.limits.rate_max
        self.svg_pred = SvgPrediction(svg, self.h, N, theta_max, rate_max=rate_max, wing=self.wing)
        self.svg_model = SvgStepper(svg, self.dt, step_maps(svg, self.dt, theta_max, rate_max))
        self.estimator = FilterEstimator(gust, self.dt) if s.estimator == "filters" else None
        if self.estimator is None:
            from svgpipe.control.kalman import KalmanEstimator

            self.estimator = KalmanEstimator(gust, self.dt)  # type: ignore[assignment]
        self._threads = SingleThreaded()
        self.reset()  # builds the QP

    def reset(self) -> None:
        """Back to the steady state: SVG flush, zero model states, no plan, counters cleared, and the QP built
        anew, so that a reset controller equals a new one bit for bit (OSQP's adapted step size rho and its duals
        would otherwise carry one record's history into the next: commands up to 1.5e-3 rad apart)."""
        self._setup_qp(self.settings)
        self.svg_model.reset()
        self._pending: float | None = None  # the last command: the SVG model reaches it with the next measurement
        self.estimator.reset()
        self.plan = np.zeros(self.N + 1)
        self._now: tuple | None = None  # (z0, w0, x0, rate, motion) of the last step, for predicted_outputs
        self._ug_last = 0.0
        self.stats = SolveStats()

    def _gust_grid(self, preview: NDArray) -> NDArray:
        """[u_g/u_inf, u_g'/u_inf] at the grid points (N + 1, 2) from the fine preview: u_g' by central
        differences (one-sided at the ends, the sample before now at the start); past the preview's end u_g is
        held and u_g' = 0."""
        n = len(preview)
        idx, lo, hi, span = self._grid_plan(n)
        before = preview[lo]
        if idx[0] == 0:
            before[0] = self._ug_last
        g = np.zeros((self.N + 1, 2))
        g[:, 0] = preview[-1]
        g[: len(idx), 0] = preview[idx]
        g[: len(idx), 1] = (preview[hi] - before) / span
        return g / self.u_inf

    def _grid_plan(self, n: int) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """(grid sample indices, their neighbours before and after, the differences' spans in s) for a preview of
        n samples (:meth:`_gust_grid`); the same n every period, so kept."""
        cached = self._plans.get(n)
        if cached is None:
            idx = self._grid_idx[self._grid_idx < n]
            lo = np.maximum(idx - 1, 0)
            hi = np.minimum(idx + 1, n - 1)
            span = (hi - idx + np.where(idx == 0, 1, idx - lo)) * self.dt
            cached = self._plans[n] = (idx, lo, hi, span)
        return cached

    def _setup_qp(self, s: ControllerSettings) -> None:
        """Build the QP once (:class:`~svgpipe.control.qp.CondensedQp`): OSQP with a dense upper-triangular
        P pattern and the fixed constraint matrix; ``step`` only updates values."""
        import osqp
        import scipy.sparse as sp

        self.cqp = cqp = CondensedQp(self.N, self.B, self.h, s.weights, s.limits)
        self.theta_max, self.rate_step = s.limits.theta_max, s.limits.rate_max * self.dt
        self._basis = np.concatenate([cqp.E, np.zeros((self.N, 1))], axis=1)  # last column: the nominal's offset
        A, self._l, self._u = cqp.constraints()
        rows, cols = np.triu_indices(cqp.K)
        order = np.lexsort((rows, cols))  # CSC order of the upper triangle: by column, then row
        self._triu = (rows[order], cols[order])
        P0 = sp.csc_matrix((np.ones(len(order)), self._triu), shape=(cqp.K, cqp.K))
        self.qp = osqp.OSQP()
        self.qp.setup(P0, np.zeros(cqp.K), A, self._l.copy(), self._u.copy(), verbose=False, polishing=False,
                      warm_starting=True, eps_abs=s.solver.eps_abs, eps_rel=s.solver.eps_rel,
                      max_iter=s.solver.max_iter, check_termination=10)
        self._solved = {osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE}
        # the bounds as OSQP.update passes them on (clipped to +-OSQP_INFTY; row 0's move within [0, theta_max])
        infty = float(self.qp.constant("OSQP_INFTY"))
        self._l, self._u = np.maximum(self._l, -infty), np.minimum(self._u, infty)
        solver = getattr(self.qp, "_solver", None)
        self._direct = solver if all(hasattr(solver, f) for f in DIRECT_CALLS) else None

    def _solve_qp(self, Px: NDArray, q: NDArray, x0: NDArray) -> tuple[NDArray | None, int, object]:
        """Update P's values, q and the bounds, warm-start at x0 and solve: (x, iterations, status).

        The same calls as ``OSQP.update``/``warm_start``/``solve`` make on the solver object, without their
        per-call bookkeeping (the bounds' clipping, the adjoint-derivative cache, the info namespace: about a
        third of the step's QP time); the public methods where the solver object lacks them."""
        solver, l, u = self._direct, self._l, self._u
        if solver is None:
            self.qp.update(Px=Px, q=q, l=l, u=u)
            self.qp.warm_start(x=x0)
            res = self.qp.solve(raise_error=False)
            return res.x, int(res.info.iter), res.info.status_val
        solver.update_data_vec(q=q, l=l, u=u)
        solver.update_data_mat(P_x=Px, P_i=None, A_x=None, A_i=None)
        solver.warm_start(x0, None)
        solver.solve()
        info = solver.info
        return solver.solution.x, int(info.iter), info.status_val

    def _qp(self, z0: NDArray, w0: NDArray, x0: NDArray, nominal: NDArray) -> tuple[NDArray, int, bool]:
        """Solve the QP linearised along ``nominal`` (grid angles, N + 1); returns (the new grid angles,
        iterations, solved)."""
        cqp = self.cqp
        theta0 = nominal[0]
        self._basis[:, -1] = cqp.e0 * theta0 - nominal[1:]  # theta - theta_bar on the grid at v = 0
        sv = self.svg_model
        y_bar, J = self.svg_pred.linearise(w0, x0, nominal, self._basis, rate0=sv.rate, motion0=sv.motion, free=z0)
        GJ = self.wing.Gy @ J
        S = GJ[:, :-1]
        c = z0 + self.wing.Gy @ y_bar.ravel() + GJ[:, -1]
        P, q = cqp.pq(S, c, theta0)
        self._l[0], self._u[0] = cqp.first_bounds(theta0)
        x, iters, status = self._solve_qp(P[self._triu], q, np.clip(nominal[self.B::self.B], 0.0, self.theta_max))
        ok = status in self._solved and x is not None and np.all(np.isfinite(x))
        if not ok:
            return nominal, iters, False
        return cqp.grid_angles(x, theta0), iters, True

    def predicted_outputs(self) -> NDArray:
        """The last step's prediction along its plan: z (N, 4) = [dC_L, dC_M, h (m), theta (rad)] at t_n + j h,
        j = 1..N (t_n the last step's time level), from that step's state estimate and gust preview, with the
        plan's SVG angles (:attr:`plan`, linear between the grid points) and the nonlinear SVG model. With
        model = plant and no noise it is what the plant does under the same angles (to the grid's
        discretisation, second order in h): the check that preview samples, states and commands are aligned."""
        if self._now is None:
            raise RuntimeError("predicted_outputs needs a step first")
        z0, w0, x0, rate0, motion0 = self._now
        y = self.svg_pred.coupled_loads(w0, x0, self.plan, z0, rate0=rate0, motion0=motion0)
        return (z0 + self.wing.Gy @ y.ravel()).reshape(self.N, 4)

    def step(self, y: Mapping[str, float], preview: Sequence[float] | NDArray) -> float:
        """One period: measurement y (dict h [m, up], theta [rad, nose-up], h_dot, theta_dot, dCL, dCM) and the
        gust preview (u_g [m/s] at the leading edge at t, t + dt, ..., ``preview_steps`` samples) -> the SVG
        angle command [rad] for the next time level. The BLAS/OpenMP pools run one thread inside
        (:class:`~svgpipe.control.threads.SingleThreaded`); the caller's thread counts are unchanged after."""
        started, cpu = time.perf_counter(), time.thread_time()
        with self._threads:
            cmd = self._step(y, preview)
        self.stats.step_times.append(time.perf_counter() - started)
        self.stats.cpu_times.append(time.thread_time() - cpu)
        return cmd

    def _step(self, y: Mapping[str, float], preview: Sequence[float] | NDArray) -> float:
        """The body of :meth:`step` (single-threaded BLAS)."""
        preview = np.asarray(preview, dtype=float)
        if preview.ndim != 1 or len(preview) < 1:
            raise ValueError(f"preview must be a 1-D array of at least 1 gust sample, got shape {preview.shape}")
        if self._pending is not None:  # the SVG model reaches the last command with the motion measured there
            self.svg_model.step(self._pending, (float(y["h"]), float(y["theta"])))
        g = self._gust_grid(preview[: self.preview_steps])
        self._ug_last = float(preview[0])
        x0 = self.estimator.update(y, float(preview[0]), self.svg_model, float(g[0, 1]) * self.u_inf)
        z0 = self.wing.free(x0, g)
        theta0 = self.svg_model.theta
        nominal = np.interp(self._grid_next, self._grid, self.plan)  # the previous plan, one period on
        nominal[0] = theta0
        w0, xs0 = self.svg_model.w, self.svg_model.x
        self._now = (z0, w0.copy(), xs0.copy(), self.svg_model.rate, self.svg_model.motion)
        iters, ok = 0, True
        for _ in range(self.settings.sqp_iterations):
            nominal, it, ok_i = self._qp(z0, w0, xs0, nominal)
            iters += it
            ok &= ok_i
        self.plan = nominal
        raw = theta0 + (nominal[1] - theta0) / self.M
        cmd = project_command(raw, theta0, self.theta_max, self.rate_step)
        st = self.stats
        st.raw_violation = max(st.raw_violation, abs(raw - cmd))
        st.iterations.append(iters)
        st.failures += 0 if ok else 1
        self._pending = cmd
        return cmd
