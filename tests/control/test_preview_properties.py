"""The gust preview, metamorphically (issue 33): the closed loop hands the controller the leading-edge gust at
t_n, t_n + dt, ..., t_n + (N - 1) dt at level n (both loops: the measured one and the open-loop batch), and
shifting that preview by one step (a sample earlier or later) changes the MPC's closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from svgpipe.control.closed_loop import GustSpec, simulate_closed_loop, time_grid
from svgpipe.control.mpc import MpcController, SolveStats
from svgpipe.control.plant import CoupledPlant
from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
GM, REF = TRUTH.gust_model, TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
S = ControllerSettings()
GUST = GustSpec(1.0, 1, t0=0.05, tail=0.3)


class Recorder:
    """A controller that records what it is given and commands a slow ramp."""

    def __init__(self, uses_measurements: bool, n_preview: int = 25) -> None:
        self.dt, self.preview_steps, self.uses_measurements = S.dt, n_preview, uses_measurements
        self.stats = SolveStats()

    def reset(self) -> None:
        self.previews: list[np.ndarray] = []
        self.measured: list[dict] = []

    def step(self, y, preview):
        self.previews.append(np.array(preview, dtype=float))
        self.measured.append(y)
        return 1e-4 * len(self.previews)


@pytest.mark.parametrize("uses_measurements", [True, False])
def test_the_preview_at_level_n_is_the_gust_from_t_n_on(uses_measurements):
    ctrl = Recorder(uses_measurements)
    res = simulate_closed_loop(ctrl, CoupledPlant(GM, SVG, S.dt), GUST)
    t = time_grid(GUST, REF, S.dt)
    assert len(ctrl.previews) == len(t) - 1
    for n in (0, 1, 37, 60, 61, 200, len(t) - 2):
        want, _ = GUST.signal(t[n] + np.arange(ctrl.preview_steps) * S.dt, REF)
        np.testing.assert_allclose(ctrl.previews[n], want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(res.u_g, GUST.signal(t, REF)[0], rtol=1e-12, atol=1e-12)
    # the command of level n is the angle at level n + 1
    np.testing.assert_allclose(res.theta_svg[1:], 1e-4 * np.arange(1, len(t)), rtol=1e-12)
    if uses_measurements:  # the controller sees the measurement of its own level
        for n in (0, 80, 300):
            assert ctrl.measured[n]["dCL"] == res.signals["dCL"][n]


class Shifted:
    """An MPC handed the preview one step early (+1: the gust of t_n+1 on) or late (-1: of t_n-1 on)."""

    def __init__(self, shift: int) -> None:
        self.inner, self.shift = MpcController(GM, SVG, S), shift
        self.dt, self.preview_steps, self.uses_measurements = S.dt, self.inner.preview_steps + 1, True

    @property
    def stats(self):
        return self.inner.stats

    def reset(self) -> None:
        self.inner.reset()
        self.previous = None

    def step(self, y, preview):
        p, n = np.asarray(preview, dtype=float), self.inner.preview_steps
        if self.shift > 0:
            q = p[1:n + 1]
        elif self.shift < 0:
            q = np.concatenate([[p[0] if self.previous is None else self.previous], p[:n - 1]])
        else:
            q = p[:n]
        self.previous = p[0]
        return self.inner.step(y, q)


def test_shifting_the_preview_by_one_step_changes_the_closed_loop():
    runs = {s: simulate_closed_loop(Shifted(s), CoupledPlant(GM, SVG, S.dt), GUST) for s in (0, 1, -1)}
    base = runs[0].signals["dCL"]
    peak = np.abs(base).max()
    direct = simulate_closed_loop(MpcController(GM, SVG, S), CoupledPlant(GM, SVG, S.dt), GUST)
    np.testing.assert_allclose(direct.signals["dCL"], base, rtol=0, atol=1e-12 * peak)  # the wrapper is neutral
    for s in (1, -1):
        assert np.abs(runs[s].signals["dCL"] - base).max() > 1e-4 * peak, s
        assert np.abs(runs[s].theta_svg - runs[0].theta_svg).max() > 1e-5
