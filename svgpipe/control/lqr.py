"""The LQR / H2-optimal state-feedback baseline (no preview): python-control's ``dlqr`` on the linearised design
model, the command rate-limited and saturated as the MPC's.

Design model (discrete, the controller period dt), state s_k = [x_k, u_g,k / u_inf, w_k, x_svg,k, theta_k]:

- the coupled ROM's linear part with its exact first-order-hold step (:class:`~svgpipe.control.plant.RomStepper`'s
  matrices; the nonlinear remainder -- sin/cos and gravity terms, nonlinear library terms -- vanishes to first
  order at rest);
- the gust as a first-order Markov process u_g,(k+1) = exp(-dt / tau_g) u_g,k + noise (tau_g = L / u_inf of the
  turbulence it is designed for: the H2-optimal full-information controller for that gust; u_g' = 0);
- the SVG: the exact Kuessner filter of theta_SVG and the LPV model frozen at the scheduling value of
  ``theta_lin`` (default theta_max / 3), whose loads are taken as the secant y = (C(p*) x + D(p*) p): the LPV
  loads grow faster than linearly in p, and a linearisation at p = 0 would see almost no SVG effect;
- the decision v_k = theta_(k+1) (the angle is linear between the levels, as the plant's).

Cost: the MPC's weights (:class:`~svgpipe.models.controller_file.Weights`) per step times dt, the rate term as
w_svg_rate ((v - theta_k) / dt)^2, i.e. per step
dt [z_k' W z_k + w_svg (theta_k^2 + v_k^2) + w_svg_rate ((v_k - theta_k) / dt)^2], W = diag(w_dCL, w_dCM, w_h,
w_theta); the SVG angle is weighted at both ends of the step. At run time the ROM state comes from the MPC's
:class:`~svgpipe.control.estimation.FilterEstimator` (measured motion and loads, the controller's own SVG model)
and the gust from the measurement at the leading edge (the first preview sample); the command is -K s projected onto
[0, theta_max] and the rate limit. Angles in rad, u_g in m/s.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from svgpipe.control.estimation import FilterEstimator
from svgpipe.control.mpc import SolveStats, project_command
from svgpipe.control.plant import RomStepper
from svgpipe.control.svg import DirectSteps, SvgStepper, SvgSubsystem, angle_function, step_maps
from svgpipe.control.threads import SingleThreaded
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.models.gust_file import GustModelFile
from svgpipe.physics.svg_coupling import PAPER_SIGNAL

LEAK = 1e-4
"""per-step damping of a design model whose Riccati equation is ill-posed (:func:`design_gain`)"""
MARGINAL = 1e-9
"""a design-model eigenvalue within this of the unit circle counts as on it (:func:`design_gain`)"""
GUST_TIME_SCALE = 2.0
"""2 s: tau_g = L / u_inf of the gust the LQR is designed for by default (about 150 m at 70 m/s)"""


def linear_design_model(gust: GustModelFile, svg: SvgSubsystem, dt: float, theta_lin: float,
                        tau_g: float) -> tuple[NDArray, NDArray, NDArray, dict[str, slice]]:
    """(A, B, Cz, blocks) of the discrete design model (module docstring): s_(k+1) = A s_k + B v_k and
    z_k = Cz s_k = [dCL, dCM, h (m), theta (rad)]; ``blocks`` names the parts of s."""
    rom = RomStepper(gust, dt)
    nx, nu = rom.n_x, rom._W.shape[0] - rom.n_x
    nu //= 2
    Wx, W0, W1 = rom._W[:nx].T, rom._W[nx:nx + nu].T, rom._W[nx + nu:].T
    e, c0, c1 = svg.filter_step(dt)
    nw, nxs = svg.n_w, svg.n_x
    m = svg.multi
    # the LPV model frozen where the SVG rests at theta_lin (the Kuessner filter passes a steady angle: z_K =
    # theta at rest; no rate, the wing at rest): an LTI design model for any scheduling signals
    p_lin = svg.schedule(np.array(theta_lin), np.array(theta_lin), np.array(0.0), np.array(0.0),
                         np.array(0.0))[:-1]
    Phi, G0, G1 = DirectSteps(m, dt)(p_lin[None])[0]
    Bs = m.B0[:, 0] + m.Bp[:, :, 0].T @ p_lin
    Cl = m.C0 + np.einsum("i,iab->ab", p_lin, m.Cp)
    Dl = m.D0[:, 0] + m.Dp[:, :, 0].T @ p_lin
    if svg.input == PAPER_SIGNAL:
        def u_svg(w: NDArray, theta: float) -> float:
            return float(np.sum(w) + svg.kuessner.phi0 * theta)
    else:  # an input of the angle alone, linearised at theta_lin (through the origin: the design is linear)
        slope = float(angle_function(svg.input, np.array(theta_lin))[1])

        def u_svg(w: NDArray, theta: float) -> float:
            return slope * theta
    a_g = math.exp(-dt / tau_g)
    b = gust.reference.b
    blocks = {"x": slice(0, nx), "g": slice(nx, nx + 1), "w": slice(nx + 1, nx + 1 + nw),
              "xs": slice(nx + 1 + nw, nx + 1 + nw + nxs), "theta": slice(nx + 1 + nw + nxs, nx + 2 + nw + nxs)}
    n = nx + 2 + nw + nxs

    def parts(s: NDArray) -> tuple[NDArray, float, NDArray, NDArray, float]:
        return (s[blocks["x"]], float(s[blocks["g"]][0]), s[blocks["w"]], s[blocks["xs"]],
                float(s[blocks["theta"]][0]))

    def inputs(g: float, w: NDArray, xs: NDArray, theta: float) -> NDArray:
        u = np.zeros(nu)
        u[0] = g
        u[2:4] = Cl @ xs + Dl * u_svg(w, theta)
        return u

    def step(s: NDArray, v: float) -> NDArray:
        x, g, w, xs, theta = parts(s)
        w1 = e * w + c0 * theta + c1 * v
        p0, p1 = u_svg(w, theta), u_svg(w1, v)
        xs1 = Phi @ xs + G0 @ (Bs * p0) + G1 @ (Bs * p1)
        g1 = a_g * g
        x1 = Wx @ x + W0 @ inputs(g, w, xs, theta) + W1 @ inputs(g1, w1, xs1, v)
        return np.concatenate([x1, [g1], w1, xs1, [v]])

    def outputs(s: NDArray) -> NDArray:
        x, g, w, xs, theta = parts(s)
        u = inputs(g, w, xs, theta)
        return np.array([x[4] + u[2], x[5] + u[3], x[0] * b, x[1]])

    eye = np.eye(n)
    A = np.column_stack([step(eye[i], 0.0) for i in range(n)])
    B = step(np.zeros(n), 1.0)[:, None]
    Cz = np.column_stack([outputs(eye[i]) for i in range(n)])
    return A, B, Cz, blocks


def design_gain(A: NDArray, B: NDArray, Q: NDArray, R: NDArray, N: NDArray) -> NDArray:
    """The state-feedback gain K (v = -K s) of python-control's ``dlqr`` for the stage cost s'Qs + v'Rv + 2 s'Nv.

    A design model with a mode on the unit circle (|eig| >= 1 - MARGINAL: a gust model whose load equations
    integrate their inputs has eigenvalue 1, weakly controllable) makes the Riccati equation ill-posed: whether
    the solver then fails or returns a gain depended on round-off (1e-18 in Q flipped it, the two gains 16 % apart).
    Such a model -- or one whose Riccati solution fails -- is designed with every mode LEAK per step more damped
    (0.1/s at dt = 1 ms), well-posed and a gain that differs little."""
    import control

    if np.max(np.abs(np.linalg.eigvals(A))) < 1.0 - MARGINAL:
        try:
            K, _, _ = control.dlqr(A, B, Q, R, N)
            return np.asarray(K)[0]
        except (ValueError, np.linalg.LinAlgError):
            pass
    K, _, _ = control.dlqr(A * (1 - LEAK), B, Q, R, N)
    return np.asarray(K)[0]


class LqrController:
    """LQR state feedback without preview (module docstring); ``step(y, preview) -> theta_svg`` [rad]."""

    kind = "lqr"

    def __init__(self, gust: GustModelFile, svg: SvgSubsystem, settings: ControllerSettings, *,
                 theta_lin: float | None = None, tau_g: float = GUST_TIME_SCALE) -> None:
        s = settings
        self.settings, self.dt = s, float(s.dt)
        self.u_inf = gust.reference.u_inf
        self.preview_steps = 1
        self.theta_max, self.rate_step = s.limits.theta_max, s.limits.rate_max * self.dt
        theta_lin = self.theta_max / 3 if theta_lin is None else theta_lin
        A, B, Cz, self.blocks = linear_design_model(gust, svg, self.dt, theta_lin, tau_g)
        w, dt = s.weights, self.dt
        Q = dt * Cz.T @ np.diag([w.dCL, w.dCM, w.h, w.theta]) @ Cz
        it = self.blocks["theta"].start
        rate = dt * w.svg_rate / dt**2
        Q[it, it] += dt * w.svg + rate
        R = np.array([[rate + dt * w.svg]])
        N = np.zeros((A.shape[0], 1))
        N[it, 0] = -rate
        self.K = design_gain(A, B, Q, R, N)
        self.svg_model = SvgStepper(svg, self.dt, step_maps(svg, self.dt, self.theta_max, s.limits.rate_max))
        self.estimator = FilterEstimator(gust, self.dt)
        self._threads = SingleThreaded()
        self.reset()

    def reset(self) -> None:
        self.svg_model.reset()
        self._pending: float | None = None  # the last command: the SVG model reaches it with the next measurement
        self.estimator.reset()
        self.stats = SolveStats()

    def step(self, y: Mapping[str, float], preview: Sequence[float] | NDArray) -> float:
        """The next SVG angle (rad) from the measurement and the gust at the leading edge (``preview[0]``, m/s)."""
        started, cpu = time.perf_counter(), time.thread_time()
        with self._threads:
            u_g = float(np.asarray(preview, dtype=float).ravel()[0])
            sv = self.svg_model
            if self._pending is not None:  # with the motion measured there (a model scheduled on h or theta)
                sv.step(self._pending, (float(y["h"]), float(y["theta"])))
            x = self.estimator.update(y, u_g, sv)
            s = np.concatenate([x, [u_g / self.u_inf], sv.w, sv.x, [sv.theta]])
            cmd = project_command(float(-self.K @ s), sv.theta, self.theta_max, self.rate_step)
            self._pending = cmd
        self.stats.iterations.append(0)
        self.stats.step_times.append(time.perf_counter() - started)
        self.stats.cpu_times.append(time.thread_time() - cpu)
        return cmd
