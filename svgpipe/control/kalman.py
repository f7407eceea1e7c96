"""The Kalman-filter option of the MPC's state estimation (``estimator: kalman``).

State: the wing-gust ROM state x (:mod:`svgpipe.physics.rom_equations` order); the SVG loads come from the
controller's own SVG model (driven by its commands) and are a known input, as is the measured gust at the
leading edge. Prediction over one period: the exact FOH step of the linear ROM. Update: the measurement
[h, theta, h', theta', dC_L, dC_M] (the loads minus the SVG model's loads) with the constant steady-state Kalman
gain of this LTI model, so noisy CFD loads and motion are filtered instead of taken as they are (which the
default :class:`~svgpipe.control.estimation.FilterEstimator` does). Noise levels: :class:`KalmanNoise`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from svgpipe.control.plant import rom_inputs
from svgpipe.control.svg import SvgStepper
from svgpipe.models.gust_file import GustModelFile
from svgpipe.physics.discretize import foh
from svgpipe.physics.rom_equations import linearized_rom


@dataclass(frozen=True)
class KalmanNoise:
    """Standard deviations (SI): measurement noise of h (m), theta (rad), h' (m/s), theta' (rad/s) and the loads;
    process noise per period of the load states (dC_L, dC_M, the model error) and of the other states."""

    h: float = 1e-4
    theta: float = 1e-5
    h_dot: float = 1e-3
    theta_dot: float = 1e-3
    loads: float = 5e-4
    process_loads: float = 1e-3
    process_other: float = 1e-6


class KalmanEstimator:
    """Constant-gain Kalman filter on the ROM state (module docstring); ``update`` once per period."""

    def __init__(self, gust: GustModelFile, dt: float, noise: KalmanNoise | None = None) -> None:
        from scipy.linalg import solve_discrete_are

        nz = noise or KalmanNoise()
        m = gust.model
        A, B = linearized_rom(m.terms, m.coefficients, structure=gust.structure, ref=gust.reference,
                              wagner=gust.wagner, kuessner=gust.kuessner, mode=gust.mode)  # type: ignore[arg-type]
        n = A.shape[-1]
        self.Phi, self.G0, self.G1 = foh(A[0], B[0], dt)
        b = gust.reference.b
        H = np.zeros((6, n))
        H[0, 0], H[1, 1], H[2, 2], H[3, 3], H[4, 4], H[5, 5] = b, 1.0, b, 1.0, 1.0, 1.0
        q = np.full(n, nz.process_other**2)
        q[4:6] = nz.process_loads**2
        R = np.diag([nz.h**2, nz.theta**2, nz.h_dot**2, nz.theta_dot**2, nz.loads**2, nz.loads**2])
        P = solve_discrete_are(self.Phi.T, H.T, np.diag(q), R)
        self.K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        self.H, self.n, self.u_inf = H, n, gust.reference.u_inf
        self.free = gust.mode == "free"
        self.reset()

    def reset(self) -> None:
        self.x = np.zeros(self.n)
        self._u = rom_inputs(self.u_inf, 0.0, 0.0, np.zeros(2))

    def update(self, y: Mapping[str, float], u_g: float, svg: SvgStepper, u_g_dot: float = 0.0) -> NDArray:
        """The ROM state now from the measurement y, the gust u_g (m/s) and u_g' (m/s^2) at the leading edge now
        and the controller's SVG model (at the same time level)."""
        loads = svg.loads()
        u = rom_inputs(self.u_inf, u_g, u_g_dot, loads)
        x = self.Phi @ self.x + self.G0 @ self._u + self.G1 @ u
        motion = [y["h"], y["theta"], y["h_dot"], y["theta_dot"]] if self.free else [0.0] * 4
        meas = np.array([*motion, y["dCL"] - loads[0], y["dCM"] - loads[1]])
        self.x = x + self.K @ (meas - self.H @ x)
        self._u = u
        return self.x.copy()
