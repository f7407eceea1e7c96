"""The MPC's prediction against the plant, step for step (issue 28): with model = plant and no noise, the outputs the
MPC predicts along its plan at level n are what the plant does from level n when flown through the same SVG
angles and the true gust. That holds only if the preview samples (u_g at t_n + j h), the state estimate (at t_n),
the SVG model (at the last command) and the command (the plan's angle at t_n + dt) are aligned; a preview one step
late or early breaks it by two orders of magnitude more than the grid's own discretisation."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

from svgpipe.control.closed_loop import GustSpec, simulate_closed_loop
from svgpipe.control.mpc import MpcController
from svgpipe.control.plant import CoupledPlant
from svgpipe.control.svg import SvgSubsystem
from svgpipe.models.controller_file import ControllerSettings
from svgpipe.synth.truth import SVG_SCHEDULING_FILTER, resolve_truth

TRUTH = resolve_truth("paper-eq14")
GM, REF = TRUTH.gust_model, TRUTH.reference
SVG = SvgSubsystem(TRUTH.lpv, SVG_SCHEDULING_FILTER, REF)
GUST = GustSpec(0.4, 1, t0=0.05, tail=0.02)  # up-gust front at the leading edge at 50 ms, 0.4 s long
LEVEL = 80  # the check's time level: 30 ms into the gust, the load rising


class Recording(MpcController):
    """The MPC handed the preview ``shift`` steps early (> 0) or late (< 0, the past gust held before the first
    level); at level :data:`LEVEL` it keeps its plan, its prediction along it and the angle it commands."""

    def __init__(self, settings: ControllerSettings, shift: int = 0) -> None:
        super().__init__(GM, SVG, settings)
        self.shift, self.n_mpc = shift, self.preview_steps
        self.preview_steps += max(shift, 0)

    def reset(self) -> None:
        super().reset()
        self.seen: list[float] = []

    def step(self, y, preview):
        p = np.asarray(preview, dtype=float)
        self.seen.append(float(p[0]))
        if self.shift >= 0:
            q = p[self.shift:self.shift + self.n_mpc]
        else:
            past = [self.seen[max(len(self.seen) - 1 - i, 0)] for i in range(-self.shift, 0, -1)]
            q = np.concatenate([past, p[:self.n_mpc + self.shift]])
        cmd = super().step(y, q)
        if len(self.seen) - 1 == LEVEL:
            self.kept = (self.plan.copy(), self.predicted_outputs(), cmd)
        return cmd


class Snapshot(CoupledPlant):
    """The plant, copied at level :data:`LEVEL` before it advances (what the replay starts from)."""

    def reset(self, *args, **kw) -> None:
        super().reset(*args, **kw)
        self.n = 0

    def step(self, *args) -> None:
        if self.n == LEVEL:
            self.copy = copy.deepcopy(self)
        self.n += 1
        super().step(*args)


def prediction_error(settings: ControllerSettings, shift: int) -> tuple[np.ndarray, float, float]:
    """max |predicted - replayed| / max |replayed| per output (dCL, dCM, h, theta) at the grid points; the command
    and the plan's angle at t_n + dt."""
    ctrl, plant = Recording(settings, shift), Snapshot(GM, SVG, settings.dt)
    simulate_closed_loop(ctrl, plant, GUST)
    plan, z, cmd = ctrl.kept
    M, dt = ctrl.M, ctrl.dt
    fine = np.arange(ctrl.N * M + 1) * dt
    theta = np.interp(fine, np.arange(ctrl.N + 1) * ctrl.h, plan)  # the plan's angles on the time levels
    u_g, u_g_dot = GUST.signal((LEVEL + np.arange(len(fine))) * dt, REF)  # the TRUE gust, whatever the MPC saw
    replay, out = plant.copy, []
    for i in range(1, len(fine)):
        replay.step(theta[i], u_g[i], u_g_dot[i])
        if i % M == 0:
            o = replay.measure()
            out.append([o["dCL"], o["dCM"], o["h"], o["theta"]])
    out = np.array(out)
    return np.abs(z - out).max(axis=0) / np.abs(out).max(axis=0), cmd, float(theta[1])


FINE = replace(ControllerSettings(), prediction_step=1e-3, knot_steps=1, horizon=0.05)


def test_the_prediction_is_the_plant_step_for_step_on_the_controller_period_grid():
    """h = dt: the prediction differs from the plant only by the linearised structure, the SVG model's
    midpoint-frozen steps and the gust linear between the levels where the plant integrates the 1-cos exactly
    (measured 6e-6 .. 1.4e-5 of the outputs' range; 1e-7 with the plant's gust linear too)."""
    err, cmd, planned = prediction_error(FINE, 0)
    assert np.all(err < 1e-4), err
    assert cmd == pytest.approx(planned, abs=1e-15)  # the command is the plan's angle at t_n + dt


@pytest.mark.parametrize("shift", [-1, 1])
def test_a_preview_one_step_off_breaks_the_match(shift):
    """The same check fails on a misaligned preview (measured 1.5-3e-2 of the range on dC_L)."""
    err, _, _ = prediction_error(FINE, shift)
    assert err[0] > 1e-3, err


def test_on_the_default_grid_the_aligned_prediction_is_closest():
    """h = 10 ms, knots every 20 ms: the grid's discretisation (second order in h) is the error, 3-5x smaller
    than with the preview one step off; the command is the plan's angle at t_n + dt (the chord to the first
    grid point, unless the limits cut it)."""
    s = ControllerSettings()
    errs = {k: prediction_error(s, k) for k in (0, -1, 1)}
    aligned, cmd, planned = errs[0]
    assert aligned[0] < 5e-3, aligned
    assert aligned[0] < 0.4 * min(errs[-1][0][0], errs[1][0][0]), {k: v[0] for k, v in errs.items()}
    assert cmd == pytest.approx(planned, abs=1e-12)
