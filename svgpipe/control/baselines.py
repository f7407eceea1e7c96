"""The baseline controllers, with the same interface as the MPC (``dt``, ``preview_steps``, ``reset``, ``step``).

- :class:`OpenLoopController`: the SVG stays flush (theta_SVG = 0);
- :class:`OnOffController`: the paper's ref. [7]: deploy to theta_max at the rate limit while the gust
  ``preview_distance`` upstream (0: at the leading edge) exceeds the threshold, retract at the rate limit
  when it falls below;
- :class:`ScheduleController`: replays a precomputed command sequence (the offline optimum,
  :mod:`svgpipe.control.optimal`), one command per period.

Angles in rad, gust u_g in m/s positive up, distances in m.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from svgpipe.control.mpc import SolveStats, preview_steps, project_command
from svgpipe.models.controller_file import ControllerSettings


class _Baseline:
    kind = "baseline"
    uses_measurements = False
    """the commands depend on the gust preview only (the closed loop may simulate the plant in one batch)"""

    def __init__(self, settings: ControllerSettings, u_inf: float, distance: float = 0.0) -> None:
        self.settings = settings
        self.dt = float(settings.dt)
        self.preview_steps = preview_steps(distance, u_inf, self.dt)
        self.theta_max = settings.limits.theta_max
        self.rate_step = settings.limits.rate_max * self.dt
        self.reset()

    def reset(self) -> None:
        self.theta = 0.0
        self.stats = SolveStats()

    def target(self, y: Mapping[str, float] | None, preview: NDArray) -> float:
        raise NotImplementedError

    def step(self, y: Mapping[str, float] | None, preview: Sequence[float] | NDArray) -> float:
        """The next SVG angle command (rad), rate-limited towards :meth:`target`."""
        started = time.perf_counter()
        preview = np.asarray(preview, dtype=float)
        self.theta = project_command(self.target(y, preview), self.theta, self.theta_max, self.rate_step)
        self.stats.step_times.append(time.perf_counter() - started)
        return self.theta


class OpenLoopController(_Baseline):
    """SVG flush all the time."""

    kind = "open-loop"

    def target(self, y: Mapping[str, float] | None, preview: NDArray) -> float:
        return 0.0


class OnOffController(_Baseline):
    """Deploy while u_g at ``settings.on_off.preview_distance`` upstream exceeds ``settings.on_off.threshold``."""

    kind = "on-off"

    def __init__(self, settings: ControllerSettings, u_inf: float) -> None:
        super().__init__(settings, u_inf, settings.on_off.preview_distance)
        self.threshold = settings.on_off.threshold

    def target(self, y: Mapping[str, float] | None, preview: NDArray) -> float:
        ahead = preview[min(self.preview_steps, len(preview)) - 1]
        return self.theta_max if ahead > self.threshold else 0.0


class ScheduleController(_Baseline):
    """Replays ``commands`` (rad, one per period; the last is held), within the limits."""

    kind = "optimal"

    def __init__(self, settings: ControllerSettings, u_inf: float, commands: NDArray) -> None:
        self.commands = np.asarray(commands, dtype=float)
        super().__init__(settings, u_inf)

    def reset(self) -> None:
        super().reset()
        self._n = 0

    def target(self, y: Mapping[str, float] | None, preview: NDArray) -> float:
        value = self.commands[min(self._n, len(self.commands) - 1)]
        self._n += 1
        return float(value)
