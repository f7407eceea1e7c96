"""State estimation for the MPC: the wing-gust ROM state now, from what a CFD solver (or a wing) measures.

:class:`FilterEstimator` (default): the structural states are measured (h, theta, h', theta'); the Wagner lag
states are the model's own exact filters driven by the measured theta, h'/b, theta' and the Kuessner states by
the measured gust at the leading edge (inputs linear between samples, as in the ROM); the gust model's load
states are the measured loads minus the SVG loads of the controller's own SVG model.
:class:`KalmanEstimator` (option): a constant-gain Kalman filter on the same linear model (SVG LPV frozen at
p = 0 for the gain) that also corrects the SVG model's states from the measured loads.

Units and signs: :mod:`svgpipe.control.plant` (h m up, theta rad nose-up, loads are increments).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from svgpipe.control.svg import SvgStepper
from svgpipe.models.gust_file import GustModelFile


class FilterEstimator:
    """Aero lag states from the model's own filters (module docstring); ``update`` once per period."""

    def __init__(self, gust: GustModelFile, dt: float) -> None:
        ref = gust.reference
        self.b, self.u_inf = ref.b, ref.u_inf
        self.free = gust.mode == "free"
        self.nW = gust.wagner.n_states
        cw = gust.wagner.foh_step(ref.time_scale, dt)
        ck = gust.kuessner.foh_step(ref.time_scale, dt)
        # filters of [theta, h'/b, theta'] (Wagner) and u_g/u_inf (Kuessner), in the ROM's state order
        self._e = np.concatenate([cw[0]] * 3 + [ck[0]])
        self._c0 = np.concatenate([cw[1]] * 3 + [ck[1]])
        self._c1 = np.concatenate([cw[2]] * 3 + [ck[2]])
        self._rep = np.repeat(np.arange(4), [self.nW] * 3 + [gust.kuessner.n_states])
        self.n_x = 6 + 3 * self.nW + gust.kuessner.n_states
        self.reset()

    def reset(self) -> None:
        self.w = np.zeros(len(self._e))
        self._last = np.zeros(4)

    def update(self, y: Mapping[str, float], u_g: float, svg: SvgStepper, u_g_dot: float = 0.0) -> NDArray:
        """The ROM state (n_x,) now from the measurement y, the gust u_g (m/s) at the leading edge now and the
        controller's SVG model (at the same time level); u_g_dot (m/s^2) is not needed by the filters."""
        motion = np.array([y["h"], y["theta"], y["h_dot"], y["theta_dot"]]) if self.free else np.zeros(4)
        cur = np.array([motion[1], motion[2] / self.b, motion[3], u_g / self.u_inf])
        self.w = self._e * self.w + self._c0 * self._last[self._rep] + self._c1 * cur[self._rep]
        self._last = cur
        x = np.empty(self.n_x)
        x[0], x[1], x[2], x[3] = motion[0] / self.b, motion[1], motion[2] / self.b, motion[3]
        x[4:6] = np.array([y["dCL"], y["dCM"]]) - svg.loads()
        x[6:] = self.w
        return x
